/**
 * @file ecu_ctrl.h
 * @brief Interface between the ECU main loop (ecu_main.c) and a controller step.
 *
 * The ECU decodes SENSORS_A/SENSORS_B with the cantools-generated codec and hands the
 * controller both the raw bus integers (what a fixed-point controller consumes) and the same
 * values as float. Every raw value has at most 21 significant bits and a 2^-k scale, so the
 * float fields are exact.
 */
#ifndef ECU_CTRL_H
#define ECU_CTRL_H

#include <stdint.h>

/** One controller sample as received. */
typedef struct {
    uint16_t seq;                   /**< sample number mod 4096 */
    uint32_t rotor_speed_q16;       /**< rotor speed, rpm, Q.16, 0..30 */
    int32_t platform_pitch_q14;     /**< platform pitch, deg, Q.14, -30..30 */
    int32_t platform_pitch_rate_q14; /**< platform pitch rate, deg/s, Q.14, -10..10 */
    int32_t blade_pitch_q12;        /**< measured blade pitch, deg, Q.12, -5..95 */
    float rotor_speed_rpm;          /**< = rotor_speed_q16 * 2^-16, exact */
    float platform_pitch_deg;       /**< = platform_pitch_q14 * 2^-14, exact */
    float platform_pitch_rate_dps;  /**< = platform_pitch_rate_q14 * 2^-14, exact */
    float blade_pitch_deg;          /**< = blade_pitch_q12 * 2^-12, exact */
} sensors_t;

/**
 * A controller bound to the ECU. step() returns 0 on success (negative: no command this
 * sample, the ECU holds); *pitch_cmd_deg must be finite (the ECU clamps it to -5..95 deg and
 * treats NaN as a failed step); *flags is reported in CTRL_STATUS (low 16 bits).
 */
typedef struct {
    int (*step)(void *ctx, const sensors_t *s, float *pitch_cmd_deg, uint32_t *flags);
    float (*w_norm)(void *ctx); /**< adaptation norm |w| for CTRL_STATUS, may be NULL */
    void *ctx;
    /** Called once before the main loop, may be NULL; nonzero: the ECU exits with status 1. */
    int (*init)(void *ctx);
    /**
     * Preferred over step() when not NULL: the command already as the PITCH_CMD raw value
     * (deg, Q.16), rounded by the binding with the DBC rule (round half up), so that f64
     * outputs need not pass through float. Returns nonzero for "no command" (e.g. NaN); the
     * ECU clamps the raw value to -5..95 deg.
     */
    int (*step_q16)(void *ctx, const sensors_t *s, int32_t *pitch_cmd_q16, uint32_t *flags);
    /** Preferred over w_norm() when not NULL: |w| as the W_NORM raw value (Q.12, saturated). */
    uint32_t (*w_norm_q12)(void *ctx);
} ecu_controller_t;

/** The controller the ECU program runs; defined by the binding file linked with ecu_main.c. */
extern const ecu_controller_t ECU_CONTROLLER;

#endif
