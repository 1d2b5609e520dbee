"""10^6 steps of the generated FOWT step per format under ASan + UBSan with 1 % bad samples.

    python -m tests.fuzz.sanitize [--steps 1000000] [--bad-per-mille 10] [--seed 1] [--out build/sanitize]

Builds ``tests/fuzz/sanitize_step.c`` with clang ``-fsanitize=address,undefined
-fno-sanitize-recover=all`` (any report aborts the run) and the project's warning flags, once per
format, on the committed generated C, and prints what the state and the outputs did: steps after
which the state was non-finite or outside its declared ranges (from the spec JSON, as the fuzz
harnesses take them), steps with a non-finite output or a command outside the pitch limits;
once with every kind of bad sample (NaN, Inf, huge, out of range, the type's extremes), once
with the finite ones only.
Writes ``<out>/sanitize.json``. Exit 1 when a sanitizer fired (a run did not finish), else 0:
the counts are findings to read, not a verdict, until the steps validate their inputs (issue 12
item 1; today a NaN input poisons the float state, which these counts show).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from codegen.toolchain import compile_c
from tests.fuzz.run import CC, GEN, HERE, ROOT, STEP_FOLDER, ranges_header

FORMATS = ("f64", "f32", "q")
SANITIZE = ("-g", "-O1", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all")


def build(fmt: str, out: Path, gen: Path = GEN) -> Path:
    inc = out / "include"
    inc.mkdir(parents=True, exist_ok=True)
    (inc / "fuzz_ranges.h").write_text(ranges_header(gen, STEP_FOLDER))
    return compile_c([HERE / "sanitize_step.c", gen / STEP_FOLDER / f"fowt_hosmc_{fmt}.c"], out / f"sanitize_step_{fmt}",
                     include=[gen / STEP_FOLDER, inc], extra=[*SANITIZE, f"-DFUZZ_{fmt.upper()}"], cc=CC)


def run(fmt: str, steps: int, bad_per_mille: int, seed: int, out: Path, finite: bool = False) -> dict[str, object]:
    exe = build(fmt, out)
    proc = subprocess.run([str(exe), str(steps), str(bad_per_mille), str(seed), *(["finite"] if finite else [])],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        report = [ln for ln in proc.stderr.splitlines() if "runtime error" in ln or "ERROR:" in ln or "SUMMARY" in ln]
        return {"format": fmt, "steps": steps, "sanitizer_finding": True, "exit_status": proc.returncode,
                "report": report[:10]}
    row = json.loads(proc.stdout)
    row["sanitizer_finding"] = False
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fuzz.sanitize")
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--bad-per-mille", type=int, default=10)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=str(ROOT / "build" / "sanitize"))
    args = p.parse_args(argv)
    if args.steps < 1 or not 0 <= args.bad_per_mille <= 1000:
        print("sanitize: --steps must be >= 1 and --bad-per-mille in 0..1000", file=sys.stderr)
        return 2
    out = Path(args.out)
    rows = [run(fmt, args.steps, args.bad_per_mille, args.seed, out, finite) for finite in (False, True)
            for fmt in FORMATS]
    for r in rows:
        if r["sanitizer_finding"]:
            print(f"sanitize: {r['format']}: SANITIZER FINDING (exit {r['exit_status']}): {r['report']}")
        else:
            kind = "finite bad samples only" if r["finite_bad_only"] else "bad samples"
            print(f"sanitize: {r['format']}: {r['steps']} steps, {r['bad_samples']} {kind}, 0 sanitizer "
                  f"reports; state non-finite after {r['state_nonfinite_steps']} steps (first at step "
                  f"{r['first_nonfinite_step']}), outside its ranges after {r['state_out_of_range_steps']}, "
                  f"bad outputs at {r['output_bad_steps']}; state finite at the end: {r['state_finite_at_end']}")
    (out / "sanitize.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 1 if any(r["sanitizer_finding"] for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
