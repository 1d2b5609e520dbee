/*
 * fuzz_can.c - libFuzzer harness: the CAN decode and the E2E check of generated_c/can.
 *
 * Input: byte 0 picks the message (mod 6), byte 1 the receiver's max_delta (mod 16), then
 * frames of 8 bytes (a shorter tail is a short frame). Per frame, besides the sanitizers:
 *  - the CRC equals an independent bitwise CRC-8/SAE-J1850 (no table), and the verdict is
 *    CRC_ERROR exactly when the frame is shorter than 2 bytes or its byte 0 differs from it;
 *  - a CRC error leaves the receive state untouched; a repeat keeps the counter; OK and JUMP
 *    take the frame's counter, and the step decides which (1..max_delta: OK);
 *  - a frame protected with the next counter always passes (on a copy of the state);
 *  - unpack -> pack -> unpack is the identity, and pack(unpack(x)) is x on every bit a signal
 *    covers;
 *  - the sensor and command signals: _is_in_range(raw) (what the ECU's range check uses)
 *    holds exactly when _is_in_phys_range(_decode(raw)) does (the DBC's [min|max]).
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fowt_can.h"
#include "fowt_can_e2e.h"

#define CHECK(c) do { if (!(c)) { __builtin_trap(); } } while (0)

static uint8_t crc8_bitwise(uint8_t data_id, const uint8_t *f, size_t len)
{
    uint8_t crc = 0xFFu;
    size_t i;
    int b;

    for (i = 0u; i < len; i++) {
        crc ^= (i == 0u) ? data_id : f[i];
        for (b = 0; b < 8; b++) {
            crc = (uint8_t)((crc & 0x80u) ? (((unsigned)crc << 1u) ^ 0x1Du) : ((unsigned)crc << 1u));
        }
    }
    return (uint8_t)(crc ^ 0xFFu);
}

typedef struct {
    uint32_t id;
    uint8_t data_id;
} msg_t;

static const msg_t MSGS[6] = {
    { FOWT_CAN_SENSORS_A_FRAME_ID, FOWT_CAN_SENSORS_A_DATA_ID },
    { FOWT_CAN_SENSORS_B_FRAME_ID, FOWT_CAN_SENSORS_B_DATA_ID },
    { FOWT_CAN_PITCH_CMD_FRAME_ID, FOWT_CAN_PITCH_CMD_DATA_ID },
    { FOWT_CAN_CTRL_STATUS_FRAME_ID, FOWT_CAN_CTRL_STATUS_DATA_ID },
    { FOWT_CAN_HEARTBEAT_SIM_FRAME_ID, FOWT_CAN_HEARTBEAT_SIM_DATA_ID },
    { FOWT_CAN_HEARTBEAT_ECU_FRAME_ID, FOWT_CAN_HEARTBEAT_ECU_DATA_ID },
};

/* the raw range check agrees with the physical one */
#define RANGE(msg, sig, raw) \
    CHECK(fowt_can_##msg##_##sig##_is_in_range(raw) == \
          fowt_can_##msg##_##sig##_is_in_phys_range(fowt_can_##msg##_##sig##_decode(raw)))

/* unpack, pack, unpack again: same struct; the packed bytes equal the input where signals are */
#define ROUND_TRIP(msg, f, len) do { \
        struct fowt_can_##msg##_t u1, u2, ones; \
        uint8_t p[8], mask[8], all[8]; \
        size_t i_; \
        memset(&u1, 0, sizeof u1); memset(&u2, 0, sizeof u2); memset(all, 0xFF, sizeof all); \
        if (fowt_can_##msg##_unpack(&u1, (f), (len)) == 0) { \
            CHECK(fowt_can_##msg##_pack(p, &u1, sizeof p) == 8); \
            CHECK(fowt_can_##msg##_unpack(&u2, p, sizeof p) == 0); \
            CHECK(memcmp(&u1, &u2, sizeof u1) == 0); \
            CHECK(fowt_can_##msg##_unpack(&ones, all, sizeof all) == 0); \
            CHECK(fowt_can_##msg##_pack(mask, &ones, sizeof mask) == 8); \
            for (i_ = 0u; i_ < 8u; i_++) { CHECK(p[i_] == ((f)[i_] & mask[i_])); } \
            check_ranges_##msg(&u1); \
        } else { \
            CHECK((len) < 8u); \
        } \
    } while (0)

static void check_ranges_sensors_a(const struct fowt_can_sensors_a_t *m)
{
    RANGE(sensors_a, rotor_speed, m->rotor_speed);
    RANGE(sensors_a, platform_pitch_rate, m->platform_pitch_rate);
}

static void check_ranges_sensors_b(const struct fowt_can_sensors_b_t *m)
{
    RANGE(sensors_b, platform_pitch, m->platform_pitch);
    RANGE(sensors_b, blade_pitch, m->blade_pitch);
}

static void check_ranges_pitch_cmd(const struct fowt_can_pitch_cmd_t *m)
{
    RANGE(pitch_cmd, pitch_cmd, m->pitch_cmd);
    RANGE(pitch_cmd, mode, m->mode);
}

static void check_ranges_ctrl_status(const struct fowt_can_ctrl_status_t *m)
{
    RANGE(ctrl_status, mode, m->mode);
}

static void check_ranges_heartbeat_sim(const struct fowt_can_heartbeat_sim_t *m)
{
    (void)m;
}

static void check_ranges_heartbeat_ecu(const struct fowt_can_heartbeat_ecu_t *m)
{
    (void)m;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fowt_can_e2e_rx_t rx;
    const msg_t *m;
    size_t off;

    if (size < 2u) {
        return 0;
    }
    m = &MSGS[data[0] % 6u];
    memset(&rx, 0, sizeof rx);
    rx.max_delta = (uint8_t)(data[1] & 0x0Fu);
    for (off = 2u; off < size; off += 8u) {
        size_t len = (size - off < 8u) ? size - off : 8u;
        const uint8_t *f = data + off;
        fowt_can_e2e_rx_t before = rx, probe;
        fowt_can_e2e_status_t st = fowt_can_e2e_check(&rx, m->data_id, f, len);
        uint8_t maxd = (before.max_delta == 0u) ? 1u : before.max_delta;
        uint8_t copy[8];

        CHECK(st == FOWT_CAN_E2E_OK || st == FOWT_CAN_E2E_CRC_ERROR ||
              st == FOWT_CAN_E2E_ALIVE_REPEAT || st == FOWT_CAN_E2E_ALIVE_JUMP);
        if (len >= 2u) {
            CHECK(fowt_can_e2e_crc(m->data_id, f, len) == crc8_bitwise(m->data_id, f, len));
        }
        CHECK((st == FOWT_CAN_E2E_CRC_ERROR) == (len < 2u || f[0] != crc8_bitwise(m->data_id, f, len)));
        if (st == FOWT_CAN_E2E_CRC_ERROR) {
            CHECK(memcmp(&before, &rx, sizeof rx) == 0);
        } else {
            uint8_t alive = (uint8_t)(f[1] & 0x0Fu);
            uint8_t delta = (uint8_t)((alive - before.last_alive) & 0x0Fu);

            CHECK(rx.seen == 1u && rx.max_delta == before.max_delta);
            if (!before.seen) {
                CHECK(st == FOWT_CAN_E2E_OK && rx.last_alive == alive);
            } else if (delta == 0u) {
                CHECK(st == FOWT_CAN_E2E_ALIVE_REPEAT && rx.last_alive == before.last_alive);
            } else {
                CHECK(rx.last_alive == alive && rx.lost == delta - 1u);
                CHECK((st == FOWT_CAN_E2E_OK) == (delta <= maxd));
                CHECK((st == FOWT_CAN_E2E_ALIVE_JUMP) == (delta > maxd));
            }
        }
        if (len >= 2u) { /* the sender's side: a protected frame with the next counter passes */
            memcpy(copy, f, len);
            probe = rx;
            fowt_can_e2e_protect(m->data_id, copy, len, (uint8_t)(rx.last_alive + 1u));
            CHECK(fowt_can_e2e_check(&probe, m->data_id, copy, len) == FOWT_CAN_E2E_OK);
        }
        switch (data[0] % 6u) {
        case 0: ROUND_TRIP(sensors_a, f, len); break;
        case 1: ROUND_TRIP(sensors_b, f, len); break;
        case 2: ROUND_TRIP(pitch_cmd, f, len); break;
        case 3: ROUND_TRIP(ctrl_status, f, len); break;
        case 4: ROUND_TRIP(heartbeat_sim, f, len); break;
        default: ROUND_TRIP(heartbeat_ecu, f, len); break;
        }
        (void)m->id;
    }
    return 0;
}
