/*
 * ecu_core.c - the pitch-controller ECU's logic (see ecu_core.h). Hand-written, copied into
 * generated_c/ecu/ by can_bridge.gen_ecu; its Python twin is can_bridge.ecu.EcuNode, function
 * for function, and tests/test_ecu_core.py holds the two to the same frames.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ecu_core.h"

#define CMD_ONE ((double)((int32_t)1 << ECU_CMD_FRAC)) /* 1 deg as PITCH_CMD raw */

/* floor(t + 1/2) for finite t with |t| < 2^31, exact (t + 0.5 itself may round): no libm. */
static int32_t round_half_up(double t)
{
    int32_t n = (int32_t)t; /* toward zero */

    if ((double)n > t) {
        n--;
    }
    if (t - (double)n >= 0.5) {
        n++;
    }
    return n;
}

int ecu_config(ecu_cfg_t *cfg, int64_t period_ms, int64_t timeout_ms, int64_t hold_ms,
               double rate_dps, int64_t recover_n, int wait_first)
{
    if (period_ms < 1 || period_ms > ECU_MAX_PERIOD_MS || timeout_ms < 1 ||
        timeout_ms > ECU_MAX_TIME_MS || hold_ms < 0 || hold_ms > ECU_MAX_TIME_MS ||
        !(rate_dps > 0.0 && rate_dps <= 100.0) || recover_n < 1 || recover_n > ECU_MAX_RECOVER_N) {
        return -1;
    }
    cfg->period_ms = period_ms;
    cfg->timeout_ms = timeout_ms;
    cfg->hold_ms = hold_ms;
    cfg->ramp_step_raw = round_half_up(rate_dps * CMD_ONE * (double)period_ms / 1000.0);
    cfg->recover_n = (uint32_t)recover_n;
    cfg->wait_first = wait_first != 0;
    return 0;
}

void ecu_config_default(ecu_cfg_t *cfg)
{
    (void)ecu_config(cfg, ECU_DEFAULT_PERIOD_MS, ECU_DEFAULT_TIMEOUT_MS, ECU_DEFAULT_HOLD_MS,
                     ECU_DEFAULT_RATE_DPS, ECU_DEFAULT_RECOVER_N, ECU_DEFAULT_WAIT_FIRST);
}

int ecu_core_init(ecu_core_t *e, const ecu_cfg_t *cfg, const ecu_controller_t *ctrl,
                  ecu_tx_fn tx, void *tx_ctx)
{
    memset(e, 0, sizeof *e);
    e->cfg = *cfg;
    e->ctrl = ctrl;
    e->send = tx;
    e->send_ctx = tx_ctx;
    e->mode = ECU_MODE_INIT;
    e->cmd_raw = ECU_CMD_SAFE_RAW;
    if (ctrl->init != NULL) {
        return ctrl->init(ctrl->ctx);
    }
    return 0;
}

void ecu_core_start(ecu_core_t *e, int64_t t_ms)
{
    e->t0_ms = t_ms;
    e->last_good_ms = t_ms;
    e->next_tick_ms = t_ms + e->cfg.period_ms;
    e->next_hb_ms = t_ms;
}

int64_t ecu_core_next_tick(const ecu_core_t *e)
{
    return e->next_tick_ms;
}

/* ---- sending -------------------------------------------------------------------------- */

static int send_frame(ecu_core_t *e, uint32_t id, uint8_t *buf, uint8_t len, uint8_t data_id,
                      uint8_t *alive)
{
    fowt_can_e2e_protect(data_id, buf, len, *alive);
    *alive = (uint8_t)((*alive + 1u) & 0x0Fu);
    if (e->send(e->send_ctx, id, buf, len) != 0) {
        return -1;
    }
    e->tx++;
    return 0;
}

static uint32_t w_norm_raw(const ecu_core_t *e)
{
    const ecu_controller_t *c = e->ctrl;
    float w = 0.0f;

    if (c->w_norm_raw != NULL) {
        uint32_t wq = c->w_norm_raw(c->ctx);
        return (wq < 0xFFFFFFu) ? wq : 0xFFFFFFu;
    }
    if (c->w_norm != NULL) {
        w = c->w_norm(c->ctx);
    }
    /* |w| saturates at the DBC maximum instead of wrapping (NaN: 0) */
    return (w > 0.0f) ? ((w < 4095.99f) ? (uint32_t)(w * 4096.0f) : 0xFFFFFFu) : 0u;
}

static void send_command_and_status(ecu_core_t *e)
{
    struct fowt_can_pitch_cmd_t cmd;
    struct fowt_can_ctrl_status_t st;
    uint8_t buf[8];

    (void)fowt_can_pitch_cmd_init(&cmd);
    cmd.seq = e->last_seq;
    cmd.mode = (uint8_t)e->mode;
    cmd.pitch_cmd = e->cmd_raw;
    if (fowt_can_pitch_cmd_pack(buf, &cmd, sizeof buf) == (int)sizeof buf &&
        send_frame(e, FOWT_CAN_PITCH_CMD_FRAME_ID, buf, sizeof buf,
                   FOWT_CAN_PITCH_CMD_DATA_ID, &e->alive_cmd) == 0) {
        e->tx_cmd++;
    }
    (void)fowt_can_ctrl_status_init(&st);
    st.mode = (uint8_t)e->mode;
    st.fault_timeout = (uint8_t)((e->faults & ECU_F_TIMEOUT) != 0);
    st.fault_crc = (uint8_t)((e->faults & ECU_F_CRC) != 0);
    st.fault_alive_repeat = (uint8_t)((e->faults & ECU_F_REPEAT) != 0);
    st.fault_alive_jump = (uint8_t)((e->faults & ECU_F_JUMP) != 0);
    st.fault_stale = (uint8_t)((e->faults & ECU_F_STALE) != 0);
    st.fault_out_of_range = (uint8_t)((e->faults & ECU_F_RANGE) != 0);
    st.ctrl_flags = (uint16_t)(e->flags & 0xFFFFu);
    st.w_norm = w_norm_raw(e);
    if (fowt_can_ctrl_status_pack(buf, &st, sizeof buf) == (int)sizeof buf) {
        (void)send_frame(e, FOWT_CAN_CTRL_STATUS_FRAME_ID, buf, sizeof buf,
                         FOWT_CAN_CTRL_STATUS_DATA_ID, &e->alive_status);
    }
    e->faults = 0u;
}

static void heartbeat(ecu_core_t *e, int64_t t)
{
    struct fowt_can_heartbeat_ecu_t hb;
    uint8_t buf[8];

    (void)fowt_can_heartbeat_ecu_init(&hb);
    hb.state = (uint8_t)e->mode;
    hb.uptime_ms = (uint32_t)((uint64_t)(t - e->t0_ms) & 0xFFFFFFFFu);
    if (fowt_can_heartbeat_ecu_pack(buf, &hb, sizeof buf) == (int)sizeof buf) {
        (void)send_frame(e, FOWT_CAN_HEARTBEAT_ECU_FRAME_ID, buf, sizeof buf,
                         FOWT_CAN_HEARTBEAT_ECU_DATA_ID, &e->alive_hb);
    }
}

/* ---- the watchdog --------------------------------------------------------------------- */

static void enter_hold(ecu_core_t *e, int64_t t)
{
    e->good_run = 0u;
    if (e->mode == ECU_MODE_NORMAL) {
        e->mode = ECU_MODE_HOLD;
        e->fault_ms = t;
    } else if (e->mode == ECU_MODE_INIT) {
        e->mode = ECU_MODE_SAFE; /* never had a good command: feather */
        e->cmd_raw = ECU_CMD_SAFE_RAW;
    }
}

static void bad_sample(ecu_core_t *e, uint8_t fault, int64_t t)
{
    e->faults |= fault;
    e->bad++;
    e->have_a = 0;
    enter_hold(e, t);
    send_command_and_status(e);
}

static int32_t clamp_cmd_raw(int32_t raw)
{
    return (raw < ECU_CMD_MIN_RAW) ? ECU_CMD_MIN_RAW : ((raw > ECU_CMD_MAX_RAW) ? ECU_CMD_MAX_RAW : raw);
}

/* A finite command in degrees as PITCH_CMD raw: clamped to the DBC range, rounded half up. */
static int32_t to_cmd_raw(float deg)
{
    double t = (double)deg * CMD_ONE; /* exact: a float times 2^k */

    if (!(t > (double)ECU_CMD_MIN_RAW)) {
        return ECU_CMD_MIN_RAW;
    }
    if (t >= (double)ECU_CMD_MAX_RAW) {
        return ECU_CMD_MAX_RAW;
    }
    return clamp_cmd_raw(round_half_up(t));
}

/* Run the bound controller: 0 and the PITCH_CMD raw value, or nonzero (no usable command). */
static int run_step(const ecu_core_t *e, const sensors_t *s, int32_t *cmd_raw, uint32_t *flags)
{
    const ecu_controller_t *c = e->ctrl;
    float cmd = 0.0f;

    if (c->step_raw != NULL) {
        if (c->step_raw(c->ctx, s, cmd_raw, flags) != 0) {
            return -1;
        }
        *cmd_raw = clamp_cmd_raw(*cmd_raw);
        return 0;
    }
    if (c->step == NULL || c->step(c->ctx, s, &cmd, flags) != 0 || !(cmd == cmd)) {
        return -1; /* no step, a failed step or NaN */
    }
    *cmd_raw = to_cmd_raw(cmd);
    return 0;
}

static void good_sample(ecu_core_t *e, const struct fowt_can_sensors_b_t *b, int64_t t)
{
    sensors_t s;
    int32_t cmd_raw = 0;
    uint32_t flags = 0u;

    s.seq = b->seq;
    s.rotor_speed_raw = e->a.rotor_speed;
    s.platform_pitch_rate_raw = e->a.platform_pitch_rate;
    s.platform_pitch_raw = b->platform_pitch;
    s.blade_pitch_raw = b->blade_pitch;
    s.rotor_speed_rpm = (float)s.rotor_speed_raw * ECU_SCALE_ROTOR_SPEED;
    s.platform_pitch_rate_deg_s = (float)s.platform_pitch_rate_raw * ECU_SCALE_PLATFORM_PITCH_RATE;
    s.platform_pitch_deg = (float)s.platform_pitch_raw * ECU_SCALE_PLATFORM_PITCH;
    s.blade_pitch_deg = (float)s.blade_pitch_raw * ECU_SCALE_BLADE_PITCH;
    if (run_step(e, &s, &cmd_raw, &flags) != 0) {
        bad_sample(e, ECU_F_RANGE, t);
        return;
    }
    if ((flags & ECU_CTRL_FLAG_IN_FAULT) != 0u) {
        e->flags = flags; /* CTRL_STATUS shows the controller's fault flag */
        bad_sample(e, ECU_F_RANGE, t);
        return;
    }
    e->samples++;
    e->last_seq = b->seq;
    e->have_seq = 1;
    e->last_good_ms = t;
    e->flags = flags;
    if (e->mode == ECU_MODE_NORMAL || e->mode == ECU_MODE_INIT || ++e->good_run >= e->cfg.recover_n) {
        e->mode = ECU_MODE_NORMAL;
        e->good_run = 0u;
        e->cmd_raw = cmd_raw;
    }
    send_command_and_status(e);
}

/* The E2E verdict of a sensor frame as a fault bit; a frame of the wrong length is a CRC error
   (as in can_bridge.codec.E2EChecker), and leaves the receive state alone. */
static uint8_t e2e_fault(fowt_can_e2e_rx_t *rx, uint8_t data_id, const uint8_t *data,
                         uint8_t len, uint8_t want_len)
{
    if (len != want_len) {
        return ECU_F_CRC;
    }
    switch (fowt_can_e2e_check(rx, data_id, data, len)) {
    case FOWT_CAN_E2E_CRC_ERROR: return ECU_F_CRC;
    case FOWT_CAN_E2E_ALIVE_REPEAT: return ECU_F_REPEAT;
    case FOWT_CAN_E2E_ALIVE_JUMP: return ECU_F_JUMP;
    case FOWT_CAN_E2E_OK: break;
    }
    return 0u;
}

void ecu_core_on_frame(ecu_core_t *e, uint32_t can_id, const uint8_t *data, uint8_t len,
                       int64_t t)
{
    struct fowt_can_sensors_b_t b;
    uint8_t fault;

    e->rx++;
    if (can_id == FOWT_CAN_SENSORS_A_FRAME_ID) {
        fault = e2e_fault(&e->rx_a, FOWT_CAN_SENSORS_A_DATA_ID, data, len, FOWT_CAN_SENSORS_A_LENGTH);
        e->have_a = 0;
        if (fault == ECU_F_CRC || fault == ECU_F_REPEAT) {
            bad_sample(e, fault, t);
        } else if (fowt_can_sensors_a_unpack(&e->a, data, len) == 0) {
            e->have_a = 1;
            e->faults |= fault;
        }
        return;
    }
    if (can_id != FOWT_CAN_SENSORS_B_FRAME_ID) {
        return;
    }
    fault = e2e_fault(&e->rx_b, FOWT_CAN_SENSORS_B_DATA_ID, data, len, FOWT_CAN_SENSORS_B_LENGTH);
    if (fault == ECU_F_CRC || fault == ECU_F_REPEAT) {
        bad_sample(e, fault, t);
        return;
    }
    e->faults |= fault;
    if (fowt_can_sensors_b_unpack(&b, data, len) != 0 || !e->have_a || e->a.seq != b.seq) {
        bad_sample(e, ECU_F_STALE, t); /* half a sample: its other frame was lost or stale */
        return;
    }
    e->have_a = 0;
    if (e->have_seq && b.seq == e->last_seq) {
        bad_sample(e, ECU_F_STALE, t);
        return;
    }
    if (!fowt_can_sensors_a_rotor_speed_is_in_range(e->a.rotor_speed) ||
        !fowt_can_sensors_a_platform_pitch_rate_is_in_range(e->a.platform_pitch_rate) ||
        !fowt_can_sensors_b_platform_pitch_is_in_range(b.platform_pitch) ||
        !fowt_can_sensors_b_blade_pitch_is_in_range(b.blade_pitch)) {
        bad_sample(e, ECU_F_RANGE, t);
        return;
    }
    good_sample(e, &b, t);
}

void ecu_core_on_tick(ecu_core_t *e, int64_t t)
{
    const ecu_cfg_t *cfg = &e->cfg;

    if ((e->mode == ECU_MODE_NORMAL || (e->mode == ECU_MODE_INIT && !cfg->wait_first)) &&
        t - e->last_good_ms > cfg->timeout_ms) {
        e->faults |= ECU_F_TIMEOUT;
        enter_hold(e, t);
    }
    if (e->mode == ECU_MODE_HOLD && t - e->fault_ms >= cfg->hold_ms) {
        e->mode = ECU_MODE_RAMP;
    }
    if (e->mode == ECU_MODE_RAMP) {
        int32_t gap = ECU_CMD_SAFE_RAW - e->cmd_raw;
        int32_t step = cfg->ramp_step_raw;

        e->cmd_raw += (gap > step) ? step : ((gap < -step) ? -step : gap);
        if (e->cmd_raw == ECU_CMD_SAFE_RAW) {
            e->mode = ECU_MODE_SAFE;
        }
    }
    if (e->mode == ECU_MODE_HOLD || e->mode == ECU_MODE_RAMP || e->mode == ECU_MODE_SAFE) {
        send_command_and_status(e);
    }
}

void ecu_core_timers(ecu_core_t *e, int64_t t)
{
    if (t >= e->next_tick_ms) {
        ecu_core_on_tick(e, t);
        e->next_tick_ms += e->cfg.period_ms;
        if (e->next_tick_ms < t) {
            e->next_tick_ms = t + e->cfg.period_ms; /* overrun: skip, don't burst */
        }
    }
    if (t >= e->next_hb_ms) {
        heartbeat(e, t);
        e->next_hb_ms = t + ECU_HEARTBEAT_MS;
    }
}
