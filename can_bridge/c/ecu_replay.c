/*
 * ecu_replay.c - the ECU's logic (ecu_core.h) on a fake clock: records on stdin, the frames
 * it sends on stdout. The host tests drive it beside can_bridge.ecu.EcuNode
 * (tests/test_ecu_core.py); a user can replay a recorded bus through the C ECU the same way.
 *
 *   ecu_replay [-p PERIOD_MS] [-T TIMEOUT_MS] [-H HOLD_MS] [-r RATE_DPS] [-R RECOVER_N] [-w 0|1]
 *
 * With no option the ECU runs on its defaults (ECU_DEFAULT_*, ecu_config_default()). Records,
 * one per line, one core call each, times in integer ms:
 *
 *   S <t>              ecu_core_start (power-up)
 *   F <t> <id>#<hex>   ecu_core_on_frame: SocketCAN can_id in hex, 0..64 data bytes in hex
 *   T <t>              ecu_core_timers (the tick when due, then the heartbeat when due)
 *
 * Out: one line `<n> <t> <id>#<HEX>` per frame the ECU sends (n: the line number of the record
 * that made it send), then the summary line of ecu_main.c.
 * Exit status 2 on a malformed record or option (one line on stderr), 1 if the controller's
 * init fails.
 */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "ecu_core.h"

typedef struct {
    unsigned long lineno;
    int64_t t;
} out_ctx_t;

static int print_frame(void *ctx, uint32_t id, const uint8_t *data, uint8_t len)
{
    const out_ctx_t *o = (const out_ctx_t *)ctx;
    uint8_t i;

    printf("%lu %lld %03X#", o->lineno, (long long)o->t, (unsigned)id);
    for (i = 0u; i < len; i++) {
        printf("%02X", (unsigned)data[i]);
    }
    printf("\n");
    return 0;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* "<id>#<hex>" -> id, data, len; 0 or -1. */
static int parse_frame(const char *s, uint32_t *id, uint8_t *data, uint8_t *len)
{
    char *end = NULL;
    unsigned long v;
    size_t n = 0u;

    errno = 0;
    v = strtoul(s, &end, 16);
    if (errno != 0 || end == s || *end != '#' || v > 0xFFFFFFFFul) {
        return -1;
    }
    *id = (uint32_t)v;
    s = end + 1;
    while (s[0] != '\0') {
        int hi = hexval(s[0]), lo = (s[1] != '\0') ? hexval(s[1]) : -1;

        if (hi < 0 || lo < 0 || n >= 64u) {
            return -1;
        }
        data[n++] = (uint8_t)(hi * 16 + lo);
        s += 2;
    }
    *len = (uint8_t)n;
    return 0;
}

static int parse_int(char opt, const char *text, int64_t *out)
{
    char *end = NULL;
    long long v;

    errno = 0;
    v = strtoll(text, &end, 10);
    if (errno != 0 || end == text || *end != '\0') {
        fprintf(stderr, "ecu_replay: -%c %s: expected an integer\n", opt, text);
        return -1;
    }
    *out = (int64_t)v;
    return 0;
}

int main(int argc, char **argv)
{
    int64_t period = ECU_DEFAULT_PERIOD_MS, timeout = ECU_DEFAULT_TIMEOUT_MS;
    int64_t hold = ECU_DEFAULT_HOLD_MS, recover = ECU_DEFAULT_RECOVER_N, wait_first = ECU_DEFAULT_WAIT_FIRST;
    double rate_dps = ECU_DEFAULT_RATE_DPS;
    int opt, bad = 0, custom = 0;
    char *end = NULL;
    char line[512];
    ecu_cfg_t cfg;
    ecu_core_t e;
    out_ctx_t out = { 0ul, 0 };

    while ((opt = getopt(argc, argv, "p:T:H:r:R:w:")) != -1) {
        custom = 1;
        switch (opt) {
        case 'p': bad |= parse_int('p', optarg, &period); break;
        case 'T': bad |= parse_int('T', optarg, &timeout); break;
        case 'H': bad |= parse_int('H', optarg, &hold); break;
        case 'r':
            rate_dps = strtod(optarg, &end);
            if (end == optarg || *end != '\0') {
                fprintf(stderr, "ecu_replay: -r %s: expected a number\n", optarg);
                bad = 1;
            }
            break;
        case 'R': bad |= parse_int('R', optarg, &recover); break;
        case 'w': bad |= parse_int('w', optarg, &wait_first); break;
        default:
            fprintf(stderr, "usage: ecu_replay [-p PERIOD_MS] [-T TIMEOUT_MS] [-H HOLD_MS]"
                            " [-r RATE_DPS] [-R RECOVER_N] [-w 0|1] < records\n");
            return 2;
        }
    }
    if (bad) {
        return 2;
    }
    if (!custom) {
        ecu_config_default(&cfg); /* the defaults exactly as the core states them */
    } else if (ecu_config(&cfg, period, timeout, hold, rate_dps, recover, (int)(wait_first != 0)) != 0 ||
               (wait_first != 0 && wait_first != 1)) {
        fprintf(stderr, "ecu_replay: an option is outside its documented range\n");
        return 2;
    }
    if (ecu_core_init(&e, &cfg, &ECU_CONTROLLER, print_frame, &out) != 0) {
        fprintf(stderr, "ecu_replay: controller init failed\n");
        return 1;
    }
    while (fgets(line, sizeof line, stdin) != NULL) {
        char kind = line[0];
        char *p = line + 1;
        long long t;

        out.lineno++;
        line[strcspn(line, "\r\n")] = '\0';
        if (kind == '\0' || kind == '#') {
            continue;
        }
        errno = 0;
        t = strtoll(p, &end, 10);
        if ((kind != 'S' && kind != 'F' && kind != 'T') || end == p || errno != 0) {
            fprintf(stderr, "ecu_replay: line %lu: expected S <t>, F <t> <id>#<hex> or T <t>\n", out.lineno);
            return 2;
        }
        out.t = (int64_t)t;
        if (kind == 'S') {
            ecu_core_start(&e, out.t);
        } else if (kind == 'T') {
            ecu_core_timers(&e, out.t);
        } else {
            uint32_t id;
            uint8_t data[64], len;

            while (*end == ' ') {
                end++;
            }
            if (parse_frame(end, &id, data, &len) != 0) {
                fprintf(stderr, "ecu_replay: line %lu: bad frame '%.80s'\n", out.lineno, end);
                return 2;
            }
            ecu_core_on_frame(&e, id, data, len, out.t);
        }
    }
    printf("ecu: rx=%lu tx=%lu samples=%lu bad=%lu mode=%d cmds=%lu\n", e.rx, e.tx, e.samples,
           e.bad, e.mode, e.tx_cmd);
    return 0;
}
