"""The soak (can_bridge/soak.py), short: every fault at once on the simulator's clock, and the
classification of real-time deadline misses. ``make soak`` runs the long versions (600 s real
time over vcan with the C ECU, 3600 s of faults); tests/test_vcan_soak.py the short real-time one."""

from __future__ import annotations

import json
from pathlib import Path

import can
import pytest

from can_bridge import soak
from can_bridge.sil_controller import SilController, SilSimNode, miss_causes

#: every kind of fault, one silence long enough to reach SAFE (the soak's mix, shortened)
SHORT = soak.ALL_FAULTS.replace("silence=100s-115s,silence_every=300s", "silence=8s-23s,silence_every=100s")


def test_fault_soak_short(tmp_path: Path) -> None:
    assert soak.main(["faults", "--duration", "30", "--fault", SHORT, "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "faults.json").read_text())
    assert all(c["ok"] for c in doc["checks"]), doc["checks"]
    (w,) = doc["silences"]
    assert w["ok"] and 0.7 < w["time_to_safe_s"] <= w["bound_s"] and w["recovered_after_s"] < 0.2
    inj = doc["injected"]
    assert all(inj.get(k, 0) > 0 for k in ("lost", "duplicated", "reordered", "flipped", "babble", "silenced"))
    assert doc["commands"]["unaccounted"] == 0 and doc["commands"]["lost_injected"] > 0
    assert doc["ecu_summary"]["bad"] > 100 and doc["ecu_mode_entries"]["HOLD"] > 10
    md = (tmp_path / "soak.md").read_text()
    assert "| 8-23 |" in md and "| SAFE within its bound every time the data stops | pass |" in md
    assert json.loads((tmp_path / "soak.json").read_text())["faults"]["checks"] == doc["checks"]


def test_soak_usage_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert soak.main(["faults", "--duration", "-1", "--out", str(tmp_path)]) == 2
    assert soak.main(["faults", "--fault", "silence_every=2s", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[0].startswith("soak: error: --duration") and "silence_every" in err[1]


def test_deadline_misses_are_classified() -> None:
    """Hand-made timings through the real classifier: one of each cause, one on time."""
    with can.Bus(interface="virtual", channel="soak-miss-causes") as bus:
        c = SilController(SilSimNode(bus), ts=0.01, mode="realtime")
    ms = 1e-3
    # (SEQ, tick, send [perf s], send [epoch s]); the epoch clock runs 1000 s ahead of perf
    c.sends = [(k, k * 10 * ms, k * 10 * ms + (5 * ms if k == 1 else 0.1 * ms), 1000 + k * 10 * ms
                + (5 * ms if k == 1 else 0.1 * ms)) for k in range(5)]
    c.samples = [(k * 0.01, 1, 0.0, k == 0) for k in range(5)]
    # (SEQ, read [perf s], on the bus [epoch s])
    c.arrivals = [(0, 2 * ms, 1000 + 1.5 * ms),                # on time
                  (1, 19 * ms, 1000 + 18 * ms),                # its sensors went out 5 ms late
                  (2, 29.5 * ms, 1000 + 29 * ms),              # on the bus 9 ms after its tick
                  (4, 52 * ms, 1000 + 43 * ms)]                # on the bus in time, read late
    got = miss_causes(c)                                       # sample 3: never came
    assert {k: got[k] for k in ("host_stall", "late_command", "lost_frame")} == \
        {"host_stall": 2, "late_command": 1, "lost_frame": 1}
    assert [(m["sample"], m["cause"]) for m in got["misses"]] == \
        [(1, "host_stall"), (2, "late_command"), (3, "lost_frame"), (4, "host_stall")]
    assert got["misses"][1]["command_on_bus_after_tick_ms"] == pytest.approx(9.0)
