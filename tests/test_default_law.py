"""The shipped default FOWT law (codegen/specs/fowt_r2_implicit.toml) in generated C, closed loop
in our plant: the floors of issue 11 that a test can hold (constant wind without pitch activity
in our plant and in a host without actuator dynamics, the rate limit at every sample there), and
the paper's explicit law (fowt_r3.toml) still giving today's Table I figures with ideal sensors.
The floors that compare with ROSCO are measured by ``python -m bench.law_floors``."""

from __future__ import annotations

import numpy as np
import pytest

from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from codegen.spec import shipped_spec
from sim_python.controller import ControllerContext
from sim_python.metrics import compute_metrics
from sim_python.registry import make_controller
from sim_python.run import Case

RATE_MAX = shipped(DEFAULT_FOWT_SPEC).spec.region3.rate_max  # deg/s, the spec's rate limit


def run(spec: str, fmt: str, scenario: str, duration: float, direct: bool = False, sensors: bool = False):
    case = Case(scenario=scenario, duration=duration, seed=1, sensors=sensors,
                plant=("pitch_actuator=direct",) if direct else ())
    setup = case.setup()
    ctrl = make_controller(f"rbfnn-hosmc-c:{fmt},spec={shipped_spec(spec)}", ControllerContext(ts=case.ts))
    try:
        return setup.run(ctrl)
    finally:
        ctrl.close()


def test_default_spec_is_the_region3_law_with_the_actuator_stage_off():
    s = shipped(DEFAULT_FOWT_SPEC).spec
    assert s.kind == "region3" and s.controller.scheme == "implicit" and s.actuator.stage == "none"


@pytest.mark.parametrize("direct", [False, True], ids=["plant", "direct"])
def test_constant_wind_travel_below_2_deg_per_100s(direct):
    r = run(DEFAULT_FOWT_SPEC, "q", "constant", 300.0, direct=direct)
    m = compute_metrics(r, 60.0, pitch_rate_limit_deg_s=RATE_MAX)
    assert m["blade_pitch_travel_per_100s_deg"] <= 2.0, m["blade_pitch_travel_per_100s_deg"]
    assert abs(m["rotor_speed_rpm"]["mean"] - 12.1) < 0.01 and m["rotor_speed_rpm"]["std"] < 0.01


@pytest.mark.parametrize("fmt", ["q", "f32"])
@pytest.mark.parametrize("scenario,duration,sensors", [("paper", 300.0, True), ("step", 200.0, False)])
def test_rate_limit_holds_at_every_sample_without_actuator_dynamics(fmt, scenario, duration, sensors):
    r = run(DEFAULT_FOWT_SPEC, fmt, scenario, duration, direct=True, sensors=sensors)
    cmd = r["pitch_cmd_deg"]
    jumps = np.abs(np.diff(cmd))
    step = RATE_MAX * r.ts
    # to the resolution of the command's format (f32: the pitch rounds to its float32 spacing each
    # sample, 7.6e-6 deg at 90 deg; q: one LSB of Q.16)
    tol = {"q": 2.0**-16, "f32": 2 * float(np.spacing(np.float32(90.0))), "f64": 1e-12}[fmt]
    assert jumps.max() <= step + tol, f"largest command step {jumps.max():.7f} deg > {step} deg + {tol:.2g}"
    if scenario == "paper":
        assert jumps.max() > 0.5 * step  # the limit is approached, so the check bites
    else:  # 16 -> 18 m/s: the law moves the pitch by more than a degree
        assert np.ptp(cmd) > 1.0
    assert np.all(np.isfinite(cmd)) and cmd.min() >= 0.0 and cmd.max() <= 90.0


def test_paper_law_reproduces_todays_table_one_with_ideal_sensors():
    """The README's former 'generated C, q' column (paper scenario, 600 s, seed 1, from 60 s on:
    12.08 / 0.270 rpm, 1.800 / 0.974 deg, 0.350 deg/s, 1661 deg), within 3 %: the fixed-point
    fixes of issue 12 (sgn(x - y) exact, the network on clipped sigma, the stops compared against
    the room left) move the q trajectory a little, and the stops as a rate window (so that q
    stays within 0.01 deg of f64) lower the speed std by 5.5 % (now 12.078 / 0.255, 1.798 /
    0.971, 0.350, 1647; hence 6 % on that one figure); the explicit scheme's chatter, its
    signature, is all there."""
    r = run("fowt_r3.toml", "q", "paper", 600.0, sensors=False)
    m = compute_metrics(r, 60.0)
    assert m["rotor_speed_rpm"]["mean"] == pytest.approx(12.08, abs=0.02)
    assert m["rotor_speed_rpm"]["std"] == pytest.approx(0.270, rel=0.06)
    assert m["platform_pitch_deg"]["mean"] == pytest.approx(1.800, rel=0.03)
    assert m["platform_pitch_deg"]["std"] == pytest.approx(0.974, rel=0.03)
    assert m["platform_pitch_rate_deg_s"]["std"] == pytest.approx(0.350, rel=0.03)
    assert m["blade_pitch_travel_deg"] == pytest.approx(1661, rel=0.01)
