"""The hosts' answer to the controller's fault flag (``<P>_FLAG_IN_FAULT``) or to lost data:
hold the last command for :data:`HOLD_S`, then ramp towards the safe (feathered) pitch at
:data:`RATE_DPS`, then stay there until valid samples return.

One place for both numbers: the ECU's watchdog defaults (``can_bridge.ecu.WatchdogConfig``,
``ECU_DEFAULT_HOLD_MS`` / ``ECU_DEFAULT_RATE_DPS`` in its C) and the DISCON library
(``codegen.discon``, ``DW_FAULT_HOLD_S`` / ``DW_FAULT_RATE_DPS``) take them from here.
"""

from __future__ import annotations

#: how long the last good command is held before the ramp starts [s]
HOLD_S = 0.5
#: the ramp's rate towards the safe pitch [deg/s] (the shipped laws' rate_max: no faster than the law)
RATE_DPS = 8.0
