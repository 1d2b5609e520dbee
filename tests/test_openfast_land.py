"""Our land plant held to OpenFAST's land deck, ROSCO's library in both (issue 10's table).

OpenFAST's side is stored in tests/data/openfast_land.json by ``python -m bench.openfast_land
--write-reference`` (7-21 min per case); our side re-runs here (about 10-30 s per case): the same
hub wind, ROSCO every 0.00625 s, statistics from 60 s. The bands are the issue's: rotor-speed
and pitch std within 25 %, the tower and drivetrain peaks within 10 % in frequency. The steady
case has no 3P excitation in our plant (no tower shadow, shear, tilt), so only its means count.
"""

from __future__ import annotations

import json

import pytest

from bench import openfast_land
from sim_python.discon import prepare_rosco_infile, rosco_library

REFERENCE = json.loads(openfast_land.REFERENCE.read_text())


@pytest.fixture(scope="module")
def rosco(tmp_path_factory):
    found = rosco_library()
    if found is None:
        pytest.skip("the rosco wheel is not installed (make setup installs it)")
    lib, rosco_in = found
    return lib, prepare_rosco_infile(rosco_in, tmp_path_factory.mktemp("rosco"), logging_level=0)


@pytest.mark.parametrize("case", ["steady", "step", "turbulent"])
def test_land_plant_matches_openfast(case, rosco, tmp_path) -> None:
    lib, infile = rosco
    ours = openfast_land.run_ours(case, lib, infile, tmp_path)[0]
    of = REFERENCE["cases"][case]
    assert ours["rotor_mean"] == pytest.approx(of["rotor_mean"], rel=0.005)
    assert ours["pitch_mean"] == pytest.approx(of["pitch_mean"], abs=0.5)  # rigid rotor: 0.3 deg
    if case == "steady":
        assert ours["rotor_std"] < 0.05 and ours["pitch_std"] < 0.05
        return
    for k in ("rotor_std", "pitch_std"):
        assert 0.75 <= ours[k] / of[k] <= 1.25, (k, ours[k], of[k])
    for k in ("tower_peak_hz", "drivetrain_peak_hz"):
        assert abs(ours[k] / of[k] - 1.0) <= 0.10, (k, ours[k], of[k])
