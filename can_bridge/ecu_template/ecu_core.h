/**
 * @file ecu_core.h
 * @brief The pitch-controller ECU's logic without a socket or a clock of its own.
 *
 * Hand-written, copied into generated_c/ecu/ by can_bridge.gen_ecu (edit it in
 * can_bridge/ecu_template/). The caller owns the ::ecu_core_t, hands in every received frame
 * with ecu_core_on_frame() and the time with ecu_core_timers(), both in integer milliseconds
 * of any monotonic clock, and receives every frame the ECU sends through an ::ecu_tx_fn. So
 * the same logic runs on SocketCAN (ecu_main.c), on a fake clock in the host tests
 * (can_bridge/c/ecu_replay.c, beside its Python twin can_bridge.ecu.EcuNode) and under the
 * fuzzer (tests/fuzz/fuzz_ecu.c), and could run on a PLC's CAN driver.
 *
 * Behaviour (the documented times are ::ecu_cfg_t; defaults ECU_DEFAULT_* in ecu_ctrl.h,
 * generated from can_bridge.ecu.WatchdogConfig):
 *  - per complete, good sensor sample (SENSORS_A then SENSORS_B with the same SEQ): the bound
 *    controller's step, then PITCH_CMD (SEQ echoed) and CTRL_STATUS;
 *  - a sample is bad when a frame fails its CRC or has the wrong length, repeats its alive
 *    counter, is out of the DBC range, its SEQ repeats the last good one or lacks its other
 *    half (stale), the controller step fails/returns NaN, or the controller raises its fault
 *    flag (ECU_CTRL_FLAG_IN_FAULT: a run of invalid inputs; FAULT_OUT_OF_RANGE, CTRL_FLAGS show
 *    it); an alive jump (lost frames) is reported but the fresh sample is used;
 *  - no good sample for timeout_ms is a timeout (seen at a tick);
 *  - a bad sample or a timeout enters HOLD: the last good command for hold_ms, then
 *    RAMP_TO_SAFE towards ECU_CMD_SAFE_RAW (the DBC start value of PITCH_CMD, feathered) by
 *    ramp_step_raw per tick, then SAFE there; in these modes PITCH_CMD + CTRL_STATUS go out at
 *    every tick (SEQ = last good SEQ); a bad sample before any good one feathers at once;
 *  - recover_n good samples in a row return to NORMAL; until then each good sample is
 *    answered with the fallback command (a lockstep simulator never waits);
 *  - wait_first: the watchdog is armed by the first good sample (no timeout in INIT);
 *  - HEARTBEAT_ECU (state = mode, uptime) at power-up and then every ECU_HEARTBEAT_MS.
 * Only frames whose SocketCAN identifier is exactly the standard SENSORS_A/SENSORS_B ID are
 * handled (extended, remote and error frames are ignored, and counted in rx).
 *
 * No libm, no malloc, no statics, no I/O; bounded time per call.
 */
#ifndef ECU_CORE_H
#define ECU_CORE_H

#include <stdint.h>

#include "ecu_ctrl.h"
#include "fowt_can.h"
#include "fowt_can_e2e.h"

/** ECU modes (DBC VAL_ of MODE; 0 so that a zeroed state is INIT). */
enum { ECU_MODE_INIT = 0, ECU_MODE_NORMAL = 1, ECU_MODE_HOLD = 2, ECU_MODE_RAMP = 3, ECU_MODE_SAFE = 4 };

/** Fault bits latched until the next CTRL_STATUS (DBC FAULT_* signals, in this order). */
enum {
    ECU_F_TIMEOUT = 1, ECU_F_CRC = 2, ECU_F_REPEAT = 4, ECU_F_JUMP = 8, ECU_F_STALE = 16,
    ECU_F_RANGE = 32
};

/** The watchdog's documented times; build it with ecu_config(). */
typedef struct {
    int64_t period_ms;     /**< tick [ms], 1..ECU_MAX_PERIOD_MS (the controller's sample time) */
    int64_t timeout_ms;    /**< no good sample this long -> HOLD [ms], 1..ECU_MAX_TIME_MS */
    int64_t hold_ms;       /**< HOLD keeps the last command this long [ms], 0..ECU_MAX_TIME_MS */
    int32_t ramp_step_raw; /**< RAMP_TO_SAFE step per tick, PITCH_CMD raw */
    uint32_t recover_n;    /**< good samples in a row back to NORMAL, 1..ECU_MAX_RECOVER_N */
    int wait_first;        /**< nonzero: the watchdog is armed by the first good sample */
} ecu_cfg_t;

/**
 * Called for every frame the ECU sends (classic CAN, standard ID, @p len bytes); returns 0
 * when the frame was handed to the bus, nonzero when it was dropped (e.g. a full tx queue:
 * the alive counter has advanced all the same, the next tick sends again).
 */
typedef int (*ecu_tx_fn)(void *ctx, uint32_t id, const uint8_t *data, uint8_t len);

/** The ECU's state; the caller owns it (zeroing is not enough: use ecu_core_init()). */
typedef struct {
    ecu_cfg_t cfg;
    const ecu_controller_t *ctrl;
    ecu_tx_fn send;        /**< where the frames go */
    void *send_ctx;
    int mode;              /**< ECU_MODE_* */
    int32_t cmd_raw;       /**< the command being sent (last good, or the fallback), PITCH_CMD raw */
    int64_t t0_ms;         /**< power-up */
    int64_t last_good_ms;  /**< time of the last good sample */
    int64_t fault_ms;      /**< time HOLD was entered */
    int64_t next_tick_ms;
    int64_t next_hb_ms;
    uint16_t last_seq;     /**< SEQ of the last good sample */
    int have_seq;
    uint32_t good_run;     /**< good samples in a row while not NORMAL */
    uint8_t faults;        /**< ECU_F_*, latched until the next CTRL_STATUS */
    uint32_t flags;        /**< the controller's flags of the last good sample */
    fowt_can_e2e_rx_t rx_a, rx_b;
    struct fowt_can_sensors_a_t a; /**< SENSORS_A waiting for its SENSORS_B */
    int have_a;
    uint8_t alive_cmd, alive_status, alive_hb;
    unsigned long rx;      /**< frames handed in */
    unsigned long tx;      /**< frames the bus took */
    unsigned long samples; /**< good samples */
    unsigned long bad;     /**< bad samples */
    unsigned long tx_cmd;  /**< PITCH_CMD frames the bus took */
} ecu_core_t;

/**
 * Build a configuration; 0, or -1 when a value is outside its documented range (the ramp step
 * is rate_dps * period_ms / 1000 deg as PITCH_CMD raw, rounded half up; rate_dps in (0, 100]).
 */
int ecu_config(ecu_cfg_t *cfg, int64_t period_ms, int64_t timeout_ms, int64_t hold_ms,
               double rate_dps, int64_t recover_n, int wait_first);

/** The ECU_DEFAULT_* configuration (can_bridge.ecu.WatchdogConfig's defaults). */
void ecu_config_default(ecu_cfg_t *cfg);

/**
 * Reset @p e to INIT (command ECU_CMD_SAFE_RAW) with @p cfg and the controller, and call the
 * controller's init(); returns its nonzero result (the ECU must not run), else 0.
 */
int ecu_core_init(ecu_core_t *e, const ecu_cfg_t *cfg, const ecu_controller_t *ctrl,
                  ecu_tx_fn tx, void *tx_ctx);

/** Power-up at @p t_ms: the watchdog's and the timers' origin (the first tick is one period later). */
void ecu_core_start(ecu_core_t *e, int64_t t_ms);

/** One received frame at @p t_ms (SocketCAN can_id with its flag bits, @p len data bytes). */
void ecu_core_on_frame(ecu_core_t *e, uint32_t can_id, const uint8_t *data, uint8_t len,
                       int64_t t_ms);

/** The watchdog and the fallback commands of one tick at @p t_ms. */
void ecu_core_on_tick(ecu_core_t *e, int64_t t_ms);

/**
 * The timers at @p t_ms: the tick when due (a late tick is run once and the schedule moves
 * on: an overrun skips, it does not burst), then the heartbeat when due.
 */
void ecu_core_timers(ecu_core_t *e, int64_t t_ms);

/** When the next tick is due [ms] (a main loop waits for frames until then). */
int64_t ecu_core_next_tick(const ecu_core_t *e);

#endif
