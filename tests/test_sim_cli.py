"""run_simulate end to end on a short run, and its argument errors."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from sim_python.cli import add_simulate_arguments, run_simulate
from sim_python.controllers import (Command, ControllerContext, make_controller,
                                    register_controller)


def _args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_simulate_arguments(p)
    return p.parse_args(argv)


def test_run_simulate_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc = run_simulate(_args(["--scenario", "paper", "--controller", "baseline",
                             "--controller", "rbfnn-hosmc", "--duration", "40", "--skip", "10",
                             "--seed", "3", "--out", str(out), "--no-progress"]))
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["controllers"]) == {"baseline", "rbfnn-hosmc"}
    for m in doc["controllers"].values():
        assert set(m["rotor_speed_rpm"]) == {"mean", "std"}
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
])
def test_bad_arguments_give_code_2(argv: list[str], option: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    rc = run_simulate(_args(argv + ["--out", str(tmp_path)]))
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
    rc = run_simulate(_args(["--controller", "hold-test", "--scenario", "constant",
                             "--duration", "20", "--skip", "5", "--no-plots",
                             "--out", str(tmp_path)]))
    assert rc == 0
    doc = json.loads((tmp_path / "metrics.json").read_text())
    # Constant command at 18 m/s from trim: the blade pitch never moves.
    assert doc["controllers"]["hold-test"]["blade_pitch_travel_deg"] == pytest.approx(0.0,
                                                                                     abs=1e-9)
