"""Plant checks against fowt_model.md: natural periods, steady states, offsets, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_python.plant import DEG, Plant, PlantParams, PlantState, natural_periods
from sim_python.rotor import load_rotor_table


def test_natural_periods_linearised_match_data_sheet() -> None:
    surge, heave, pitch = natural_periods(PlantParams())
    assert surge == pytest.approx(107.0, rel=0.02)
    assert heave == pytest.approx(17.3, rel=0.02)
    assert pitch == pytest.approx(25.4, rel=0.02)
    surge0, _, pitch0 = natural_periods(PlantParams(added_mass="zero"))
    assert surge0 == pytest.approx(113.1, rel=0.01)  # section 8, zero-frequency column
    assert pitch0 == pytest.approx(25.42, rel=0.01)


def _free_decay_period(dof: int, x0: float, duration: float) -> float:
    plant = Plant(PlantParams(aero=False))
    h = 0.02
    n = int(duration / h)
    zeros = [0.0] * (2 * n + 3)
    step = plant.make_stepper(h, zeros, zeros, zeros, zeros)
    s = PlantState(omega=0.0).as_list()
    s[dof] = x0
    trace = []
    for k in range(n):
        step(s, k, 0.0, 0.0)
        trace.append(s[dof])
    y = np.asarray(trace)
    t = (np.arange(n) + 1) * h
    idx = np.nonzero((y[:-1] > 0) & (y[1:] <= 0))[0]  # downward zero crossings
    tc = t[idx] - y[idx] * h / (y[idx + 1] - y[idx])
    assert tc.size >= 2
    return float(np.mean(np.diff(tc)))


def test_free_decay_pitch_and_heave_periods() -> None:
    assert _free_decay_period(2, math.radians(3.0), 130.0) == pytest.approx(25.4, rel=0.03)
    assert _free_decay_period(1, 1.0, 80.0) == pytest.approx(17.3, rel=0.03)


@pytest.mark.parametrize("wind,pitch,thrust_kn", [(14, 8.58, 458), (16, 11.96, 389),
                                                  (18, 14.77, 346), (20, 17.35, 315)])
def test_trim_against_table(wind: float, pitch: float, thrust_kn: float) -> None:
    tr = Plant().trim(wind)
    assert math.degrees(tr.pitch) == pytest.approx(pitch, abs=0.02)
    assert tr.thrust / 1e3 == pytest.approx(thrust_kn, rel=0.005)
    assert tr.power == pytest.approx(5.29661e6, rel=1e-4)


def test_static_offsets_at_18() -> None:
    st = Plant().trim(18.0).state
    assert st.x == pytest.approx(4.9, abs=0.15)
    assert st.theta * DEG == pytest.approx(1.7, abs=0.1)


def test_table_clamps_instead_of_extrapolating() -> None:
    t = load_rotor_table()
    assert t.cp_at(40.0, 60.0) == t.cp_at(14.5, 30.0)
    assert t.ct_at(0.5, -20.0) == t.ct_at(2.0, -5.0)
    assert t.cp_at(7.5, 0.0) == pytest.approx(0.465861, abs=1e-6)


def test_actuator_respects_rate_and_position_limits() -> None:
    plant = Plant()
    tr = plant.trim(18.0)
    h = 0.01
    n = 2000
    wind = [18.0] * (2 * n + 3)
    zeros = [0.0] * (2 * n + 3)
    step = plant.make_stepper(h, wind, zeros, zeros, zeros)
    s = tr.state.as_list()
    betas, rates = [], []
    for k in range(n):
        cmd = math.radians(120.0) if k < 1500 else math.radians(-30.0)
        step(s, k, cmd, 43093.55)
        betas.append(s[7])
        rates.append(s[8])
    b = np.degrees(betas)
    r = np.degrees(rates)
    assert b.max() == pytest.approx(90.0)  # reached the stop, not beyond
    assert b.min() >= 0.0
    assert np.abs(r).max() <= 8.0 + 1e-9
    assert np.abs(r).max() > 7.99  # the rate limit was active
