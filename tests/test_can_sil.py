"""SIL on the host (python-can virtual bus): the generated ECU, lockstep equality with the
in-process loop, every fault case, the CAN log round trip and ``hosmc sil`` end to end.

The same on real SocketCAN (and the C ECU program) is tests/test_vcan_sil.py.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from can_bridge import codec, fault_table, gen_ecu, prebuild, sil
from can_bridge.codec import Mode
from can_bridge.ecu import WatchdogConfig, layout
from can_bridge.log import decode_log, read_log
from codegen.controller import DEFAULT_FOWT_SPEC, build, shipped
from codegen.spec import parse, shipped_spec
from codegen.toolchain import C_FLAGS
from hosmc import cli
from sim_python.plant import Plant
from sim_python.run import Case
from sim_python.runner import SimResult, simulate
from sim_python.scenario import build_inputs, get_scenario, initial_state

ROOT = Path(__file__).resolve().parent.parent
CTRL = shipped(DEFAULT_FOWT_SPEC)  # the law the ECU and SIL run


def config(duration: float, **kw) -> sil.SilConfig:
    return sil.SilConfig(case=Case(duration=duration), **kw)


def reference(fmt: str, duration: float) -> SimResult:
    """The in-process loop with the DBC quantisation (the lockstep reference)."""
    return sil.reference(config(duration, fmt=fmt))


def assert_same_channels(ref: SimResult, got: SimResult) -> None:
    for k in ref.channels:
        a, b = ref.channels[k], got.channels[k]
        assert a.shape == b.shape, k
        bad = np.flatnonzero(a.view(np.int64) != b.view(np.int64))  # bits, not ==
        assert bad.size == 0, f"{k} differs first at sample {bad[0]}: {a[bad[0]]!r} vs {b[bad[0]]!r}"


# ---- generated ECU ------------------------------------------------------------------------

def test_generated_ecu_is_what_the_generator_makes(golden) -> None:
    files = gen_ecu.render(CTRL)
    assert set(files) == {"ecu_core.h", "ecu_core.c", "ecu_main.c", "ecu_ctrl.h",
                          *(gen_ecu.binding_name(f) for f in gen_ecu.FORMATS)}
    assert files == gen_ecu.render(CTRL)  # deterministic
    golden(ROOT / "generated_c" / gen_ecu.SUBDIR, files)
    q = files["ecu_ctrl_fowt_q.c"]
    f = layout(CTRL).pitch_cmd_frac
    assert f"hosmc_q_shift64(raw, {f - 16})" in q  # Q.f -> the DBC's Q.16, round half up
    assert "fowt_hosmc_step_q" in q and "in.rotor_speed = (int32_t)s->rotor_speed_raw;" in q
    assert "0x1p-16f" in files["ecu_ctrl_fowt_f32.c"]
    h = files["ecu_ctrl.h"]  # the bus contract from the DBC, the defaults from WatchdogConfig
    assert "#define ECU_CMD_SAFE_RAW (5898240)" in h and "#define ECU_CMD_MIN_RAW (-327680)" in h
    wd = WatchdogConfig()
    for key, val in (("PERIOD_MS", wd.period_ms), ("TIMEOUT_MS", wd.timeout_ms), ("HOLD_MS", wd.hold_ms),
                     ("RECOVER_N", wd.recover_n), ("WAIT_FIRST", int(wd.wait_first))):
        assert f"#define ECU_DEFAULT_{key} {val}\n" in h


def test_generated_ecu_builds_for_every_format_with_strict_flags() -> None:
    built = prebuild.ensure_built()
    for fmt in gen_ecu.FORMATS:
        exe = built[f"ecu_fowt_{fmt}"]
        assert exe.exists()
        # the binary refuses a missing interface with status 1, not a crash
        proc = subprocess.run([str(exe), "-i", "nosuchcan0", "-d", "1"], capture_output=True,
                              text=True, timeout=10)
        assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "-Werror" in C_FLAGS and "-Wconversion" in C_FLAGS


def test_generator_rejects_a_dbc_mismatch() -> None:
    import tomllib

    data = tomllib.loads(shipped_spec(DEFAULT_FOWT_SPEC).read_text())
    data["io"]["input"][0]["frac"] = 15
    with pytest.raises(gen_ecu.GenEcuError, match="rotor_speed.*frac 15"):
        gen_ecu.render(build(parse(data, "f.toml")))


# ---- lockstep equality --------------------------------------------------------------------

@pytest.mark.parametrize("fmt", ["q", "f32", "f64"])
def test_lockstep_virtual_equals_in_process(fmt: str) -> None:
    duration = 10.0 if fmt == "q" else 5.0
    out = sil.run(config(duration, bus="virtual", ecu="python", fmt=fmt))
    assert_same_channels(reference(fmt, duration), out.result)
    cmd = out.result["pitch_cmd_deg"]
    assert np.all(cmd * 65536 == np.round(cmd * 65536))  # Q.16 on the bus
    assert np.std(cmd) > 0.1  # the controller is doing something
    n = int(duration / 0.01)
    assert out.accounting == {"sent": n, "received": n, "lost_injected": 0,
                              "duplicated_injected": 0, "pending": 0, "unaccounted": 0}
    assert out.controller.misses == 0 and out.controller.cmds.modes == {"NORMAL": n}


def test_quantisation_matters() -> None:
    """Without the DBC quantisation the f64 loop differs: the equality above is not vacuous."""
    from sim_python.controller import ControllerContext
    from sim_python.registry import make_controller

    sc, plant = get_scenario("paper"), Plant()
    raw = simulate(make_controller("rbfnn-hosmc-c:f64", ControllerContext()),
                   build_inputs(sc, 2.0, 0.005, 1), 2.0, initial_state(sc, plant), plant=plant)
    assert not np.array_equal(raw["pitch_cmd_deg"], reference("f64", 2.0)["pitch_cmd_deg"])


# ---- faults -------------------------------------------------------------------------------

@pytest.mark.parametrize("case", sorted(fault_table.CASES))
def test_fault_case_virtual_python_ecu(case: str) -> None:
    row = fault_table.run_case(case, fault_table.CASES[case], duration=20.0)
    acc = row["commands"]
    assert row["non_finite_commands"] == 0 and row["out_of_range_commands"] == 0
    assert 0 < row["max_abs_command_deg"] <= 95.0
    assert acc["unaccounted"] == 0, acc  # every PITCH_CMD sent is received, dropped or held
    assert acc["sent"] >= 1900
    if case in ("loss", "dup", "reorder", "bitflip"):
        assert row["ecu_bad_samples"] > 0 and row["modes"].get("HOLD", 0) > 0
    if case == "loss":
        assert acc["lost_injected"] > 0 and acc["received"] < acc["sent"]
    if case == "dup":
        assert acc["duplicated_injected"] > 0 and row["rejected"]["alive_repeat"] > 0
    if case == "bitflip":
        assert row["rejected"]["crc_error"] > 0
    if case in ("none", "delay", "babble"):
        assert row["modes"] == {"NORMAL": acc["received"]}
    if case == "silence":
        wd = WatchdogConfig()
        assert row["time_to_safe_s"] is not None
        assert wd.timeout_ms / 1000 + wd.hold_ms / 1000 < row["time_to_safe_s"]
        assert row["time_to_safe_s"] <= row["safe_bound_s"]
        assert row["time_to_recover_s"] is not None
        assert row["time_to_recover_s"] <= (wd.recover_n + 1) * wd.period_ms / 1000
        assert row["final_mode"] == int(Mode.NORMAL)
    else:
        assert row["time_to_safe_s"] is None  # never feathered by a transient fault


def test_fault_table_command_writes_markdown_and_json(tmp_path: Path) -> None:
    rc = fault_table.main(["--out", str(tmp_path), "--duration", "3", "--case", "loss",
                           "--case", "none"])
    assert rc == 0
    rows = json.loads((tmp_path / "fault_table.json").read_text())
    assert [r["case"] for r in rows] == ["loss", "none"]
    md = (tmp_path / "fault_table.md").read_text()
    assert "| loss | `loss=0.05,seed=3` |" in md and "unaccounted" in md


# ---- real time, log, CLI ------------------------------------------------------------------

def test_realtime_virtual_counts() -> None:
    out = sil.run(config(1.0, bus="virtual", ecu="python", mode="realtime"))
    lat = out.latency()
    assert lat["samples"] == 100 and len(out.controller.jitter) == 100
    # answered in time, plus the misses (never answered, or answered after the deadline)
    n_ok = sum(1 for *_, on_time in out.controller.samples if on_time)
    assert n_ok + lat["deadline_misses"] == 100 and lat["sensor_to_command"]["n"] >= n_ok
    causes = lat["miss_causes"]
    assert causes["host_stall"] + causes["late_command"] + causes["lost_frame"] == lat["deadline_misses"]
    assert out.accounting["unaccounted"] == 0 and out.accounting["sent"] >= 90
    print(f"\nrealtime virtual: {lat}")


def test_log_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "can.blf"
    out = sil.run(config(1.0, bus="virtual", log_path=path))
    frames = list(read_log(path))
    decoded = decode_log(path)
    names = [f.name for f in decoded]
    assert names.count(codec.PITCH_CMD) == out.accounting["received"] == 100
    assert names.count(codec.SENSORS_A) == names.count(codec.SENSORS_B) == 100
    assert all(f.e2e is codec.E2EStatus.OK and f.error is None for f in decoded if f.name)
    cmds = [f.signals["PITCH_CMD"] for f in decoded if f.name == codec.PITCH_CMD]
    assert cmds == list(out.result["pitch_cmd_deg"])  # the log carries the applied commands
    sent = [f for f in frames if not f.is_rx]
    assert {codec.name_of(f.arbitration_id) for f in sent} == {codec.SENSORS_A, codec.SENSORS_B}


def test_hosmc_sil_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = cli.main(["sil", "--bus", "virtual", "--duration", "5", "--out", str(tmp_path),
                   "--no-plots", "--reference"])
    assert rc == 0
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert set(doc) >= {"controllers", "sim_time_s", "wall_time_s"}
    (name, m), = doc["controllers"].items()
    assert name == "sil-python-q" and m["finite"] and "rotor_speed_rpm" in m
    s = doc["sil"]
    assert s["bus"] == "virtual" and s["interface"] == "virtual" and s["mode"] == "lockstep"
    assert s["reference"] == {"equal": True, "differing_channels": []}
    assert s["commands"]["unaccounted"] == 0 and s["latency"]["sensor_to_command"]["n"] == 500
    assert s["log_frames"]["PITCH_CMD"] == 500
    out = capsys.readouterr().out
    assert "| mean rotor speed [rpm] |" in out and "bit for bit: True" in out


@pytest.mark.parametrize("argv, option", [
    (["--ecu", "c"], "--ecu c"),
    (["--bus", "nosuch"], "--bus"),
    (["--format", "q15"], "--format"),
    (["--fault", "loss=x"], "--fault"),
    (["--duration", "0"], "--duration"),
    (["--duration", "0.03"], "--duration: must cover at least 4 controller samples"),
    (["--realtime", "--fault", "silence_every=3s"], "--fault: fault spec: silence_every='3s' needs silence"),
    (["--realtime", "--bus", "socketcan:nosuchcan0"], "--bus socketcan:nosuchcan0: no network interface"),
    (["--realtime", "--ecu", "c"], "--ecu c"),
    (["--scenario", "moon"], "--scenario"),
    (["--ecu", "c", "--bus", "socketcan:vcan0", "--fault", "loss=0.1"], "--fault"),
    (["--seed", "-3"], "--seed"),
    (["--bus", "socketcan:nosuchcan0"], "--bus socketcan:nosuchcan0: no network interface"),
])
def test_hosmc_sil_bad_arguments(argv: list[str], option: str, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sil", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"hosmc sil: error: {option}"), err
