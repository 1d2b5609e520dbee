/*
 * ecu_ctrl_passthrough.c - placeholder controller binding for the ECU's logic (ecu_core.c): the
 * command is the measured blade pitch (its Python twin: can_bridge.ecu.passthrough). Lets the
 * ECU program and its watchdog be tested without the generated controller
 * (fowt_hosmc_step_<t>), which is bound in its own binding file. A measured platform pitch
 * in [FAULT_PITCH_LO, FAULT_PITCH_HI] deg (inside the DBC range, away from its ends, far from
 * any sea state) stands for a controller in fault (a run of invalid inputs): it reports
 * ECU_CTRL_FLAG_IN_FAULT, which the FOWT binding's controller cannot raise behind the ECU's
 * own DBC range checks, so that the watchdog's answer to it can be tested.
 */
#include <stddef.h>

#include "ecu_ctrl.h"

#define FAULT_PITCH_LO 20.0f /* the fault band of the test hook [deg] (can_bridge.ecu.PASSTHROUGH_FAULT_DEG) */
#define FAULT_PITCH_HI 25.0f

static int passthrough_step(void *ctx, const sensors_t *s, float *pitch_cmd_deg, uint32_t *flags)
{
    (void)ctx;
    *pitch_cmd_deg = s->blade_pitch_deg;
    *flags = (s->platform_pitch_deg >= FAULT_PITCH_LO && s->platform_pitch_deg <= FAULT_PITCH_HI) ?
             ECU_CTRL_FLAG_IN_FAULT : 0u;
    return 0;
}

const ecu_controller_t ECU_CONTROLLER = {
    .step = passthrough_step, .w_norm = NULL, .ctx = NULL,
    .init = NULL, .step_raw = NULL, .w_norm_raw = NULL,
};
