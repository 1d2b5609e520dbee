"""What a turbine engineer opens: the .outb each run writes (read back with openfast-io's
reader, OpenFAST's channel names and units), and the metrics a turbine engineer reads in
metrics.json (duty cycle, reversals, overspeed, DELs), checked against the series they come from."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hosmc import cli
from sim_python.controller import ControllerContext
from sim_python.fatigue import damage_equivalent_load
from sim_python.metrics import ROTOR_SPEED_LIMIT_RPM, series_metrics, turbine_metrics
from sim_python.outputs import outb_name, read_outb, write_outb
from sim_python.registry import make_controller
from sim_python.run import Case


@pytest.fixture(scope="module")
def flexible_run():
    case = Case(duration=40.0, plant=("drivetrain=two-mass", "tower_fa=on"), seed=2)
    return case.setup().run(make_controller("baseline", ControllerContext(ts=case.ts)))


def test_outb_reads_back_with_openfast_io(flexible_run, tmp_path: Path) -> None:
    r = flexible_run
    p = write_outb(r, tmp_path / outb_name(r.name), "test run")
    from openfast_io.FAST_output_reader import FASTOutputFile

    f = FASTOutputFile(str(p))  # the reader OpenFAST's own Python tools use
    assert f.info["description"] == "test run"
    names = f.info["attribute_names"]
    assert names[:6] == ["Time", "Wind1VelX", "Wave1Elev", "RotSpeed", "GenSpeed", "BldPitch1"]
    assert {"GenPwr", "GenTq", "PtfmPitch", "PtfmSurge", "PtfmHeave", "RotThrust", "LSShftTq", "TTDspFA"} <= set(names)
    d = read_outb(p)
    units = {k: u for k, (u, _) in d.items()}
    assert units["RotSpeed"] == "rpm" and units["GenPwr"] == "kW" and units["RotThrust"] == "kN"
    assert units["GenTq"] == "kN-m" and units["PtfmPitch"] == "deg" and units["Time"] == "s"
    n = r["t"].size
    assert f.data.shape == (n, len(names))
    # float64, uncompressed: the values come back exactly, converted to OpenFAST's units
    assert np.array_equal(d["RotSpeed"][1], r["rotor_speed_rpm"])
    assert np.array_equal(d["BldPitch1"][1], r["blade_pitch_deg"])
    assert np.array_equal(d["GenPwr"][1], r["elec_power_w"] * 1e-3)
    assert np.array_equal(d["RotThrust"][1], r["rotor_thrust_n"] * 1e-3)
    assert np.allclose(d["Time"][1], r["t"], rtol=0, atol=1e-9)
    pcrunch = pytest.importorskip("pCrunch", reason="pcrunch (the test extra) is not installed")
    o = pcrunch.read(str(p))  # NREL's post-processor opens it too
    assert list(o.channels) == names and np.array_equal(o["RotThrust"], d["RotThrust"][1])


def test_rigid_plant_outb_has_no_shaft_or_tower_channel(tmp_path: Path) -> None:
    case = Case(scenario="constant", duration=5.0)
    r = case.setup().run(make_controller("baseline", ControllerContext(ts=case.ts)))
    d = read_outb(write_outb(r, tmp_path / "b.outb"))
    assert "LSShftTq" not in d and "TTDspFA" not in d and "RotThrust" in d
    # the thrust the runner logs is the plant's own (Plant.loads at the first sample)
    setup = case.setup()
    assert r["rotor_thrust_n"][0] == pytest.approx(setup.plant.loads(setup.x0.as_list(), setup.inputs.wind[0])[0],
                                                   rel=1e-12)


def test_turbine_metrics_by_hand() -> None:
    # pitch: a triangle of +-1 deg/s for 60 s after a 10 s skip; speed crossing the limit
    dt = 0.1
    t = np.arange(0.0, 70.0 + dt / 2, dt)
    tri = np.abs(((t - 10.0) % 4.0) - 2.0)  # 0..2 deg, rate +-1 deg/s, period 4 s
    beta = 5.0 + tri
    speed = np.where((t > 30.0) & (t <= 32.0), ROTOR_SPEED_LIMIT_RPM + 0.5, 12.1)
    power = np.full_like(t, 5e6)
    thrust = 400.0 + 50.0 * np.cos(2 * math.pi * 0.25 * (t - 10.0))
    m = turbine_metrics(t, speed, beta, power, skip=10.0, platform_pitch_deg=np.full_like(t, 2.0),
                        loads={"rotor_thrust_kn": thrust}, pitch_rate_limit_deg_s=8.0)
    base = series_metrics(t, speed, beta, power, skip=10.0, extra={"rotor_thrust_kn": thrust})
    for k in base:  # the extension leaves every series_metrics figure as it was
        if k != "rotor_thrust_kn":
            assert m[k] == base[k]
    assert m["actuator_duty_cycle"] == pytest.approx(1.0 / 8.0, rel=1e-9)
    assert m["blade_pitch_rate_rms_deg_s"] == pytest.approx(1.0, rel=1e-9)
    assert m["blade_pitch_travel_deg"] == pytest.approx(60.0, rel=1e-9)
    assert m["pitch_reversals_per_min"] == pytest.approx(29 / 1.0, rel=1e-9)  # every 2 s, 60 s
    assert m["overspeed_s"] == pytest.approx(2.0, abs=dt / 2)
    assert m["overspeed_ratio"] == pytest.approx((ROTOR_SPEED_LIMIT_RPM + 0.5) / ROTOR_SPEED_LIMIT_RPM)
    assert m["platform_pitch_deg"] == {"mean": 2.0, "std": 0.0}
    th = m["rotor_thrust_kn"]
    assert th["wohler_m"] == 4.0
    assert th["del_1hz"] == pytest.approx(100.0 * 0.25 ** 0.25, rel=1e-9)
    assert th["mean"] == pytest.approx(400.0, abs=0.5) and th["absmax"] == pytest.approx(450.0)


def test_simulate_writes_outb_and_turbine_metrics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sim"
    rc = cli.main(["simulate", "--controller", "baseline", "--duration", "30", "--skip", "10",
                   "--wind-speed", "16", "--out", str(out), "--no-plots", "--no-progress"])
    doc = json.loads((out / "metrics.json").read_text())
    assert rc == (cli.EXIT_OVERSPEED if doc["overspeed"] else 0)  # the baseline overspeeds in turbulence
    assert doc["load_case"]["wind_speed_m_s"] == 16.0
    m = doc["controllers"]["baseline"]
    for key in ("blade_pitch_travel_deg", "blade_pitch_rate_rms_deg_s", "actuator_duty_cycle",
                "pitch_reversals_per_min", "pitch_jump_max_deg", "overspeed_s", "rotor_speed_limit_rpm"):
        assert math.isfinite(m[key])
    assert m["pitch_rate_limit_deg_s"] == 8.0 and m["rotor_speed_limit_rpm"] == pytest.approx(13.31)
    d = read_outb(out / "baseline.outb")
    w = d["Time"][1] >= 10.0
    tw = d["Time"][1][w]
    # the DEL in metrics.json is the DEL of the .outb's RotThrust over the window
    assert m["rotor_thrust_kn"]["del_1hz"] == pytest.approx(
        damage_equivalent_load(d["RotThrust"][1][w], float(tw[-1] - tw[0]), 4.0), rel=1e-9)
    assert m["gen_power_w"]["mean"] == pytest.approx(np.mean(d["GenPwr"][1][w]) * 1e3, rel=1e-12)
    table = (out / "table1.md").read_text()
    assert "rotor thrust DEL 1 Hz, m = 4 [kN]" in table and "actuator duty cycle" in table


def test_vectorised_thrust_lookup_is_the_scalar_one() -> None:
    from sim_python.rotor import load_rotor_table

    table = load_rotor_table()
    rng = np.random.default_rng(3)
    tsr = rng.uniform(0.0, 16.0, 400)  # beyond both ends of the 2..14.5 grid: clamped
    pitch = rng.uniform(-8.0, 35.0, 400)
    got = table.ct_series(tsr, pitch)
    want = np.array([table.ct_at(a, b) for a, b in zip(tsr, pitch)])
    assert np.allclose(got, want, rtol=1e-14, atol=1e-15)
