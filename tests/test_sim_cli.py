"""`hosmc simulate` end to end on a short run, and its argument errors."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from hosmc import cli
from sim_python.controller import Command, ControllerContext
from sim_python.registry import make_controller, register_controller


def run_simulate(argv: list[str]) -> int:
    return cli.main(["simulate", *argv])


def test_run_simulate_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc = run_simulate(["--scenario", "paper", "--controller", "baseline",
                       "--controller", "rbfnn-hosmc", "--duration", "40", "--skip", "10",
                       "--seed", "3", "--out", str(out), "--no-progress"])
    doc = json.loads((out / "metrics.json").read_text())
    assert rc == (cli.EXIT_OVERSPEED if doc["overspeed"] else 0)  # the baseline overspeeds in turbulence
    assert set(doc["controllers"]) == {"baseline", "rbfnn-hosmc"}
    for m in doc["controllers"].values():
        assert set(m["rotor_speed_rpm"]) == {"mean", "std", "max"}
        assert 8.0 < m["rotor_speed_rpm"]["mean"] < 16.0
        assert m["blade_pitch_travel_deg"] > 0.0
        assert "platform_pitch_deg" in m and "platform_pitch_rate_deg_s" in m
    assert doc["controllers"]["rbfnn-hosmc"]["rbfnn_share"] is not None
    assert doc["sim_time_s"] == pytest.approx(80.0)
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert "baseline.rotor_speed_rpm" in header and "rbfnn-hosmc.uNN" in header
    for png in ("wind_waves.png", "rotor_speed.png", "platform_pitch.png",
                "platform_pitch_rate.png", "blade_pitch.png"):
        assert (out / png).stat().st_size > 1000
    printed = capsys.readouterr().out
    assert "12.28" in printed and "rotor speed" in printed  # paper column beside ours


@pytest.mark.parametrize("argv,option", [
    (["--controller", "nosuch"], "--controller"),
    (["--duration", "-5"], "--duration"),
    (["--scenario", "moon"], "--scenario"),
    (["--controller", "discon:/no/such/lib.so"], "--controller"),
    (["--skip", "100", "--duration", "50"], "--skip"),
    (["--seed", "-3"], "--seed"),
    (["--ts", "0"], "--ts"),
])
def test_bad_arguments_give_code_2(argv: list[str], option: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    rc = run_simulate(argv + ["--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert option in err and "\n" not in err and "Traceback" not in err


def test_register_controller_extends_registry(tmp_path: Path) -> None:
    class Hold:
        name = "hold"
        ts = 0.01

        def step(self, m):
            return Command(pitch_deg=m.blade_pitch_deg)

        def close(self):
            pass

    register_controller("hold-test", lambda spec, ctx: Hold())
    c = make_controller("hold-test:x", ControllerContext())
    assert isinstance(c, Hold)
    rc = run_simulate(["--controller", "hold-test", "--scenario", "constant",
                       "--duration", "20", "--skip", "5", "--no-plots", "--out", str(tmp_path)])
    assert rc == 0
    doc = json.loads((tmp_path / "metrics.json").read_text())
    # Constant command at 18 m/s from trim: the blade pitch never moves.
    assert doc["controllers"]["hold-test"]["blade_pitch_travel_deg"] == pytest.approx(0.0,
                                                                                     abs=1e-9)


def test_unwritable_out_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    rc = run_simulate(["--controller", "baseline", "--duration", "5", "--out", str(ro / "x")])
    err = capsys.readouterr().err.strip()
    if os.geteuid() == 0:  # root writes anywhere: use a path under a regular file instead
        rc = run_simulate(["--controller", "baseline", "--duration", "5", "--out", str(Path(__file__) / "x")])
        err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("hosmc simulate: error: --out") and "\n" not in err


def test_short_run_uses_half_the_run_as_skip(tmp_path: Path) -> None:
    """--duration <= 60 s works with the default metric window (min(60 s, half the run))."""
    rc = run_simulate(["--controller", "baseline", "--duration", "20", "--no-plots", "--no-progress",
                       "--out", str(tmp_path)])
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert rc == (cli.EXIT_OVERSPEED if doc["overspeed"] else 0)
    assert doc["metrics_window_start_s"] == 10.0
