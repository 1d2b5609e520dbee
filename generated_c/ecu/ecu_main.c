/*
 * ecu_main.c - standalone pitch-controller ECU on SocketCAN (hand-written main loop).
 *
 *   ecu [-i IFACE] [-p PERIOD_MS] [-T TIMEOUT_MS] [-H HOLD_MS] [-r RATE_DPS] [-R RECOVER_N]
 *       [-d DURATION_MS] [-w 0|1]
 *
 * The loop around the ECU's logic (ecu_core.h: E2E checks, the controller step, the watchdog
 * HOLD -> RAMP_TO_SAFE -> SAFE and the recovery, the frames it sends): it reads frames from a
 * raw CAN socket (kernel filter: SENSORS_A, SENSORS_B), hands each to the core with the
 * CLOCK_MONOTONIC time in ms, runs the core's timers, and writes what the core sends.
 *
 * Options (defaults in brackets are ecu_ctrl.h's ECU_DEFAULT_*, generated from
 * can_bridge.ecu.WatchdogConfig): -p tick [10] ms, -T timeout [200] ms, -H hold [500] ms,
 * -r ramp rate [8] deg/s, -R good samples to recover [3], -w 1 [1]: the watchdog is armed by
 * the first good sample (a simulator that starts late is not met by a feathered rotor).
 * A bad option value is one line on stderr and exit status 2; a controller whose init fails,
 * or an interface that cannot be opened, exit status 1.
 * Exits after DURATION_MS (0 = run until SIGINT/SIGTERM) and prints a summary line
 * (cmds = PITCH_CMD frames written, for the frame accounting of the SIL).
 */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "ecu_core.h"

static volatile sig_atomic_t stop_flag;

static void on_signal(int sig)
{
    (void)sig;
    stop_flag = 1;
}

static int64_t now_ms(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

/* ecu_tx_fn: one frame onto the socket; a full tx queue drops it (the next tick sends again). */
static int write_frame(void *ctx, uint32_t id, const uint8_t *data, uint8_t len)
{
    struct can_frame f;

    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = len;
    memcpy(f.data, data, len);
    return (write(*(const int *)ctx, &f, sizeof f) == (ssize_t)sizeof f) ? 0 : -1;
}

/* An option's integer value, whole string; -1 and a message when it is not one. */
static int parse_int(char opt, const char *text, int64_t *out)
{
    char *end = NULL;
    long long v;

    errno = 0;
    v = strtoll(text, &end, 10);
    if (errno != 0 || end == text || *end != '\0') {
        fprintf(stderr, "ecu: -%c %s: expected an integer\n", opt, text);
        return -1;
    }
    *out = (int64_t)v;
    return 0;
}

static int open_socket(const char *ifname)
{
    struct sockaddr_can addr;
    struct can_filter filt[2];
    int rcvbuf = 1 << 20;
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);

    if (s < 0) {
        perror("ecu: socket");
        return -1;
    }
    if (setsockopt(s, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(s, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    filt[0].can_id = FOWT_CAN_SENSORS_A_FRAME_ID;
    filt[1].can_id = FOWT_CAN_SENSORS_B_FRAME_ID;
    filt[0].can_mask = filt[1].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, filt, sizeof filt);
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(ifname);
    if (addr.can_ifindex == 0 || bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "ecu: cannot bind %s: %s\n", ifname, strerror(errno));
        close(s);
        return -1;
    }
    return s;
}

int main(int argc, char **argv)
{
    const char *ifname = "vcan0";
    int64_t period = ECU_DEFAULT_PERIOD_MS, timeout = ECU_DEFAULT_TIMEOUT_MS;
    int64_t hold = ECU_DEFAULT_HOLD_MS, recover = ECU_DEFAULT_RECOVER_N, wait_first = ECU_DEFAULT_WAIT_FIRST;
    int64_t duration = 0, t0, t;
    double rate_dps = ECU_DEFAULT_RATE_DPS;
    ecu_cfg_t cfg;
    ecu_core_t e;
    int opt, sock, bad = 0;
    char *end = NULL;

    while ((opt = getopt(argc, argv, "i:p:T:H:r:R:d:w:")) != -1) {
        switch (opt) {
        case 'i': ifname = optarg; break;
        case 'p': bad |= parse_int('p', optarg, &period); break;
        case 'T': bad |= parse_int('T', optarg, &timeout); break;
        case 'H': bad |= parse_int('H', optarg, &hold); break;
        case 'r':
            rate_dps = strtod(optarg, &end);
            if (end == optarg || *end != '\0') {
                fprintf(stderr, "ecu: -r %s: expected a number\n", optarg);
                bad = 1;
            }
            break;
        case 'R': bad |= parse_int('R', optarg, &recover); break;
        case 'd': bad |= parse_int('d', optarg, &duration); break;
        case 'w': bad |= parse_int('w', optarg, &wait_first); break;
        default:
            fprintf(stderr, "usage: ecu [-i IFACE] [-p PERIOD_MS] [-T TIMEOUT_MS] [-H HOLD_MS]"
                            " [-r RATE_DPS] [-R RECOVER_N] [-d DURATION_MS] [-w 0|1]\n");
            return 2;
        }
    }
    if (bad) {
        return 2;
    }
    if (optind < argc) {
        fprintf(stderr, "ecu: unexpected argument %s\n", argv[optind]);
        return 2;
    }
    if (ecu_config(&cfg, period, timeout, hold, rate_dps, recover, (int)(wait_first != 0)) != 0 ||
        duration < 0 || (wait_first != 0 && wait_first != 1)) {
        fprintf(stderr, "ecu: expected -p 1..%d, -T 1..%d, -H 0..%d ms, -r in (0, 100] deg/s, "
                        "-R 1..%d, -d >= 0, -w 0|1\n", ECU_MAX_PERIOD_MS, ECU_MAX_TIME_MS,
                ECU_MAX_TIME_MS, ECU_MAX_RECOVER_N);
        return 2;
    }
    sock = -1;
    if (ecu_core_init(&e, &cfg, &ECU_CONTROLLER, write_frame, &sock) != 0) {
        fprintf(stderr, "ecu: controller init failed\n");
        return 1;
    }
    sock = open_socket(ifname);
    if (sock < 0) {
        return 1;
    }
    (void)signal(SIGINT, on_signal);
    (void)signal(SIGTERM, on_signal);
    t0 = now_ms();
    ecu_core_start(&e, t0);
    printf("ready\n");
    fflush(stdout);
    /* One clock read per wake-up: the frames queued when poll() returns are read without
     * blocking, each handed to the core and followed by its timers at that time (a system call
     * costs 10-90 us inside user-mode Linux, the clock is one there). */
    t = now_ms();
    while (!stop_flag && (duration == 0 || t - t0 < duration)) {
        struct pollfd pfd;
        struct can_frame f;
        int64_t next_tick = ecu_core_next_tick(&e);
        int wait = (int)((next_tick > t) ? next_tick - t : 0);
        int ready;

        pfd.fd = sock;
        pfd.events = POLLIN;
        ready = poll(&pfd, 1, wait);
        t = now_ms();
        if (ready > 0) {
            while (recv(sock, &f, sizeof f, MSG_DONTWAIT) == (ssize_t)sizeof f) {
                ecu_core_on_frame(&e, f.can_id, f.data, f.can_dlc, t);
                ecu_core_timers(&e, t);
            }
        }
        ecu_core_timers(&e, t);
    }
    printf("ecu: rx=%lu tx=%lu samples=%lu bad=%lu mode=%d cmds=%lu\n", e.rx, e.tx, e.samples,
           e.bad, e.mode, e.tx_cmd);
    close(sock);
    return 0;
}
