/*
 * can_responder.c - a minimal SocketCAN peer for the real-vcan tests.
 *
 *   can_responder [-i IFACE] [-m echo|ecu] [-n MAX_FRAMES] [-t IDLE_MS]
 *
 * echo: every received frame with an 11-bit ID below 0x400 is sent back with ID ^ 0x400
 *       and the same data (raw-socket round trip, for RTT measurements).
 * ecu:  reads SENSORS_A/SENSORS_B with the cantools-generated codec, checks their E2E
 *       protection (CRC-8/SAE-J1850, alive counter), and answers each complete, good sample
 *       with PITCH_CMD (SEQ echoed, command = measured blade pitch, Q.12 -> Q.16) and
 *       CTRL_STATUS (fault bits of that sample's checks). A bad frame gets only CTRL_STATUS.
 *
 * Prints "ready" once bound, and a summary line on exit (after MAX_FRAMES received frames or
 * IDLE_MS without traffic). Built on the host by `python -m can_bridge.prebuild`.
 */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "fowt_can.h"
#include "fowt_can_e2e.h"

struct counters {
    unsigned long rx, tx, crc_err, alive_err, range_err, seq_err;
};

static int open_socket(const char *ifname, int ecu)
{
    struct sockaddr_can addr;
    struct can_filter filt[2];
    int rcvbuf = 1 << 20;
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);

    if (s < 0) {
        perror("can_responder: socket");
        return -1;
    }
    /* vcan has no flow control: a large receive buffer is what keeps frames from being lost */
    if (setsockopt(s, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(s, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    if (ecu) {
        filt[0].can_id = FOWT_CAN_SENSORS_A_FRAME_ID;
        filt[0].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        filt[1].can_id = FOWT_CAN_SENSORS_B_FRAME_ID;
        filt[1].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, filt, 2 * sizeof filt[0]);
    } else {
        filt[0].can_id = 0;
        filt[0].can_mask = 0x400u | CAN_EFF_FLAG | CAN_RTR_FLAG;
        (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, filt, sizeof filt[0]);
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(ifname);
    if (addr.can_ifindex == 0 || bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "can_responder: cannot bind %s: %s\n", ifname, strerror(errno));
        close(s);
        return -1;
    }
    return s;
}

static int send_frame(int s, uint32_t id, const uint8_t *data, uint8_t len, struct counters *c)
{
    struct can_frame f;

    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = len;
    memcpy(f.data, data, len);
    if (write(s, &f, sizeof f) != (ssize_t)sizeof f) {
        perror("can_responder: write");
        return -1;
    }
    c->tx++;
    return 0;
}

/* ECU stub state: the last good SENSORS_A waiting for its SENSORS_B. */
struct ecu {
    fowt_can_e2e_rx_t rx_a, rx_b;
    struct fowt_can_sensors_a_t a;
    int have_a;
    uint8_t faults; /* bit i = CTRL_STATUS bit 16 + i */
    uint8_t alive_cmd, alive_status;
};

enum { F_CRC = 2, F_REPEAT = 4, F_JUMP = 8, F_RANGE = 32 };

static uint8_t e2e_fault(fowt_can_e2e_status_t st, struct counters *c)
{
    switch (st) {
    case FOWT_CAN_E2E_CRC_ERROR: c->crc_err++; return F_CRC;
    case FOWT_CAN_E2E_ALIVE_REPEAT: c->alive_err++; return F_REPEAT;
    case FOWT_CAN_E2E_ALIVE_JUMP: c->alive_err++; return F_JUMP;
    case FOWT_CAN_E2E_OK: break;
    }
    return 0;
}

static int send_status(int s, struct ecu *e, uint8_t mode, struct counters *c)
{
    struct fowt_can_ctrl_status_t st;
    uint8_t buf[FOWT_CAN_CTRL_STATUS_LENGTH];

    (void)fowt_can_ctrl_status_init(&st);
    st.mode = mode;
    st.fault_crc = (uint8_t)((e->faults & F_CRC) != 0);
    st.fault_alive_repeat = (uint8_t)((e->faults & F_REPEAT) != 0);
    st.fault_alive_jump = (uint8_t)((e->faults & F_JUMP) != 0);
    st.fault_out_of_range = (uint8_t)((e->faults & F_RANGE) != 0);
    if (fowt_can_ctrl_status_pack(buf, &st, sizeof buf) != (int)sizeof buf) {
        return -1;
    }
    fowt_can_e2e_protect(FOWT_CAN_CTRL_STATUS_DATA_ID, buf, sizeof buf, e->alive_status++);
    e->faults = 0;
    return send_frame(s, FOWT_CAN_CTRL_STATUS_FRAME_ID, buf, sizeof buf, c);
}

static int ecu_frame(int s, struct ecu *e, const struct can_frame *f, struct counters *c)
{
    struct fowt_can_sensors_b_t b;
    struct fowt_can_pitch_cmd_t cmd;
    uint8_t buf[FOWT_CAN_PITCH_CMD_LENGTH];
    uint8_t fault;

    if (f->can_id == FOWT_CAN_SENSORS_A_FRAME_ID) {
        fault = e2e_fault(fowt_can_e2e_check(&e->rx_a, FOWT_CAN_SENSORS_A_DATA_ID, f->data,
                                             f->can_dlc), c);
        e->have_a = 0;
        if (fault == 0 &&
            fowt_can_sensors_a_unpack(&e->a, f->data, f->can_dlc) == 0) {
            e->have_a = 1;
        }
        e->faults |= fault;
        return 0;
    }
    fault = e2e_fault(fowt_can_e2e_check(&e->rx_b, FOWT_CAN_SENSORS_B_DATA_ID, f->data,
                                         f->can_dlc), c);
    if (fault != 0 || fowt_can_sensors_b_unpack(&b, f->data, f->can_dlc) != 0) {
        e->faults |= (fault != 0) ? fault : F_CRC;
        e->have_a = 0;
        return send_status(s, e, 2 /* hold */, c);
    }
    if (!e->have_a || e->a.seq != b.seq) {
        c->seq_err++;
        e->have_a = 0;
        return send_status(s, e, 2, c);
    }
    e->have_a = 0;
    if (!fowt_can_sensors_a_rotor_speed_is_in_range(e->a.rotor_speed) ||
        !fowt_can_sensors_a_platform_pitch_rate_is_in_range(e->a.platform_pitch_rate) ||
        !fowt_can_sensors_b_platform_pitch_is_in_range(b.platform_pitch) ||
        !fowt_can_sensors_b_blade_pitch_is_in_range(b.blade_pitch)) {
        c->range_err++;
        e->faults |= F_RANGE;
        return send_status(s, e, 2, c);
    }
    (void)fowt_can_pitch_cmd_init(&cmd);
    cmd.seq = b.seq;
    cmd.mode = 1; /* normal */
    cmd.pitch_cmd = b.blade_pitch * 16; /* Q.12 -> Q.16, exact */
    if (fowt_can_pitch_cmd_pack(buf, &cmd, sizeof buf) != (int)sizeof buf) {
        return -1;
    }
    fowt_can_e2e_protect(FOWT_CAN_PITCH_CMD_DATA_ID, buf, sizeof buf, e->alive_cmd++);
    if (send_frame(s, FOWT_CAN_PITCH_CMD_FRAME_ID, buf, sizeof buf, c) != 0) {
        return -1;
    }
    return send_status(s, e, 1, c);
}

int main(int argc, char **argv)
{
    const char *ifname = "vcan0";
    int ecu_mode = 0, idle_ms = 3000, opt, s;
    unsigned long max_frames = 0;
    struct counters c;
    struct ecu e;
    struct can_frame f;
    struct pollfd pfd;

    while ((opt = getopt(argc, argv, "i:m:n:t:")) != -1) {
        switch (opt) {
        case 'i': ifname = optarg; break;
        case 'm':
            if (strcmp(optarg, "ecu") == 0) {
                ecu_mode = 1;
            } else if (strcmp(optarg, "echo") != 0) {
                fprintf(stderr, "can_responder: -m %s: expected echo or ecu\n", optarg);
                return 2;
            }
            break;
        case 'n': max_frames = strtoul(optarg, NULL, 10); break;
        case 't': idle_ms = atoi(optarg); break;
        default:
            fprintf(stderr, "usage: can_responder [-i IFACE] [-m echo|ecu] [-n N] [-t IDLE_MS]\n");
            return 2;
        }
    }
    memset(&c, 0, sizeof c);
    memset(&e, 0, sizeof e);
    s = open_socket(ifname, ecu_mode);
    if (s < 0) {
        return 1;
    }
    printf("ready\n");
    fflush(stdout);
    pfd.fd = s;
    pfd.events = POLLIN;
    while (max_frames == 0 || c.rx < max_frames) {
        int r = poll(&pfd, 1, idle_ms);
        if (r == 0) {
            break; /* idle: the peer is done */
        }
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            perror("can_responder: poll");
            return 1;
        }
        if (read(s, &f, sizeof f) != (ssize_t)sizeof f) {
            continue;
        }
        c.rx++;
        if (ecu_mode) {
            if (ecu_frame(s, &e, &f, &c) != 0) {
                return 1;
            }
        } else if (send_frame(s, f.can_id ^ 0x400u, f.data, f.can_dlc, &c) != 0) {
            return 1;
        }
    }
    printf("can_responder: rx=%lu tx=%lu crc_err=%lu alive_err=%lu range_err=%lu seq_err=%lu\n",
           c.rx, c.tx, c.crc_err, c.alive_err, c.range_err, c.seq_err);
    close(s);
    return 0;
}
