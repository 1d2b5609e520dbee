/*
 * ecu_ctrl_passthrough.c - placeholder controller binding for the ECU's logic (ecu_core.c): the
 * command is the measured blade pitch (its Python twin: can_bridge.ecu.passthrough). Lets the
 * ECU program and its watchdog be tested without the generated controller
 * (fowt_hosmc_step_<t>), which is bound in its own binding file.
 */
#include <stddef.h>

#include "ecu_ctrl.h"

static int passthrough_step(void *ctx, const sensors_t *s, float *pitch_cmd_deg, uint32_t *flags)
{
    (void)ctx;
    *pitch_cmd_deg = s->blade_pitch_deg;
    *flags = 0u;
    return 0;
}

const ecu_controller_t ECU_CONTROLLER = {
    .step = passthrough_step, .w_norm = NULL, .ctx = NULL,
    .init = NULL, .step_raw = NULL, .w_norm_raw = NULL,
};
