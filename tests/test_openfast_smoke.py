"""The generated DISCON inside the real OpenFAST v5 (built from the vendored source by
tools/openfast_build.sh, into a cache outside the checkout; the fixture builds it when it is
not cached, 15-20 min on 2 cores): 30 s of steady 18 m/s on ROSCO's land-based NREL 5 MW deck
at the deck's DT = 0.00625 s (the controller's Ts is 0.01 s: 5 samples per 8 calls), with
the shipped input file. ``OPENFAST_OPTIONAL=1`` turns a missing build tool or tarball into a
skip (with the reason) instead of a failure."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from codegen.native import GeneratedLaw
from hosts import deck
from hosts.comparison import CTRL, HOSMC_INFILE, HOSMC_SRC
from hosts.openfast import HostError, Tools, locate, read_out, regular_time, run_openfast
from sim_python.metrics import series_metrics

ROOT = Path(__file__).resolve().parent.parent
DT = 0.00625


@pytest.fixture(scope="session")
def tools() -> Tools:
    try:
        return locate(build=True)
    except HostError as e:
        if os.environ.get("OPENFAST_OPTIONAL") == "1":
            pytest.skip(f"OpenFAST not available (OPENFAST_OPTIONAL=1): {e}")
        raise


def pitch_jump_bound() -> float:
    """The largest command step one controller sample may make, from the generated controller's
    own parameters: the default law's command is a pitch reference that obeys the rate limit
    at every sample (issue 11, no actuator inverse in the DISCON), so rate_max Ts (1e-6 relative for the
    f32 library's rounding of the pitch)."""
    p = GeneratedLaw(CTRL, "f64", "c").c_params
    return p.rate_max * p.ts * (1.0 + 1e-6)


def test_generated_discon_runs_30_s_in_openfast(tools: Tools, tmp_path: Path) -> None:
    from codegen import discon

    lib = discon.build(CTRL, HOSMC_SRC, tmp_path / "lib")
    case = deck.WindCase("smoke", "steady", 18.0, duration=30.0, skip=5.0)
    fst = deck.prepare(case, deck.Controller("f32", lib, HOSMC_INFILE), tmp_path / "run")
    run = run_openfast(tools.openfast, fst, timeout=1800)
    d = read_out(run.out)
    t = regular_time(d["Time"], DT)  # raises unless every printed time is on the DT grid
    assert len(t) == 4801 and t[-1] == pytest.approx(30.0)
    w = t >= case.skip
    rpm = d["RotSpeed"][w]
    assert np.all(np.isfinite(rpm)) and np.all(np.isfinite(d["BldPitch1"]))
    # rated 12.1 rpm: steady wind from our trim, the law holds it within 2 % from 5 s on (the
    # start-up transient included; issue 11's 0.05 rpm std is over 120 s in make openfast-check)
    assert 11.86 < rpm.min() and rpm.max() < 12.34, (rpm.min(), rpm.max())
    m = series_metrics(t, d["RotSpeed"], d["BldPitch1"], d["GenPwr"] * 1e3, skip=case.skip)
    bound = pitch_jump_bound()
    print(f"smoke: rotor speed {m['rotor_speed_rpm']['mean']:.3f} +- {m['rotor_speed_rpm']['std']:.3f} rpm, "
          f"largest pitch jump {m['pitch_jump_max_deg']:.3f} deg (bound {bound:.3f}), "
          f"OpenFAST {case.duration / run.wall_s:.2f}x real time")
    assert m["pitch_jump_max_deg"] <= bound
    assert 0.05 < bound < 0.1  # made of the shipped parameters (8 deg/s x 0.01 s), not a loose number
