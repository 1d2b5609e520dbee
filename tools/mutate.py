"""``make mutate``: the mutation score of the test suite (issue 14, item 5).

Each mutation of :data:`tools.mutations.MUTATIONS` is a plausible bug: a few exact text edits
(each ``old`` must occur exactly ``count`` times, or the mutation is stale and reported as an
error). For each one, in a scratch copy of the checkout under ``$TMPDIR/hosmc-mutate/`` (this
checkout's files are never touched):

1. the tracked and untracked-but-not-ignored files are copied (what ``git ls-files -co
   --exclude-standard`` lists: uncommitted work is mutated too);
2. the edits are applied;
3. where the mutation is of a generator (``regen``), ``python -m hosmc.make_gen generated_c``
   regenerates the copy's ``generated_c/``, so the golden comparisons cannot be what kills it:
   a behavioural test must;
4. the mutation's own tests run (``python -m pytest -x`` on the named node ids, with the copy
   first on ``PYTHONPATH`` and its own ``build/`` and compiled-controller cache).

Killed: pytest reports a failing test (exit status 1). Survived: every test passes (exit 0).
Anything else (a collection error, no test collected, a stale edit, a timeout) is an error:
the mutation proved nothing. ``--baseline`` first runs every named test on an unmutated copy
(they must pass there, or a kill means nothing).

Prints the table (mutation, tests, verdict, seconds), writes ``out/mutate/mutate.md`` and
``mutate.json``, and exits 1 unless every mutation is killed. At most 2 mutations run at once
(``--jobs``, the machine is shared), each under ``nice -n 10``.

    python -m tools.mutate [--jobs 2] [--only NAME,...] [--baseline] [--keep] [--list]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from tools.mutations import MUTATIONS, Mutation

ROOT = Path(__file__).resolve().parents[1]
MAX_JOBS = 2
TIMEOUT_S = 600  # per mutation: regeneration plus its tests


@dataclass(frozen=True)
class Result:
    name: str
    kind: str
    tests: tuple[str, ...]
    verdict: str  #: "killed", "survived" or "error"
    seconds: float
    detail: str  #: the failing test, or why it is an error

    def row(self) -> str:
        tests = ", ".join(t.removeprefix("tests/") for t in self.tests)
        return f"| {self.name} | {self.kind} | {tests} | {self.verdict} | {self.seconds:.0f} | {self.detail} |"


def tracked_files(root: Path) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=root, check=True, capture_output=True).stdout
    return [p for p in out.decode().split("\0") if p and (root / p).is_file()]


def scratch_copy(dest: Path, files: list[str]) -> None:
    for rel in files:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, target)


def apply(m: Mutation, copy: Path) -> None:
    """Apply the edits; ValueError names an edit whose text is not there ``count`` times."""
    for e in m.edits:
        path = copy / e.path
        text = path.read_text()
        found = text.count(e.old)
        if found != e.count:
            raise ValueError(f"stale: {e.path} holds {e.old!r} {found} times, expected {e.count}")
        path.write_text(text.replace(e.old, e.new))


def env_for(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["HOSMC_CACHE"] = str(copy / "build" / "hosmc-cache")  # mutated libraries stay in the copy
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.pop("PYTEST_ADDOPTS", None)
    return env


def _run(cmd: list[str], copy: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["nice", "-n", "10", *cmd], cwd=copy, env=env_for(copy), text=True,
                          capture_output=True, timeout=timeout)


def first_failure(stdout: str) -> str:
    for line in stdout.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" - ")[0].split(" ", 1)[1].removeprefix("tests/")
    return ""


def pytest_cmd(tests: tuple[str, ...]) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-m", "not vcan", *tests]


def run_one(m: Mutation, files: list[str], work: Path, keep: bool) -> Result:
    t0 = time.monotonic()
    copy = Path(tempfile.mkdtemp(prefix=f"{m.name}-", dir=work))

    def done(verdict: str, detail: str) -> Result:
        if not keep:
            shutil.rmtree(copy, ignore_errors=True)
        return Result(m.name, m.kind, m.tests, verdict, time.monotonic() - t0, detail)

    try:
        scratch_copy(copy, files)
        apply(m, copy)
        if m.regen:
            gen = _run([sys.executable, "-m", "hosmc.make_gen", "generated_c"], copy, TIMEOUT_S)
            if gen.returncode != 0:
                return done("error", "make gen failed: " + (gen.stderr.strip().splitlines() or ["?"])[-1][:120])
        left = TIMEOUT_S - (time.monotonic() - t0)
        r = _run(pytest_cmd(m.tests), copy, max(left, 30))
    except ValueError as exc:
        return done("error", str(exc)[:160])
    except subprocess.TimeoutExpired:
        return done("error", f"timeout after {TIMEOUT_S} s")
    if r.returncode == 1:
        return done("killed", first_failure(r.stdout) or "a test failed")
    if r.returncode == 0:
        return done("survived", "every named test passed")
    tail = (r.stdout.strip().splitlines() or [""])[-1]
    return done("error", f"pytest exit {r.returncode}: {tail[:140]}")


def baseline(files: list[str], work: Path, tests: list[str]) -> tuple[bool, str, float]:
    """Every named test on an unmutated copy: (passed, summary, seconds)."""
    t0 = time.monotonic()
    copy = Path(tempfile.mkdtemp(prefix="baseline-", dir=work))
    try:
        scratch_copy(copy, files)
        r = _run(pytest_cmd(tuple(tests)), copy, 3 * TIMEOUT_S)
        tail = (r.stdout.strip().splitlines() or [""])[-1]
        return r.returncode == 0, tail, time.monotonic() - t0
    finally:
        shutil.rmtree(copy, ignore_errors=True)


def report(results: list[Result], total: float, base: str | None, out: Path) -> str:
    killed = sum(r.verdict == "killed" for r in results)
    lines = ["# Mutation score (`make mutate`, tools/mutations.py)", "",
             f"{killed} of {len(results)} mutations killed; {total:.0f} s in all "
             f"(up to {MAX_JOBS} at once, nice -n 10)." + (f" Baseline (unmutated): {base}." if base else ""),
             "", "| mutation | kind | tests | verdict | s | detail |", "|---|---|---|---|---:|---|",
             *[r.row() for r in results], ""]
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / "mutate.md").write_text(text)
    (out / "mutate.json").write_text(json.dumps(
        {"killed": killed, "total": len(results), "seconds": round(total, 1), "baseline": base,
         "results": [asdict(r) | {"seconds": round(r.seconds, 1)} for r in results]}, indent=1) + "\n")
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.mutate", description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=MAX_JOBS, help=f"mutations at once (1..{MAX_JOBS})")
    ap.add_argument("--only", default="", help="comma-separated mutation names")
    ap.add_argument("--baseline", action="store_true", help="first run every named test unmutated")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copies")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "mutate")
    a = ap.parse_args(argv)
    jobs = max(1, min(MAX_JOBS, a.jobs))
    chosen = list(MUTATIONS)
    if a.only:
        names = set(a.only.split(","))
        unknown = names - {m.name for m in MUTATIONS}
        if unknown:
            ap.error(f"unknown mutations: {sorted(unknown)}")
        chosen = [m for m in MUTATIONS if m.name in names]
    if a.list:
        for m in chosen:
            print(f"{m.name:28s} {m.kind:10s} {m.what}")
        return 0
    files = tracked_files(ROOT)
    work = Path(tempfile.gettempdir()) / "hosmc-mutate"
    work.mkdir(exist_ok=True)
    t0 = time.monotonic()
    base = None
    if a.baseline:
        tests = sorted({t for m in chosen for t in m.tests})
        ok, tail, secs = baseline(files, work, tests)
        base = f"{'passed' if ok else 'FAILED'} ({tail}, {secs:.0f} s)"
        print(f"mutate: baseline {base}", flush=True)
        if not ok:
            return 1

    def one(m: Mutation) -> Result:
        r = run_one(m, files, work, a.keep)
        print(f"mutate: {r.name}: {r.verdict} in {r.seconds:.0f} s ({r.detail})", flush=True)
        return r

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        results = list(pool.map(one, chosen))
    total = time.monotonic() - t0
    print(report(results, total, base, a.out))
    print(f"mutate: report in {a.out / 'mutate.md'}")
    return 0 if all(r.verdict == "killed" for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
