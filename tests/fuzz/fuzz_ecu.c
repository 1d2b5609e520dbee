/*
 * fuzz_ecu.c - libFuzzer harness: the ECU's frame and tick handlers (generated_c/ecu/ecu_core.c)
 * bound to the generated q controller (ecu_ctrl_fowt_q.c, fowt_hosmc_q.c), on a fake clock.
 *
 * Input: byte 0 bit 0 set: a configuration from bytes 1..5 (period 1..64 ms, timeout 1..1024 ms,
 * hold 0..1023 ms, rate 0.5..128 -> (0, 100] deg/s, recover_n 1..8, wait_first), else the
 * ECU_DEFAULT_* one. Then operations, one byte each plus their data:
 *   op & 3 == 0: the clock advances by op >> 2 ms (63: by the next byte times 64 ms), then
 *                ecu_core_timers;
 *   op & 3 == 1 or 2: a SENSORS_A or SENSORS_B frame, 3: a frame with the SocketCAN id of the
 *                next 4 bytes (flags and all); the clock first advances by op >> 5 ms; bit 2 of
 *                op: protect the frame (alive from its byte 1, the right CRC), so the fuzzer
 *                reaches good samples; bit 3: its length is the next byte mod 65, else 8; then
 *                the data bytes (zero-padded at the end of the input).
 * Invariants, besides the sanitizers:
 *  - every PITCH_CMD sent decodes, its command is within the DBC range [ECU_CMD_MIN_RAW,
 *    ECU_CMD_MAX_RAW], its mode a valid enum and not INIT, its SEQ the last good one; every
 *    CTRL_STATUS's mode is valid; each message's alive counter steps by one; every CRC is good;
 *  - the core's mode is a valid enum after every call; SAFE commands the safe pitch; HOLD
 *    keeps the command it was entered with; RAMP_TO_SAFE only moves towards the safe pitch;
 *  - a frame with a bad CRC (or the wrong length) never changes the command, the last good
 *    sample or its time, and every PITCH_CMD it causes carries the command held before it.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ecu_core.h"

#define CHECK(c) do { if (!(c)) { __builtin_trap(); } } while (0)

typedef struct {
    const ecu_core_t *e;
    int have_expect;
    int32_t expect_cmd;   /* the command every PITCH_CMD of this call must carry */
    uint8_t next_alive[3];
    int seen[3];
    unsigned long sent_cmd;
} tx_ctx_t;

static void alive_steps(tx_ctx_t *c, int k, const uint8_t *d)
{
    uint8_t a = (uint8_t)(d[1] & 0x0Fu);

    CHECK(!c->seen[k] || a == c->next_alive[k]);
    c->seen[k] = 1;
    c->next_alive[k] = (uint8_t)((a + 1u) & 0x0Fu);
}

static int tx(void *ctx, uint32_t id, const uint8_t *d, uint8_t len)
{
    tx_ctx_t *c = (tx_ctx_t *)ctx;

    CHECK(len == 8u);
    if (id == FOWT_CAN_PITCH_CMD_FRAME_ID) {
        struct fowt_can_pitch_cmd_t m;

        CHECK(d[0] == fowt_can_e2e_crc(FOWT_CAN_PITCH_CMD_DATA_ID, d, len));
        CHECK(fowt_can_pitch_cmd_unpack(&m, d, len) == 0);
        CHECK(m.pitch_cmd >= ECU_CMD_MIN_RAW && m.pitch_cmd <= ECU_CMD_MAX_RAW);
        CHECK(fowt_can_pitch_cmd_pitch_cmd_is_in_range(m.pitch_cmd));
        CHECK(m.mode >= ECU_MODE_NORMAL && m.mode <= ECU_MODE_SAFE);
        CHECK(m.pitch_cmd == c->e->cmd_raw && m.seq == c->e->last_seq);
        CHECK(m.mode != ECU_MODE_SAFE || m.pitch_cmd == ECU_CMD_SAFE_RAW);
        if (c->have_expect) {
            CHECK(m.pitch_cmd == c->expect_cmd);
        }
        alive_steps(c, 0, d);
        c->sent_cmd++;
    } else if (id == FOWT_CAN_CTRL_STATUS_FRAME_ID) {
        struct fowt_can_ctrl_status_t m;

        CHECK(d[0] == fowt_can_e2e_crc(FOWT_CAN_CTRL_STATUS_DATA_ID, d, len));
        CHECK(fowt_can_ctrl_status_unpack(&m, d, len) == 0);
        CHECK(m.mode <= ECU_MODE_SAFE && m.mode == (uint8_t)c->e->mode);
        CHECK(m.w_norm <= 0xFFFFFFu);
        alive_steps(c, 1, d);
    } else {
        struct fowt_can_heartbeat_ecu_t m;

        CHECK(id == FOWT_CAN_HEARTBEAT_ECU_FRAME_ID);
        CHECK(d[0] == fowt_can_e2e_crc(FOWT_CAN_HEARTBEAT_ECU_DATA_ID, d, len));
        CHECK(fowt_can_heartbeat_ecu_unpack(&m, d, len) == 0 && m.state <= ECU_MODE_SAFE);
        alive_steps(c, 2, d);
    }
    return 0;
}

typedef struct {
    const uint8_t *p;
    size_t n;
} input_t;

static uint8_t next(input_t *in)
{
    uint8_t b = 0u;

    if (in->n > 0u) {
        b = in->p[0];
        in->p++;
        in->n--;
    }
    return b;
}

/* What must hold after every call, given the state before it. */
static void check_state(const ecu_core_t *e, const ecu_core_t *before)
{
    CHECK(e->mode >= ECU_MODE_INIT && e->mode <= ECU_MODE_SAFE);
    CHECK(e->cmd_raw >= ECU_CMD_MIN_RAW && e->cmd_raw <= ECU_CMD_MAX_RAW);
    CHECK(e->mode != ECU_MODE_SAFE || e->cmd_raw == ECU_CMD_SAFE_RAW);
    CHECK(e->mode != ECU_MODE_INIT || e->cmd_raw == ECU_CMD_SAFE_RAW);
    if (e->mode == ECU_MODE_HOLD && before->mode == ECU_MODE_HOLD) {
        CHECK(e->cmd_raw == before->cmd_raw);
    }
    if (e->mode == ECU_MODE_RAMP || (e->mode == ECU_MODE_SAFE && before->mode == ECU_MODE_RAMP)) {
        int64_t gap = (int64_t)ECU_CMD_SAFE_RAW - e->cmd_raw;
        int64_t gap0 = (int64_t)ECU_CMD_SAFE_RAW - before->cmd_raw;

        CHECK((gap < 0 ? -gap : gap) <= (gap0 < 0 ? -gap0 : gap0));
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ecu_core_t e, before; /* static: a fresh init per input, no stack churn */
    input_t in = { data, size };
    tx_ctx_t c;
    ecu_cfg_t cfg;
    int64_t t = 1000;
    uint8_t head = next(&in);

    if (head & 1u) {
        uint8_t p = next(&in), to = next(&in), h = next(&in), r = next(&in), rn = next(&in);
        double rate = (double)(r + 1u) * 0.5;

        CHECK(ecu_config(&cfg, 1 + (p & 63u), 1 + (int64_t)to * 4, (int64_t)h * 4,
                         rate > 100.0 ? 100.0 : rate, 1 + (rn & 7u), (rn >> 3) & 1u) == 0);
    } else {
        ecu_config_default(&cfg);
    }
    memset(&c, 0, sizeof c);
    c.e = &e;
    CHECK(ecu_core_init(&e, &cfg, &ECU_CONTROLLER, tx, &c) == 0);
    ecu_core_start(&e, t);
    while (in.n > 0u) {
        uint8_t op = next(&in);

        before = e;
        if ((op & 3u) == 0u) {
            uint8_t dt = (uint8_t)(op >> 2);

            t += (dt == 63u) ? (int64_t)next(&in) * 64 : dt;
            ecu_core_timers(&e, t);
        } else {
            uint8_t f[64];
            uint32_t id;
            uint8_t len = 8u, i, data_id;
            int crc_bad;

            if ((op & 3u) == 1u) {
                id = FOWT_CAN_SENSORS_A_FRAME_ID;
                data_id = FOWT_CAN_SENSORS_A_DATA_ID;
            } else if ((op & 3u) == 2u) {
                id = FOWT_CAN_SENSORS_B_FRAME_ID;
                data_id = FOWT_CAN_SENSORS_B_DATA_ID;
            } else {
                id = (uint32_t)next(&in) | ((uint32_t)next(&in) << 8) | ((uint32_t)next(&in) << 16) |
                     ((uint32_t)next(&in) << 24);
                data_id = (id == FOWT_CAN_SENSORS_B_FRAME_ID) ? FOWT_CAN_SENSORS_B_DATA_ID
                                                              : FOWT_CAN_SENSORS_A_DATA_ID;
            }
            if (op & 8u) {
                len = (uint8_t)(next(&in) % 65u);
            }
            for (i = 0u; i < len; i++) {
                f[i] = next(&in);
            }
            if ((op & 4u) && len >= 2u) {
                fowt_can_e2e_protect(data_id, f, len, (uint8_t)(f[1] & 0x0Fu));
            }
            t += op >> 5;
            crc_bad = (id == FOWT_CAN_SENSORS_A_FRAME_ID || id == FOWT_CAN_SENSORS_B_FRAME_ID) &&
                      (len != 8u || f[0] != fowt_can_e2e_crc(data_id, f, len));
            c.have_expect = crc_bad;
            c.expect_cmd = e.cmd_raw;
            ecu_core_on_frame(&e, id, f, len, t);
            c.have_expect = 0;
            if (crc_bad) {
                CHECK(e.cmd_raw == before.cmd_raw && e.last_seq == before.last_seq);
                CHECK(e.last_good_ms == before.last_good_ms && e.samples == before.samples);
                CHECK(memcmp(&e.rx_a, &before.rx_a, sizeof e.rx_a) == 0);
                CHECK(memcmp(&e.rx_b, &before.rx_b, sizeof e.rx_b) == 0);
            }
        }
        check_state(&e, &before);
        CHECK(e.tx_cmd == c.sent_cmd);
    }
    return 0;
}
