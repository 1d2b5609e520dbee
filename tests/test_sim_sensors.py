"""Sensors between plant and controller (sensors.py): encoders, gyro, pitch encoder, seeding."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from sim_python.baseline import BaselinePI
from hosmc.cli import EXIT_OVERSPEED
from hosmc.cli import main as hosmc_main
from sim_python.controller import Measurement
from sim_python.plant import Plant
from sim_python.runner import simulate
from sim_python.scenario import build_inputs, get_scenario, initial_state
from sim_python.sensors import SensorParams, SensorStage


def simulate_main(argv: list[str]) -> int:
    return hosmc_main(["simulate", *argv])

TS = 0.01


def _feed(stage: SensorStage, n: int, rotor_rpm=lambda t: 12.1, rate=lambda t: 0.0,
          pitch=lambda t: 14.77) -> dict[str, np.ndarray]:
    out: dict[str, list[float]] = {"rotor": [], "gen": [], "rate": [], "pitch": []}
    for k in range(n):
        t = k * TS
        m = Measurement(t, rotor_rpm(t), 97.0 * rotor_rpm(t), 1.5, rate(t), pitch(t), 18.0)
        s = stage.measure(m)
        out["rotor"].append(s.rotor_speed_rpm)
        out["gen"].append(s.gen_speed_rpm)
        out["rate"].append(s.platform_pitch_rate_deg_s)
        out["pitch"].append(s.blade_pitch_deg)
        assert (s.platform_pitch_deg, s.hub_wind_m_s) == (1.5, 18.0)  # passed through
    return {k: np.asarray(v) for k, v in out.items()}


def test_encoders_quantise_to_counts_per_window() -> None:
    p = SensorParams()
    o = _feed(SensorStage(p, 1, TS), 6000)
    for key, counts, true in (("gen", p.gen_counts_per_rev, 97 * 12.1),
                              ("rotor", p.rotor_counts_per_rev, 12.1)):
        lsb = 60.0 / (counts * p.gen_window * TS)  # rpm per count in one window
        steps = o[key] / lsb
        assert np.allclose(steps, np.round(steps), atol=1e-6)
        assert np.all(np.abs(o[key] - true) <= lsb)
        assert np.mean(o[key]) == pytest.approx(true, abs=lsb / 500)  # counts are not lost
        assert len(np.unique(o[key])) == 2  # it toggles between neighbouring counts
    wide = _feed(SensorStage(replace(p, gen_window=8), 1, TS), 2000)["gen"]
    assert np.ptp(wide) == pytest.approx(np.ptp(o["gen"]) / 8, rel=1e-9)


def test_encoder_follows_a_speed_ramp_with_half_a_window_of_lag() -> None:
    p = SensorParams(rotor_window=20)
    ramp = 0.5  # rpm/s
    o = _feed(SensorStage(p, 2, TS), 3000, rotor_rpm=lambda t: 12.1 + ramp * t)
    t = np.arange(3000) * TS
    lsb = 60.0 / (p.rotor_counts_per_rev * p.rotor_window * TS)
    err = o["rotor"] - (12.1 + ramp * (t - 0.5 * p.rotor_window * TS))
    assert np.all(np.abs(err[p.rotor_window:]) <= lsb + 1e-9)


def test_gyro_white_noise_and_bias() -> None:
    p = SensorParams(gyro_bias_time=1.0)
    o = _feed(SensorStage(p, 3, TS), 60000)["rate"]
    sigma_w = p.gyro_noise_density * math.sqrt(0.5 / TS)
    assert sigma_w == pytest.approx(0.0495, abs=1e-4)  # 0.007 deg/s/sqrt(Hz) at 100 Hz
    assert np.std(np.diff(o)) / math.sqrt(2) == pytest.approx(sigma_w, rel=0.02)
    bias_only = _feed(SensorStage(replace(p, gyro_noise_density=0.0), 3, TS), 60000)["rate"]
    assert np.std(bias_only) == pytest.approx(p.gyro_bias_instability, rel=0.15)
    r1 = np.corrcoef(bias_only[:-1], bias_only[1:])[0, 1]
    assert r1 == pytest.approx(math.exp(-TS / p.gyro_bias_time), abs=2e-3)


def test_pitch_encoder_resolution() -> None:
    o = _feed(SensorStage(SensorParams(), 4, TS), 500, pitch=lambda t: 14.7712 + 0.013 * t)
    q = o["pitch"] / 0.01
    assert np.allclose(q, np.round(q), atol=1e-9)
    truth = 14.7712 + 0.013 * np.arange(500) * TS
    assert np.all(np.abs(o["pitch"] - truth) <= 0.005 + 1e-12)


def test_seeded_from_the_run_seed() -> None:
    a = _feed(SensorStage(SensorParams(), 7, TS), 300, rate=lambda t: math.sin(t))
    b = _feed(SensorStage(SensorParams(), 7, TS), 300, rate=lambda t: math.sin(t))
    c = _feed(SensorStage(SensorParams(), 8, TS), 300, rate=lambda t: math.sin(t))
    for k in a:
        assert np.array_equal(a[k], b[k])
    assert not np.array_equal(a["rate"], c["rate"])


def test_bad_parameters_name_the_field() -> None:
    with pytest.raises(ValueError, match="gen_counts_per_rev"):
        SensorParams(gen_counts_per_rev=0)
    with pytest.raises(ValueError, match="gyro_bias_time"):
        SensorParams(gyro_bias_time=0.0)


def test_closed_loop_sees_sensed_values_and_logs_true_ones() -> None:
    sc = get_scenario("paper")
    plant = Plant()
    inputs = build_inputs(sc, 30.0, TS / 2, 1)
    x0 = initial_state(sc, plant)
    ideal = simulate(BaselinePI(), inputs, 30.0, x0, plant=plant)
    noisy = simulate(BaselinePI(), inputs, 30.0, x0, plant=plant,
                     sensors=SensorStage(SensorParams(), 1, TS))
    again = simulate(BaselinePI(), inputs, 30.0, x0, plant=plant,
                     sensors=SensorStage(SensorParams(), 1, TS))
    assert np.array_equal(noisy["rotor_speed_rpm"], again["rotor_speed_rpm"])
    assert not np.array_equal(noisy["rotor_speed_rpm"], ideal["rotor_speed_rpm"])
    sensed = noisy.diag["sensed_gen_speed_rpm"]
    lsb = 60.0 / (SensorParams().gen_counts_per_rev * TS)
    assert np.all(np.abs(sensed[1:] - noisy["gen_speed_rpm"][1:]) < 1.5 * lsb)
    assert np.abs(noisy.diag["sensed_platform_pitch_rate_deg_s"]
                  - noisy["platform_pitch_rate_deg_s"]).max() > 0.05
    assert "sensed_gen_speed_rpm" not in ideal.diag


def test_cli_sensors_and_plant_options(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    rc = simulate_main(["--scenario", "paper", "--duration", "20", "--skip", "5",
                        "--controller", "baseline", "--sensors", "on", "--plant",
                        "drivetrain=two-mass", "--plant", "tower_fa=on", "--out", str(out),
                        "--no-plots", "--no-progress"])
    doc = json.loads((out / "metrics.json").read_text())
    assert rc == (EXIT_OVERSPEED if doc["overspeed"] else 0)  # the baseline overspeeds in turbulence
    assert doc["sensors"]["gen_counts_per_rev"] == 4096
    assert doc["plant"]["drivetrain"] == "two-mass" and doc["plant"]["tower_fa"] is True
    capsys.readouterr()
    for bad, field in ((["--plant", "tower_fa=maybe"], "tower_fa"),
                       (["--plant", "drivetrain=3"], "drivetrain"),
                       (["--plant", "k_shaft=-1"], "k_shaft"),
                       (["--plant", "nonsense"], "KEY=VALUE")):
        assert simulate_main(["--duration", "10"] + bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("hosmc simulate: error: --plant:")
        assert field in err[0]
