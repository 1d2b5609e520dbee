"""Guard rails of the real CLI (issue 12 item 7): each user mistake is one line on stderr naming
the option (or spec key) and its rule, exit code 2, no traceback; an overspeeding run says so and
exits 3; progress is a bar on a terminal only, a line per 10 % in a log.

Every case runs the installed ``hosmc`` in a subprocess, as a user's shell or script would.
"""

from __future__ import annotations

import json
import os
import pty
import select
import subprocess
import sys
from pathlib import Path

import pytest

from codegen.spec import load, shipped_spec
from hosmc.cli import EXIT_OVERSPEED, input_gain_mismatch

ROOT = Path(__file__).resolve().parents[1]
_SCRIPT = Path(sys.executable).with_name("hosmc")
HOSMC = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "hosmc.cli"]


def hosmc(*argv: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*HOSMC, *argv], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def one_error_line(proc: subprocess.CompletedProcess[str], command: str, *words: str) -> str:
    """Exit 2, exactly one stderr line starting 'hosmc <command>: error: ', holding every word."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"hosmc {command}: error: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ------------------------------------------------------------------ --seed

@pytest.mark.parametrize("command", ["simulate", "sil"])
def test_negative_seed(command: str, tmp_path: Path) -> None:
    one_error_line(hosmc(command, "--seed", "-3", "--duration", "5", "--out", str(tmp_path)), command,
                   "--seed", ">= 0", "-3")


def test_negative_seed_in_a_sweep(tmp_path: Path) -> None:
    one_error_line(hosmc("sweep", "--seeds", "1,-3", "--wind-speeds", "18", "--duration", "5", "--out",
                         str(tmp_path)), "sweep", "--seeds", ">= 0", "-3")


# ------------------------------------------------------------------ --out

OUT_COMMANDS = {
    "simulate": ["simulate", "--controller", "baseline", "--duration", "5", "--no-plots"],
    "generate": ["generate", "--spec", "codegen/specs/chain_r3_stable.toml", "--format", "f64"],
    "sil": ["sil", "--duration", "5", "--no-plots"],
    "sweep": ["sweep", "--controller", "baseline", "--wind-speeds", "18", "--duration", "5", "--no-plots"],
    "discon": ["discon", "--src", "generated_c/discon"],
}


@pytest.mark.parametrize("command", sorted(OUT_COMMANDS))
def test_out_is_an_existing_folder_nobody_can_write(command: str) -> None:
    """/proc: a folder, writable by its permission bits for root, where no file can be made."""
    if not Path("/proc").is_dir():
        pytest.skip("no /proc on this system (the case needs a folder in which no file can be created)")
    one_error_line(hosmc(*OUT_COMMANDS[command], "--out", "/proc"), command, "--out /proc", "not writable")


@pytest.mark.parametrize("command", sorted(OUT_COMMANDS))
def test_out_is_a_file(command: str, tmp_path: Path) -> None:
    f = tmp_path / "afile"
    f.write_text("x")
    one_error_line(hosmc(*OUT_COMMANDS[command], "--out", str(f)), command, f"--out {f}", "is a file, not a folder")


@pytest.mark.parametrize("command", ["simulate", "generate"])
def test_out_below_a_read_only_folder(command: str, tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("running as root: permission bits do not stop root (the /proc case covers the probe)")
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        one_error_line(hosmc(*OUT_COMMANDS[command], "--out", str(ro / "x")), command, "--out", "cannot create")
        one_error_line(hosmc(*OUT_COMMANDS[command], "--out", str(ro)), command, "--out", "not writable")
    finally:
        os.chmod(ro, 0o700)


# ------------------------------------------------------------------ SocketCAN without CAN

def test_socketcan_on_a_kernel_without_can(tmp_path: Path) -> None:
    if Path("/sys/class/net/vcan0").exists():
        pytest.skip("this kernel has vcan0: the no-CAN message cannot be provoked here")
    line = one_error_line(hosmc("sil", "--bus", "socketcan:vcan0", "--duration", "5", "--out", str(tmp_path)),
                          "sil", "--bus socketcan:vcan0", "no network interface 'vcan0'")
    assert "user-mode Linux" in line and ".ci/uml-vcan-run" in line, line


# ------------------------------------------------------------------ --duration and --skip

def test_skip_not_shorter_than_the_run(tmp_path: Path) -> None:
    line = one_error_line(hosmc("simulate", "--duration", "30", "--skip", "40", "--out", str(tmp_path)),
                          "simulate", "--skip: 40 s", "30 s run", "fewer than 3 samples")
    assert "at most 29.965 s" in line, line  # the rule, with its number


def test_skip_error_does_not_hide_another_mistake(tmp_path: Path) -> None:
    one_error_line(hosmc("simulate", "--duration", "30", "--skip", "40", "--wind-speed", "40", "--out",
                         str(tmp_path)), "simulate", "--wind-speed", "3..25 m/s")
    one_error_line(hosmc("simulate", "--duration", "30", "--skip", "40", "--seed", "-1", "--out",
                         str(tmp_path)), "simulate", "--seed")


@pytest.mark.parametrize("duration", ["0.04", "0.05", "20"])
def test_short_runs_work_with_the_default_skip(duration: str, tmp_path: Path) -> None:
    """The default metric window (min(60 s, half the run), at least 3 samples) fits any run
    --duration accepts; 0.05 s was a traceback (a 2-sample window)."""
    proc = hosmc("simulate", "--scenario", "constant", "--controller", "baseline", "--duration", duration,
                 "--no-plots", "--no-progress",
                 "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["metrics_window_start_s"] <= float(duration) / 2


# ------------------------------------------------------------------ progress

def test_progress_in_a_log_is_a_line_per_10_percent(tmp_path: Path) -> None:
    proc = hosmc("simulate", "--scenario", "constant", "--controller", "baseline", "--duration", "40", "--no-plots",
                 "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "\r" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("baseline: ")]
    assert lines == [f"baseline: {p}%" for p in range(0, 101, 10)], proc.stderr


def test_progress_on_a_terminal_is_a_bar(tmp_path: Path) -> None:
    master, slave = pty.openpty()
    try:
        proc = subprocess.Popen([*HOSMC, "simulate", "--scenario", "constant", "--controller", "baseline",
                                 "--duration", "40", "--no-plots", "--out", str(tmp_path)],
                                stdout=subprocess.DEVNULL, stderr=slave, cwd=ROOT)
        os.close(slave)
        err = b""
        while True:
            r, _, _ = select.select([master], [], [], 240)
            if not r:
                break
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            err += chunk
        assert proc.wait(timeout=240) == 0
    finally:
        os.close(master)
    text = err.decode()
    assert "\r[" in text and "100% baseline" in text, text[-500:]
    assert "baseline: 10%\n" not in text.replace("\r\n", "\n")


# ------------------------------------------------------------------ overspeed

def test_a_run_above_the_overspeed_limit_says_so_and_exits_3(tmp_path: Path) -> None:
    """The float64 prototype with the input gain's sign flipped runs away in the paper scenario;
    with its sign right it does not: both in one run, the sound one last, so the exit code is
    the run's, not the last controller's. Ideal sensors: with the paper scenario's sensor noise
    the paper's law touches the limit for a quarter of a second in these 40 s."""
    flipped = "rbfnn-hosmc:default,g_sn=0.19935"
    proc = hosmc("simulate", "--controller", flipped, "--controller", "rbfnn-hosmc", "--sensors", "off",
                 "--duration", "40", "--no-plots", "--no-progress", "--out", str(tmp_path))
    assert proc.returncode == EXIT_OVERSPEED == 3, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    over = [ln for ln in proc.stderr.splitlines() if "OVERSPEED" in ln]
    assert len(over) == 1 and over[0].startswith(f"hosmc simulate: OVERSPEED: {flipped}: rotor speed up to"), over
    assert "above the overspeed limit 13.31 rpm" in over[0]
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["overspeed"] == [flipped]
    assert doc["controllers"][flipped]["rotor_speed_rpm"]["max"] > 13.31
    assert doc["controllers"]["rbfnn-hosmc"]["rotor_speed_rpm"]["max"] < 13.31
    table = (tmp_path / "table1.md").read_text()
    row = next(ln for ln in table.splitlines() if ln.startswith("| above the overspeed limit |"))
    assert row.split("|")[2].strip().startswith("YES") and row.split("|")[3].strip() == "no", row
    assert f"**OVERSPEED: {flipped}:" in table and "OVERSPEED: rbfnn-hosmc: rotor" not in table
    assert "OVERSPEED" in proc.stdout  # the printed table


def test_a_run_within_the_limit_exits_0(tmp_path: Path) -> None:
    proc = hosmc("simulate", "--scenario", "constant", "--controller", "baseline", "--duration", "40",
                 "--no-plots", "--no-progress", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "OVERSPEED" not in proc.stderr + proc.stdout
    assert json.loads((tmp_path / "metrics.json").read_text())["overspeed"] == []


# ------------------------------------------------------------------ the input gain's sign

def test_check_refuses_an_input_gain_of_the_wrong_sign(tmp_path: Path) -> None:
    src = shipped_spec("fowt_r3.toml").read_text()
    assert src.count("input_gain = -0.19935") == 1
    flipped = tmp_path / "fowt_flipped.toml"
    flipped.write_text(src.replace("input_gain = -0.19935", "input_gain = 0.19935"))
    line = one_error_line(hosmc("check", "--spec", str(flipped)), "check", "fowt.input_gain", "+0.19935",
                          "opposite sign", "diverge")
    assert "-0.199" in line, line  # the plant's value beside the spec's
    gen = hosmc("generate", "--spec", str(flipped), "--format", "f64", "--out", str(tmp_path / "gen"))
    assert gen.returncode == 0 and "hosmc generate: warning: fowt.input_gain" in gen.stderr, gen.stderr


def test_the_shipped_specs_have_the_plants_sign() -> None:
    assert input_gain_mismatch(load(shipped_spec("fowt_r3.toml"))) is None
    assert input_gain_mismatch(load(shipped_spec("chain_r3_stable.toml"))) is None  # no plant: nothing to compare
