"""SIL over real SocketCAN vcan (inside user-mode Linux, see .ci/vcan-tests): lockstep equality
with the in-process loop for the Python controller node and for the generated C ECU program
(every format), and the C ECU's watchdog under injected faults in real time.

The C programs are built on the host by ``python -m can_bridge.prebuild`` (build/vcan/).
"""

from __future__ import annotations

import pytest

from can_bridge import fault_table, sil
from can_bridge.codec import Mode
from can_bridge.ecu import WatchdogConfig
from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from tests.test_can_sil import assert_same_channels, config, reference

pytestmark = pytest.mark.vcan

# Short watchdog times so that hold + the whole ramp fit in a few seconds of real time.
FAST = WatchdogConfig(timeout_ms=100, hold_ms=200, rate_dps=50.0)


@pytest.mark.parametrize("ecu, fmt, duration", [
    ("python", "q", 3.0), ("c", "q", 10.0), ("c", "f32", 3.0), ("c", "f64", 3.0)])
def test_lockstep_vcan_equals_in_process(vcan_channel: str, ecu: str, fmt: str,
                                         duration: float) -> None:
    out = sil.run(config(duration, bus=f"socketcan:{vcan_channel}", ecu=ecu, fmt=fmt))
    assert_same_channels(reference(fmt, duration), out.result)
    n = int(duration / 0.01)
    acc = out.accounting
    assert acc["sent"] == acc["received"] == n and acc["unaccounted"] == 0, acc
    assert out.controller.cmds.modes == {"NORMAL": n}
    assert out.ecu_summary["samples"] == n and out.ecu_summary["bad"] == 0
    # CTRL_STATUS carries |w| of the generated controller: it moves where the law has a network,
    # it is 0 for the default law (fowt_r2_implicit.toml: [rbfnn] enabled = false)
    st = out.controller.last_status
    assert st is not None
    assert (st.w_norm > 0) if shipped(DEFAULT_FOWT_SPEC).spec.rbfnn.enabled else (st.w_norm == 0.0)
    print(f"\nlockstep {ecu}/{fmt} over {vcan_channel}: {duration / out.wall_time_s:.1f}x "
          f"real time incl. start-up, latency {out.latency()['sensor_to_command']}")


def test_c_and_python_ecu_report_the_same_status(vcan_channel: str) -> None:
    """Same sensors -> the same last CTRL_STATUS (flags, |w| to the Q.12 bit) from both ECUs."""
    runs = [sil.run(config(2.0, bus=f"socketcan:{vcan_channel}", ecu=e, fmt="q")) for e in ("python", "c")]
    a, b = (r.controller.last_status for r in runs)
    assert a is not None and a == b


@pytest.mark.parametrize("case, spec", [
    ("silence", "silence=1s-4s"), ("loss", "loss=0.05,seed=3"), ("bitflip", "bitflip=0.05,seed=6"),
    ("dup", "dup=0.05,seed=4"), ("babble", "babble=0.3,babble_burst=8,seed=7")])
def test_c_ecu_watchdog_under_faults_realtime(vcan_channel: str, case: str, spec: str) -> None:
    row = fault_table.run_case(case, spec, ecu="c", bus=f"socketcan:{vcan_channel}",
                               duration=5.0 if case == "silence" else 2.0, watchdog=FAST)
    acc = row["commands"]
    assert row["non_finite_commands"] == 0 and row["out_of_range_commands"] == 0
    assert 0 < row["max_abs_command_deg"] <= 95.0
    # faults are injected on the simulator's side only: the bus itself must lose nothing
    assert acc["unaccounted"] == 0 and acc["sent"] == acc["received"] > 0, acc
    if case == "silence":
        assert row["time_to_safe_s"] is not None and row["modes"].get("SAFE", 0) > 0
        # documented bound plus slack for UML scheduling (real time on a shared CPU)
        assert row["time_to_safe_s"] <= row["safe_bound_s"] + 0.5, row
        assert row["time_to_recover_s"] is not None and row["final_mode"] == int(Mode.NORMAL)
    elif case in ("loss", "bitflip", "dup"):
        assert row["ecu_bad_samples"] > 0 and row["modes"].get("HOLD", 0) > 0
    print(f"\n{case}: {row}")
