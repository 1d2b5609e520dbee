"""The fuzz harnesses of tests/fuzz/ can fail: a planted bug is found from the committed corpus.

``make test-fuzz`` (part of ``make test``) fuzzes the real generated C for 15 s per harness and
fails on a finding; this test shows that a finding is what a bug produces. Each case copies the
generated C the harness builds on into a scratch folder, plants one bug, and runs the harness
for a fixed number of inputs from its committed seed corpus (``-seed=1``: reproducible); the
same runs on the unchanged C find nothing.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.fuzz import run as fuzz

PLANTED = {
    # a frame with a bad CRC nudges the command: "a bad CRC never changes the command"
    "crc-moves-command": ("ecu", "ecu/ecu_core.c", "    e->faults |= fault;\n    e->bad++;",
                          "    e->faults |= fault;\n    e->bad++;\n"
                          "    if (fault == ECU_F_CRC && e->cmd_raw < ECU_CMD_MAX_RAW) { e->cmd_raw++; }"),
    # the ramp overshoots the safe pitch: "the command is within the DBC range", "SAFE is 90 deg"
    "ramp-overshoots": ("ecu", "ecu/ecu_core.c", "e->cmd_raw += (gap > step) ? step", "e->cmd_raw += (gap >= 0) ? step"),
    # the receiver takes a repeated alive counter as fresh
    "repeat-accepted": ("can", "can/fowt_can_e2e.c", "if (delta == 0u) {", "if (delta == 16u) {"),
    # a restart file's controller state is no longer range-checked: "the running state stays in
    # its declared ranges" (the corrupt_restart seed flips z0's top byte and redoes the checksum)
    "restart-unchecked": ("discon", "discon/fowt_hosmc_discon.c", "code = dw_state_check(in, &field);", "code = 0;"),
    # the differentiator's derivative estimate loses its upper clamp, per format: "the state stays in
    # its declared ranges" (the restored seed starts at the projected range ends)
    # (the generated temporaries' numbers move with the op list: these three are patterns)
    "f64-z1-unclamped": ("step_f64", f"{fuzz.STEP_FOLDER}/fowt_hosmc_f64.c",
                         re.compile(r"else if \((t\d+) > p->z1_max\) \{ (t\d+) = p->z1_max;"),
                         r"else if (\1 > p->z1_max) { \2 = \1;"),
    "f32-z1-unclamped": ("step_f32", f"{fuzz.STEP_FOLDER}/fowt_hosmc_f32.c",
                         re.compile(r"else if \((t\d+) > p->z1_max\) \{ (t\d+) = p->z1_max;"),
                         r"else if (\1 > p->z1_max) { \2 = \1;"),
    "q-z1-unclamped": ("step_q", f"{fuzz.STEP_FOLDER}/fowt_hosmc_q.c",
                       re.compile(r"hosmc_q_clamp\((t\d+), (t\d+), p->z1_max,"), r"hosmc_q_clamp(\1, \2, INT32_MAX,"),
}


#: inputs per run: the ECU's seeds are whole SIL stretches (about 1.5k inputs/s under the sanitizers);
#: a DISCON input is up to 64 host calls with files (about 500 inputs/s)
RUNS = {"can": 30000, "ecu": 3000, "discon": 2000, "step_f64": 5000, "step_f32": 5000, "step_q": 5000}


@pytest.fixture(scope="module")
def clang() -> str:
    if shutil.which(fuzz.CC) is None:
        pytest.skip(f"{fuzz.CC} not installed (make setup installs it)")
    return fuzz.CC


def _fuzz(name: str, tmp_path: Path, mutate: tuple[str, str | re.Pattern[str], str] | None) -> subprocess.CompletedProcess[str]:
    """The harness on a scratch copy of the generated C (one bug planted), RUNS[name] inputs."""
    h = fuzz.harness(name)
    if mutate is None:
        exe = fuzz.build(h, fuzz.ROOT / "build" / "fuzz")  # the binary make test-fuzz runs
    else:
        gen = tmp_path / "generated_c"
        for d in h.folders:
            shutil.copytree(fuzz.GEN / d, gen / d)
        rel, old, new = mutate
        src = (gen / rel).read_text()
        if isinstance(old, re.Pattern):
            out, n = old.subn(new, src)
        else:
            out, n = src.replace(old, new), src.count(old)
        assert n == 1, f"the line to mutate is gone from {rel} (or not unique: {n})"
        (gen / rel).write_text(out)
        exe = fuzz.build(h, tmp_path / "bin", gen)
    work = tmp_path / "work"
    work.mkdir()
    return subprocess.run([str(exe), f"-runs={RUNS[name]}", "-seed=1", f"-artifact_prefix={tmp_path}/", str(work),
                           str(fuzz.HERE / "corpus" / name)], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("case", sorted(PLANTED))
def test_a_planted_bug_is_a_finding(case: str, clang: str, tmp_path: Path) -> None:
    name, *mutation = PLANTED[case]
    proc = _fuzz(name, tmp_path, tuple(mutation))  # type: ignore[arg-type]
    assert proc.returncode != 0, f"{case}: no finding in {RUNS[name]} runs:\n{proc.stderr[-2000:]}"
    assert "deadly signal" in proc.stderr or "ERROR:" in proc.stderr, proc.stderr[-2000:]
    assert list(tmp_path.glob("crash-*")), "no reproducer written"


@pytest.mark.parametrize("name", sorted(RUNS))
def test_the_same_runs_find_nothing_without_the_bug(name: str, clang: str, tmp_path: Path) -> None:
    proc = _fuzz(name, tmp_path, None)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"Done {RUNS[name]} runs" in proc.stderr


def test_every_harness_has_a_planted_bug_and_a_corpus() -> None:
    assert {h.name for h in fuzz.HARNESSES} == set(RUNS) == {v[0] for v in PLANTED.values()}
    for h in fuzz.HARNESSES:
        assert len(list((fuzz.HERE / "corpus" / h.name).iterdir())) >= 3, h.name


def test_the_float_step_harness_finds_the_known_nan_poisoning_once_enabled(clang: str, tmp_path: Path) -> None:
    """Issue 12: one NaN input poisons today's float step for good. The harness skips that
    invariant (with its reason) while the header has no FOWT_HOSMC_FLAG_IN_BAD; defining the flag
    (what the input-validation branch adds) turns it on, and on today's step it then fails."""
    h = fuzz.harness("step_f64")
    gen = tmp_path / "generated_c"
    for d in h.folders:
        shutil.copytree(fuzz.GEN / d, gen / d)
    hdr = gen / "fowt_r2_implicit" / "fowt_hosmc.h"
    text = hdr.read_text()
    if "FOWT_HOSMC_FLAG_IN_BAD" in text:
        pytest.skip("the generated step validates its inputs now: the check runs in make test-fuzz itself")
    hdr.write_text(text.replace("/* init() return codes */",
                                "#define FOWT_HOSMC_FLAG_IN_BAD (1u << 7) /* planted */\n/* init() return codes */"))
    exe = fuzz.build(h, tmp_path / "bin", gen)
    proc = subprocess.run([str(exe), "-runs=2000", "-seed=1", f"-artifact_prefix={tmp_path}/",
                           str(fuzz.HERE / "corpus" / "step_f64" / "special")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode != 0 and "deadly signal" in proc.stderr, proc.stderr[-2000:]
    skipped = subprocess.run([str(fuzz.build(h, fuzz.ROOT / "build" / "fuzz")), "-runs=1",
                              str(fuzz.HERE / "corpus" / "step_f64" / "special")], capture_output=True, text=True,
                             timeout=300)
    assert skipped.returncode == 0 and "SKIP: step_f64: after a non-finite" in skipped.stderr, skipped.stderr[-2000:]
