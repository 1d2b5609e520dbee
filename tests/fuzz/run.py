"""Build and run the libFuzzer harnesses of tests/fuzz/ on the committed generated C.

    python -m tests.fuzz.run [--seconds 60] [--harness NAME ...] [--out build/fuzz]

``make fuzz`` runs each harness for 60 s, ``make test`` (``make test-fuzz``) for 15 s. Each
harness is built with clang ``-fsanitize=fuzzer,address,undefined`` (UB is fatal) and the
project's warning flags (:mod:`codegen.toolchain`), starts from its committed seed corpus
``tests/fuzz/corpus/<name>/`` (read only: new inputs go to ``<out>/corpus/<name>/``) and stops
at the first finding: a sanitizer report, a failed invariant (``__builtin_trap``), a timeout
or running out of memory. The reproducer is written to ``<out>/artifacts/``; re-run it with
``<out>/<name> <artifact>``. Writes ``<out>/fuzz.json`` (executions, corpus, findings per
harness) and exits 1 on any finding, 2 on a usage error.

Harnesses (HARNESSES): ``can`` (decode + E2E check of generated_c/can) and ``ecu`` (the ECU's
frame and tick handlers bound to the generated q controller). The DISCON entry point and the
controller step (every format, arbitrary inputs and restored state) get theirs here too: a
``fuzz_<name>.c`` beside these, a row in HARNESSES, a corpus folder.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from codegen.toolchain import BuildError, compile_c

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
GEN = ROOT / "generated_c"
SANITIZE = ("-g", "-O1", "-fno-omit-frame-pointer", "-fsanitize=fuzzer,address,undefined",
            "-fno-sanitize-recover=all")
CC = "clang"


@dataclass(frozen=True)
class Harness:
    name: str
    sources: tuple[str, ...]  #: relative to generated_c/ (the harness itself is added)
    include: tuple[str, ...]  #: folders under generated_c/


HARNESSES = (
    Harness("can", ("can/fowt_can.c", "can/fowt_can_e2e.c"), ("can",)),
    Harness("ecu", ("ecu/ecu_core.c", "ecu/ecu_ctrl_fowt_q.c", "fowt_r2_implicit/fowt_hosmc_q.c", "can/fowt_can.c",
                    "can/fowt_can_e2e.c"), ("ecu", "fowt_r2_implicit", "can")),
    # later: Harness("discon", ...) for the DISCON entry point, Harness("step_<fmt>", ...) for the
    # controller step fed arbitrary inputs and restored state
)


def build(h: Harness, out: Path, gen: Path = GEN) -> Path:
    """The harness binary ``out/<name>`` on the generated C in ``gen`` (rebuilt when a source
    is newer)."""
    srcs = [HERE / f"fuzz_{h.name}.c", *(gen / s for s in h.sources)]
    headers = [p for d in h.include for p in (gen / d).glob("*.h")]
    exe = out / h.name
    if not exe.exists() or any(p.stat().st_mtime > exe.stat().st_mtime for p in srcs + headers):
        compile_c(srcs, exe, include=[gen / d for d in h.include], extra=SANITIZE, cc=CC)
    return exe


def harness(name: str) -> Harness:
    return next(h for h in HARNESSES if h.name == name)


_STAT = re.compile(r"stat::(\w+):\s+(\d+)")


def run(h: Harness, seconds: int, out: Path) -> dict[str, object]:
    """Fuzz one harness for ``seconds``; its row of fuzz.json."""
    exe = build(h, out)
    seeds = HERE / "corpus" / h.name
    work = out / "corpus" / h.name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    artifacts = out / "artifacts"
    artifacts.mkdir(parents=True, exist_ok=True)
    cmd = [str(exe), f"-max_total_time={seconds}", "-timeout=10", "-rss_limit_mb=2048", "-seed=1",
           "-print_final_stats=1", f"-artifact_prefix={artifacts}/{h.name}-", str(work), str(seeds)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    stats = {k: int(v) for k, v in _STAT.findall(proc.stderr)}
    found = sorted(str(p) for p in artifacts.glob(f"{h.name}-*") if p.stat().st_mtime >= time.time() - wall - 1)
    report = [ln for ln in proc.stderr.splitlines()
              if re.search(r"ERROR: |SUMMARY: |deadly signal|runtime error|Test unit written", ln)]
    return {"harness": h.name, "seconds": seconds, "wall_s": round(wall, 1), "exit_status": proc.returncode,
            "executions": stats.get("number_of_executed_units", 0), "new_units": stats.get("new_units_added", 0),
            "seed_inputs": len(list(seeds.glob("*"))), "corpus_after": len(list(work.glob("*"))),
            "peak_rss_mb": stats.get("peak_rss_mb", 0), "findings": len(found) if found else int(proc.returncode != 0),
            "artifacts": found, "report": report[:20], "command": " ".join(cmd)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fuzz.run")
    p.add_argument("--seconds", type=int, default=60)
    p.add_argument("--harness", action="append", choices=[h.name for h in HARNESSES])
    p.add_argument("--out", default=str(ROOT / "build" / "fuzz"))
    args = p.parse_args(argv)
    if args.seconds < 1:
        print("fuzz: --seconds must be >= 1", file=sys.stderr)
        return 2
    if shutil.which(CC) is None:
        print(f"fuzz: {CC} not found (make setup installs clang and libclang-rt-14-dev)", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for h in (h for h in HARNESSES if not args.harness or h.name in args.harness):
        try:
            row = run(h, args.seconds, out)
        except BuildError as exc:
            print(f"fuzz: {h.name}: the harness does not build (is libclang-rt-14-dev installed? "
                  f"make setup):\n{exc}", file=sys.stderr)
            return 1
        rows.append(row)
        verdict = "0 findings" if not row["findings"] else f"FINDING (exit {row['exit_status']})"
        print(f"fuzz: {h.name}: {row['executions']} executions in {row['wall_s']} s, corpus "
              f"{row['seed_inputs']} -> {row['corpus_after']} inputs, {verdict}")
        if row["findings"]:
            for ln in row["report"]:
                print(f"fuzz: {h.name}:   {ln}")
            for a in row["artifacts"]:
                print(f"fuzz: {h.name}: reproduce with {out / h.name} {a}")
    (out / "fuzz.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 1 if any(r["findings"] for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
