"""The plant's mis-modelling switches of the network ablation (issue 11 item 6): a scaled
aerodynamic pitch sensitivity (--plant aero_pitch_gain, about the trim) and a constant
generator-torque offset (--plant gen_torque_offset). Each really changes the plant's
response by the amount it says, and leaves the nominal plant as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_python.controller import Command, Measurement
from sim_python.plant import PlantParams, with_aero_pitch_ref
from sim_python.run import Case, CaseError

J_LSS = PlantParams().j_lss
N_GEAR = PlantParams().gear_ratio


class HoldPitch:
    """Holds the pitch at the first measured value plus ``step`` [deg]; torque from the plant's law."""

    def __init__(self, step: float, ts: float = 0.01) -> None:
        self.step_deg, self.ts, self.name, self.beta0 = step, ts, "hold", None

    def step(self, m: Measurement) -> Command:
        if self.beta0 is None:
            self.beta0 = m.blade_pitch_deg
        return Command(pitch_deg=self.beta0 + self.step_deg, gen_torque_nm=None)

    def close(self) -> None:
        pass


def _run(plant: tuple[str, ...], step: float, duration: float = 1.0):
    case = Case(scenario="constant", wind_speed=18.0, duration=duration,
                plant=("pitch_actuator=direct",) + plant)
    setup = case.setup()
    return setup, setup.run(HoldPitch(step))


@pytest.mark.parametrize("k", [0.7, 1.3])
def test_pitch_sensitivity_scales_the_rotor_response_and_keeps_the_trim(k: float) -> None:
    s1, r1 = _run((), 1.0)
    sk, rk = _run((f"aero_pitch_gain={k}",), 1.0)
    # the reference is the nominal trim pitch at the case's wind, so the run starts from the same trim
    assert sk.plant.p.aero_pitch_ref == pytest.approx(math.degrees(s1.x0.beta), abs=1e-12)
    assert sk.x0.as_list() == pytest.approx(s1.x0.as_list(), rel=1e-12, abs=1e-12)
    # held at the trim, the scaled plant stays where the nominal one does
    _, r0 = _run((f"aero_pitch_gain={k}",), 0.0)
    _, n0 = _run((), 0.0)
    assert np.allclose(r0["rotor_speed_rpm"], n0["rotor_speed_rpm"], atol=1e-9)
    # a 1 deg pitch step decelerates the rotor k times as fast (0.3 s, before the speed matters)
    i = 30
    d1 = r1["rotor_speed_rpm"][i] - r1["rotor_speed_rpm"][0]
    dk = rk["rotor_speed_rpm"][i] - rk["rotor_speed_rpm"][0]
    assert d1 < -0.01
    assert dk / d1 == pytest.approx(k, rel=0.03)


def test_nominal_plant_is_bit_identical_to_gain_one() -> None:
    _, a = _run((), 1.0, 2.0)
    _, b = _run(("aero_pitch_gain=1", "gen_torque_offset=0"), 1.0, 2.0)
    for c in ("rotor_speed_rpm", "blade_pitch_deg", "rotor_thrust_n", "elec_power_w"):
        assert np.array_equal(a[c], b[c]), c
    # gain 1 never pivots: no reference is filled in
    assert with_aero_pitch_ref(PlantParams(), 18.0) == PlantParams()


def test_generator_torque_offset_is_applied_logged_and_slows_the_rotor() -> None:
    off = 4309.4
    _, a = _run((), 0.0, 2.0)
    _, b = _run((f"gen_torque_offset={off}",), 0.0, 2.0)
    # the first sample: the same law output in both, plus the offset
    assert b["gen_torque_nm"][0] - a["gen_torque_nm"][0] == pytest.approx(off, abs=1e-9)
    assert b["elec_power_w"][0] > a["elec_power_w"][0]
    # J dOmega/dt = -N offset: the speed difference after 0.1 s (before the aerodynamic torque
    # and the torque law react to the slower rotor)
    t = 0.1
    expect = -N_GEAR * off / J_LSS * t * 60.0 / (2.0 * math.pi)
    got = b["rotor_speed_rpm"][10] - a["rotor_speed_rpm"][10]
    assert got == pytest.approx(expect, rel=0.05)


def test_bad_settings_are_case_errors() -> None:
    with pytest.raises(CaseError, match="aero_pitch_gain must be > 0"):
        Case(plant=("aero_pitch_gain=0",)).check()
    with pytest.raises(CaseError, match="gen_torque_offset takes a finite number"):
        Case(plant=("gen_torque_offset=x",)).check()
    with pytest.raises(CaseError, match="--plant: j_lss must be > 0"):  # any bad number: a CaseError, not a traceback
        Case(plant=("j_lss=0",)).check()


def test_aero_reads_the_tables_at_the_pivoted_pitch() -> None:
    p = PlantParams(aero_pitch_gain=0.7, aero_pitch_ref=14.0)
    assert p.aero_pitch_deg(14.0) == pytest.approx(14.0)
    assert p.aero_pitch_deg(16.0) == pytest.approx(15.4)
    assert PlantParams().aero_pitch_deg(16.0) == 16.0
