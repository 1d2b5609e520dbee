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

Harnesses (HARNESSES): ``can`` (decode + E2E check of generated_c/can), ``ecu`` (the ECU's
frame and tick handlers bound to the generated q controller), ``discon`` (the DISCON entry
point of generated_c/discon: avrSWAP arrays of the host's size, status sequences, input-file
contents, checkpoints and corrupted restart files) and ``step_f64``, ``step_f32``, ``step_q``
(the FOWT controller step fed arbitrary bytes as inputs and as a restored state). A harness
that cannot check an invariant on the C it is given (e.g. no input validation in a float step
yet) prints a ``SKIP: <reason>`` line at start-up; it is reported beside its row
(``skipped_invariants`` in fuzz.json). The seed corpora: ``python -m tests.fuzz.make_corpus``.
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

from codegen.controller import DEFAULT_FOWT_SPEC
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
    source: str = ""  #: the harness file, fuzz_<source>.c (default: fuzz_<name>.c)
    defines: tuple[str, ...] = ()  #: -D flags
    ranges: str = ""  #: a controller folder under generated_c/: write fuzz_ranges.h from its spec JSON

    @property
    def folders(self) -> tuple[str, ...]:
        """Every folder of generated_c/ the build reads (the DISCON's ranges come from the default FOWT law's folder)."""
        return self.include + ((STEP_FOLDER,) if self.ranges == "discon" else ())


#: the folder of the default FOWT law (the one the DISCON and the ECU are built on; prefix fowt_hosmc)
STEP_FOLDER = Path(DEFAULT_FOWT_SPEC).stem
_STEP = tuple(f"{STEP_FOLDER}/fowt_hosmc_{fmt}.c" for fmt in ("f64", "f32", "q"))

HARNESSES = (
    Harness("can", ("can/fowt_can.c", "can/fowt_can_e2e.c"), ("can",)),
    Harness("ecu", ("ecu/ecu_core.c", "ecu/ecu_ctrl_fowt_q.c", f"{STEP_FOLDER}/fowt_hosmc_q.c", "can/fowt_can.c",
                    "can/fowt_can_e2e.c"), ("ecu", STEP_FOLDER, "can")),
    # the DISCON entry point: fuzz_discon.c includes discon/fowt_hosmc_discon.c (its statics)
    Harness("discon", ("discon/fowt_hosmc_f64.c", "discon/fowt_hosmc_f32.c", "discon/fowt_hosmc_q.c"),
            ("discon",), ranges="discon"),
    *(Harness(f"step_{fmt}", (src,), (STEP_FOLDER,), source="step", defines=(f"-DFUZZ_{fmt.upper()}",),
              ranges=STEP_FOLDER) for fmt, src in zip(("f64", "f32", "q"), _STEP)),
)


def ranges_header(gen: Path, folder: str) -> str:
    """fuzz_ranges.h for the controller in generated_c/<folder>: X-macros of the declared range of
    every input and state field per format and of every output (the q build's, which states
    them), X(name, lo, hi, frac, ctype); the q fraction bits of pitch_cmd and of the q
    parameters; every flag bit the header defines; FUZZ_HAVE_CHECK_STATE_<FMT> when the header
    declares ``int <p>_check_state_<t>(const params *, const state *)``. All taken from the
    committed generated files, so they cannot drift from the C under test."""
    # the DISCON folder has no spec JSON: it is generated from the shipped FOWT spec, as fowt_r2_implicit/ is
    spec_json = next((gen / (folder if folder != "discon" else STEP_FOLDER)).glob("*_spec.json"))
    header = next(h for h in (gen / folder).glob("*.h") if not h.name.startswith("hosmc_"))
    prefix = header.stem
    fields = json.loads(spec_json.read_text())["fields"]
    text = header.read_text()
    lines = [f"/* fuzz_ranges.h: written by tests/fuzz/run.py from {folder}/{spec_json.name} and {header.name} */",
             "#ifndef FUZZ_RANGES_H", "#define FUZZ_RANGES_H"]

    def xmacro(macro: str, rows: list[dict[str, object]], frac_of: dict[str, int]) -> None:
        items = [f"X({f['name']}, {float(f['range'][0])!r}, {float(f['range'][1])!r}, "  # type: ignore[index]
                 f"{frac_of.get(str(f['name']), 0)}, {f['ctype']})" for f in rows]
        lines.append(f"#define {macro}(X) " + " ".join(items))

    qfrac = {str(f["name"]): int(f["frac_bits"]) for f in fields["q"] if "frac_bits" in f}
    for fmt in ("f64", "f32", "q"):
        xmacro(f"FUZZ_INPUTS_{fmt.upper()}", [f for f in fields[fmt] if f["role"] == "input"], qfrac)
        xmacro(f"FUZZ_STATE_{fmt.upper()}", [f for f in fields[fmt] if f["role"] == "state"], qfrac)
        proto = re.compile(rf"int\s+{prefix}_check_state_{fmt}\s*\(\s*const\s+{prefix}_params_{fmt}_t\s*\*\s*\w*\s*,"
                           rf"\s*const\s+{prefix}_state_{fmt}_t\s*\*\s*\w*\s*\)\s*;")
        if proto.search(text):
            lines.append(f"#define FUZZ_HAVE_CHECK_STATE_{fmt.upper()} 1")
    outputs = [f for f in fields["q"] if f["role"] == "output" and f.get("range")]
    xmacro("FUZZ_OUTPUTS", outputs, qfrac)
    lines.append(f"#define FUZZ_OFRAC_pitch_cmd {qfrac['pitch_cmd']}")
    qparams = text[text.index("typedef struct", text.index("==== q")):]
    qparams = qparams[:qparams.index(f"}} {prefix}_params_q_t;")]
    for name, frac in re.findall(r"int(?:32|64)_t (\w+);.*\(raw = value \* 2\^(-?\d+)\)", qparams):
        lines.append(f"#define FUZZ_PFRAC_{name} {frac}")
    flags = re.findall(rf"#define ({prefix.upper()}_FLAG_\w+) ", text)
    lines.append("#define FUZZ_ALL_FLAGS (" + " | ".join(flags) + ")")
    lines.append("#endif")
    return "\n".join(lines) + "\n"


def build(h: Harness, out: Path, gen: Path = GEN) -> Path:
    """The harness binary ``out/<name>`` on the generated C in ``gen`` (rebuilt when a source
    is newer)."""
    srcs = [HERE / f"fuzz_{h.source or h.name}.c", *(gen / s for s in h.sources)]
    headers = [p for d in h.include for p in (gen / d).glob("*.h")]
    include = [gen / d for d in h.include]
    extra = [*SANITIZE, *h.defines]
    deps = srcs + headers
    if h.ranges:
        inc = out / "include" / h.name
        inc.mkdir(parents=True, exist_ok=True)
        text = ranges_header(gen, h.ranges)
        target = inc / "fuzz_ranges.h"
        if not target.exists() or target.read_text() != text:
            target.write_text(text)
        include.append(inc)
        deps.append(target)
        fmt = h.name.rpartition("_")[2].upper()
        if h.name.startswith("step_") and f"FUZZ_HAVE_CHECK_STATE_{fmt} 1" in text:
            extra.append("-DFUZZ_HAVE_CHECK_STATE")
    if h.name == "discon":
        deps.append(gen / "discon" / "fowt_hosmc_discon.c")
    exe = out / h.name
    if not exe.exists() or any(p.stat().st_mtime > exe.stat().st_mtime for p in deps):
        compile_c(srcs, exe, include=include, extra=extra, cc=CC)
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
    skips = sorted({ln[len("SKIP: "):] for ln in proc.stderr.splitlines() if ln.startswith("SKIP: ")})
    return {"harness": h.name, "seconds": seconds, "wall_s": round(wall, 1), "exit_status": proc.returncode,
            "executions": stats.get("number_of_executed_units", 0), "new_units": stats.get("new_units_added", 0),
            "seed_inputs": len(list(seeds.glob("*"))), "corpus_after": len(list(work.glob("*"))),
            "peak_rss_mb": stats.get("peak_rss_mb", 0), "findings": len(found) if found else int(proc.returncode != 0),
            "artifacts": found, "report": report[:20], "skipped_invariants": skips, "command": " ".join(cmd)}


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
        for ln in row["skipped_invariants"]:  # type: ignore[attr-defined]
            print(f"fuzz: {h.name}: skipped: {ln}")
        if row["findings"]:
            for ln in row["report"]:
                print(f"fuzz: {h.name}:   {ln}")
            for a in row["artifacts"]:
                print(f"fuzz: {h.name}: reproduce with {out / h.name} {a}")
    (out / "fuzz.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 1 if any(r["findings"] for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
