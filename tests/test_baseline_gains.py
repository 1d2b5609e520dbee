"""The baseline PI's gains as its first command shows them, against Jonkman's published numbers.

Jonkman, "Definition of the Floating System for Phase IV of OC3" (NREL/TP-500-47535, 2010),
section 7.2, the OC3-Hywind detuned gains: KP = 0.006275604 s and KI = 0.0008965149 at zero
pitch, and the gain-correction factor GK = 1 / (1 + theta / theta_K) with theta_K = 6.302336 deg
(NREL/TP-500-38060, 2009, section 7.5: the pitch at which the sensitivity of aerodynamic power
to pitch has doubled, so the gain halves). The first call of the controller starts its
integrator at the measured pitch and does not integrate, so its command moves from the measured
pitch by exactly GK(theta) KP e: at theta_K by half of what it moves at zero pitch.
"""

from __future__ import annotations

import math

import pytest

from sim_python.baseline import RPM_TO_RADS, BaselinePI
from sim_python.controller import Measurement

KP_JONKMAN = 0.006275604  # s
THETA_K_JONKMAN = math.radians(6.302336)  # rad
REF_GEN_SPEED = 122.9096  # rad/s (1173.7 rpm)


def first_move(pitch_rad: float, err: float) -> float:
    """The first command minus the measured pitch [rad] for a generator-speed error err [rad/s]."""
    c = BaselinePI()
    m = Measurement(t=0.0, rotor_speed_rpm=12.1, gen_speed_rpm=(REF_GEN_SPEED + err) / RPM_TO_RADS,
                    platform_pitch_deg=0.0, platform_pitch_rate_deg_s=0.0,
                    blade_pitch_deg=math.degrees(pitch_rad), hub_wind_m_s=18.0)
    return math.radians(c.step(m).pitch_deg) - pitch_rad


@pytest.mark.parametrize("pitch_deg", [0.0, 6.302336, 12.604672, 20.0])
def test_first_command_is_the_scheduled_proportional_gain(pitch_deg: float) -> None:
    theta, err = math.radians(pitch_deg), 0.05  # small: far from the 8 deg/s rate limit
    gk = 1.0 / (1.0 + theta / THETA_K_JONKMAN)
    assert first_move(theta, err) == pytest.approx(gk * KP_JONKMAN * err, rel=1e-6)
    if theta > 0:  # at zero pitch a negative move is clipped by the pitch limit
        assert first_move(theta, -err) == pytest.approx(-gk * KP_JONKMAN * err, rel=1e-6)


def test_the_gain_halves_at_theta_k() -> None:
    assert first_move(THETA_K_JONKMAN, 0.05) / first_move(0.0, 0.05) == pytest.approx(0.5, rel=1e-6)
