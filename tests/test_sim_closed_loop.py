"""Closed loops: baseline regulation, 600 s runs without NaN or limit violations,
repeatability, and the sign of the HOSMC input map."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim_python.baseline import BaselinePI
from sim_python.hosmc_prototype import (DEFAULT_PARAMS, HosmcFowt, input_gain_from_plant,
                                        params_by_name)
from sim_python.metrics import compute_metrics
from sim_python.plant import Plant
from sim_python.runner import simulate
from sim_python.scenario import build_inputs, get_scenario, initial_state, with_changes


def _run(ctrl, sc, duration, seed=1, x0_wind=None):
    plant = Plant()
    inputs = build_inputs(sc, duration, ctrl.ts / 2.0, seed)
    x0 = plant.trim(x0_wind).state if x0_wind else initial_state(sc, plant)
    return simulate(ctrl, inputs, duration, x0, plant=plant)


@pytest.mark.parametrize("wind,pitch", [(14.0, 8.58), (18.0, 14.77), (20.0, 17.35)])
def test_baseline_holds_rated_speed_at_constant_wind(wind: float, pitch: float) -> None:
    sc = with_changes(get_scenario("constant"), value=wind)
    r = _run(BaselinePI(), sc, 300.0, x0_wind=16.0)  # start off the operating point
    last = r["t"] >= 200.0
    assert np.mean(r["rotor_speed_rpm"][last]) == pytest.approx(12.1, abs=0.02)
    assert np.std(r["rotor_speed_rpm"][last]) < 0.05
    assert np.mean(r["blade_pitch_deg"][last]) == pytest.approx(pitch, abs=0.1)
    if wind == 18.0:
        assert np.mean(r["platform_surge_m"][last]) == pytest.approx(4.93, abs=0.3)
        assert np.mean(r["platform_pitch_deg"][last]) == pytest.approx(1.69, abs=0.1)


def _check_limits(r) -> None:
    for k, v in r.channels.items():
        assert np.all(np.isfinite(v)), k
    b = r["blade_pitch_deg"]
    assert b.min() >= 0.0 and b.max() <= 90.0
    assert np.abs(r["blade_pitch_rate_deg_s"]).max() <= 8.0 + 1e-9
    assert 4.0 < r["rotor_speed_rpm"].min() and r["rotor_speed_rpm"].max() < 20.0
    assert np.abs(r["platform_pitch_deg"]).max() < 15.0


def test_paper_scenario_600s_baseline_and_hosmc() -> None:
    sc = get_scenario("paper")
    rb = _run(BaselinePI(), sc, 600.0)
    rh = _run(HosmcFowt(), sc, 600.0)
    _check_limits(rb)
    _check_limits(rh)
    mb, mh = compute_metrics(rb), compute_metrics(rh)
    assert 11.5 < mb["rotor_speed_rpm"]["mean"] < 12.6
    assert 11.5 < mh["rotor_speed_rpm"]["mean"] < 12.6
    # The tuned HOSMC regulates speed better than the slow floating baseline.
    assert mh["rotor_speed_rpm"]["std"] < mb["rotor_speed_rpm"]["std"]
    assert mh["rbfnn_share"] is not None and math.isfinite(mh["rbfnn_share"])


def test_same_seed_identical_results() -> None:
    sc = get_scenario("paper")
    a = _run(HosmcFowt(), sc, 40.0, seed=4)
    b = _run(HosmcFowt(), sc, 40.0, seed=4)
    c = _run(HosmcFowt(), sc, 40.0, seed=5)
    for k in a.channels:
        assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(a.diag["uNN"], b.diag["uNN"])
    assert not np.array_equal(a["rotor_speed_rpm"], c["rotor_speed_rpm"])


def test_input_gain_default_matches_plant_linearisation() -> None:
    g_sn, g_rn, g_yn = input_gain_from_plant(18.0, DEFAULT_PARAMS.k_y)
    assert g_rn == pytest.approx(-0.194, rel=0.02)  # review 4.1
    assert g_yn < 0.0
    assert DEFAULT_PARAMS.g_sn == pytest.approx(g_sn, rel=0.01)
    assert DEFAULT_PARAMS.g_sn < 0.0


def test_paper_gains_reachable() -> None:
    p = params_by_name("paper")
    assert (p.l1, p.l2, p.l3, p.eta) == (1.5, 1.5, 0.5, 0.01)
    q = params_by_name("default,l3=2.5,k_y=0.1")
    assert q.l3 == 2.5 and q.k_y == 0.1
    with pytest.raises(ValueError):
        params_by_name("default,nope=1")


def _step_run(params, duration=150.0):
    sc = with_changes(get_scenario("step"), before=18.0, after=20.0, t_step=10.0)
    return _run(HosmcFowt(params), sc, duration)


def test_negative_input_gain_regulates_and_literal_sign_diverges() -> None:
    good = _step_run(DEFAULT_PARAMS)
    last = good["t"] >= 100.0
    assert np.mean(good["rotor_speed_rpm"][last]) == pytest.approx(12.1, abs=0.15)
    assert np.mean(good["blade_pitch_deg"][last]) == pytest.approx(17.35, abs=0.5)
    # +|g_sn| (the paper's input gain read with a positive sign): positive feedback.
    bad = _step_run(replace(DEFAULT_PARAMS, g_sn=abs(DEFAULT_PARAMS.g_sn)), 60.0)
    dev = np.abs(bad["rotor_speed_rpm"] - 12.1).max()
    assert dev > 3.0 or bad["blade_pitch_deg"].min() == 0.0 or bad["blade_pitch_deg"].max() >= 30
    # beta* = u directly (literal reading): the pitch jumps between its limits and +-l3, the
    # rotor speed leaves rated (runs away or stalls, depending on the gains): no regulation.
    lit = _step_run(replace(DEFAULT_PARAMS, input_map="literal"), 60.0)
    assert np.abs(lit["rotor_speed_rpm"] - 12.1).max() > 3.0
