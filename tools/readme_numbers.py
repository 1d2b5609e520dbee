"""The README held to its numbers (issue 14, item 3): one data file, the commands that produce it.

``tests/data/readme_numbers.json`` holds every figure checked here, the command that produces
it and its regression band. Two kinds:

* ``table1`` (cheap, checked by ``tests/test_readme_numbers.py`` in ``make test``): the README's
  Table I (paper scenario, 600 s, seed 1) for the in-process columns named in :data:`COLUMNS`,
  every row of the table (:data:`ROWS` says which metrics.json value each cell is), from
  ``hosmc simulate`` (the command in the file), and the ratios of its cells the prose quotes
  (:data:`DERIVED`: "Rotor-speed std, baseline / generated C: 6.1");
* ``bench`` and ``sil`` (expensive, ``make check-numbers``): instructions per step of the
  generated C and their ratio to CasADi's (``bench.run``, callgrind), and the SIL lockstep
  loop's speed relative to the in-process loop in the same run (``bench.sil_speed``).

Commands:

    python -m tools.readme_numbers               # the README quotes the data file (no runs)
    python -m tools.readme_numbers --update      # re-run Table I's command, rewrite its values
    python -m tools.readme_numbers --update-expensive   # the same for bench and sil
    python -m tools.readme_numbers --check-expensive    # make check-numbers: re-run, hold to bands

A README quote matches when it is the data file's value rounded to the digits the README
prints (``12.14`` quotes 12.1412, not 12.16). When Table I changes (a new default law, a new
column): add or rename the column in :data:`COLUMNS` (README header -> ``--controller`` of
``hosmc simulate``), a new row's metrics in :data:`ROWS`, run ``--update``, put the printed
values into the README, and the check passes again.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "readme_numbers.json"
README = ROOT / "README.md"

#: README Table I column header -> the controller ``hosmc simulate`` runs for it (in process)
COLUMNS = {"baseline PI": "baseline", "paper's law, generated C (q)": "rbfnn-hosmc-c:q,spec=fowt_r3.toml",
           "default law, generated C (q)": "rbfnn-hosmc-c:q"}
#: README Table I row label -> the metrics.json values of its cells ("a / b": two), (key, stat)
ROWS: dict[str, tuple[tuple[str, str | None], ...]] = {
    "rotor speed mean / std [rpm]": (("rotor_speed_rpm", "mean"), ("rotor_speed_rpm", "std")),
    "platform pitch mean / std [deg]": (("platform_pitch_deg", "mean"), ("platform_pitch_deg", "std")),
    "platform pitch rate std [deg/s]": (("platform_pitch_rate_deg_s", "std"),),
    "blade-pitch travel [deg]": (("blade_pitch_travel_deg", None),),
}
#: README sentences quoting ratios of Table I cells: (text with {x}, numerator, denominator),
#: each cell as (column, row label, index in the cell)
DERIVED: tuple[tuple[str, tuple[str, str, int], tuple[str, str, int]], ...] = (
    ("Rotor-speed std, baseline / default law: {x:.1f}",
     ("baseline PI", "rotor speed mean / std [rpm]", 1), ("default law, generated C (q)", "rotor speed mean / std [rpm]", 1)),
    ("Platform-pitch std: {x:.2f}x the baseline",
     ("default law, generated C (q)", "platform pitch mean / std [deg]", 1), ("baseline PI", "platform pitch mean / std [deg]", 1)),
    ("travel: {x:.1f}x the baseline",
     ("default law, generated C (q)", "blade-pitch travel [deg]", 0), ("baseline PI", "blade-pitch travel [deg]", 0)),
    ("the paper's law travels {x:.1f}x as far",
     ("paper's law, generated C (q)", "blade-pitch travel [deg]", 0), ("default law, generated C (q)", "blade-pitch travel [deg]", 0)),
)
TABLE1_ANCHOR = "Control quality, paper scenario"
BENCH_ANCHOR = "Generated code on x86"
#: regression bands (relative): the run is deterministic for a fixed seed, so the bands only
#: absorb library and platform rounding; a planted bug moves a figure by more (issue 14: the
#: baseline gain-schedule bug moves the rotor-speed std by 10 %, the mooring one the
#: platform-pitch mean by 1.6 %). These are the defaults of a fresh data file; the bands in force
#: are the data file's (kept by --update).
TABLE1_REL_TOL_DEFAULT = {"mean": 0.005, "std": 0.01, "value": 0.01}
BENCH_REL_TOL_DEFAULT = 0.05  # callgrind counts: compiler updates move them a little
#: a README bench quote may differ from the measured count by this much (relative): callgrind's
#: count moves by a fraction of an instruction per step between builds (1029.47 quoted 1030)
BENCH_QUOTE_SLACK = 0.001
#: SIL lockstep speed / in-process speed in the same run: its band is half to twice the value
#: --update-expensive measured (the machine is shared; a 2x slowdown of the SIL path fails)
SIL_BAND_FACTOR = 2.0


def table1_command(out: Path) -> list[str]:
    cmd = [sys.executable, "-m", "hosmc.cli", "simulate", "--scenario", "paper", "--duration", "600",
           "--seed", "1", "--out", str(out), "--no-plots", "--no-progress"]
    for c in COLUMNS.values():
        cmd += ["--controller", c]
    return cmd


def load() -> dict[str, Any]:
    return json.loads(DATA.read_text())


def save(doc: dict[str, Any]) -> None:
    DATA.parent.mkdir(parents=True, exist_ok=True)
    DATA.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")


# ---- the README's tables ------------------------------------------------------------------------

def markdown_table(text: str, anchor: str) -> list[list[str]]:
    """The first table after the line containing ``anchor``: rows of cells (header first)."""
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if anchor in ln), None)
    if start is None:
        raise ValueError(f"README: no line with {anchor!r}")
    rows: list[list[str]] = []
    for ln in lines[start + 1:]:
        if ln.startswith("|"):
            cells = [c.strip() for c in ln.strip().strip("|").split("|")]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                rows.append(cells)
        elif rows:
            break
    if not rows:
        raise ValueError(f"README: no table after {anchor!r}")
    return rows


def quotes(value: float, quoted: str, slack: float = 0.0) -> bool:
    """``quoted`` (as printed, thousands separators allowed) is ``value`` rounded to its digits,
    give or take ``slack`` (relative)."""
    q = quoted.replace(",", "").rstrip("x")
    decimals = len(q.split(".")[1]) if "." in q else 0
    return abs(float(q) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9) + slack * abs(value)


def metric(m: dict[str, Any], key: str, stat: str | None) -> float:
    return float(m[key] if stat is None else m[key][stat])


def check_readme(doc: dict[str, Any] | None = None, text: str | None = None) -> list[str]:
    """Every README figure the data file holds, quoted as the data file says: the problems."""
    doc = doc or load()
    text = text if text is not None else README.read_text()
    problems: list[str] = []
    table = markdown_table(text, TABLE1_ANCHOR)
    header = table[0]
    values = doc["table1"]["values"]
    for col in COLUMNS:
        if col not in header:
            problems.append(f"Table I has no column {col!r} (tools/readme_numbers.py COLUMNS; header {header})")
            continue
        if col not in values:
            problems.append(f"the data file has no Table I column {col!r}: python -m tools.readme_numbers --update")
            continue
        j = header.index(col)
        for row in table[1:]:
            label = row[0]
            if label not in ROWS:
                problems.append(f"Table I row {label!r} is not in tools/readme_numbers.py ROWS")
                continue
            cells = [c.strip() for c in row[j].split("/")]
            want = values[col].get(label)
            if want is None or len(cells) != len(want):
                problems.append(f"Table I {col!r} {label!r}: the data file has {want}, the README {row[j]!r}")
                continue
            for c, v in zip(cells, want):
                if not quotes(v, c):
                    problems.append(f"Table I {col!r} {label!r}: the README says {c}, the data file {v:.6g}")
    for sentence, (nc, nr, ni), (dc, dr, di) in DERIVED:
        try:
            x = values[nc][nr][ni] / values[dc][dr][di]
        except (KeyError, IndexError):
            problems.append(f"{sentence!r}: a cell it divides is not in the data file (DERIVED)")
            continue
        want = sentence.format(x=x)
        if not re.search(re.escape(" ".join(want.split())) + r"(?!\d|\.\d)", " ".join(text.split())):
            problems.append(f"the README should say {want!r} (Table I's figures; DERIVED)")
    bench = doc.get("bench")
    if bench:
        t = markdown_table(text, BENCH_ANCHOR)
        h = t[0]
        for row in t[1:]:
            fmt = row[0]
            if fmt not in bench["values"]:
                problems.append(f"bench table row {fmt!r} not in the data file: --update-expensive")
                continue
            v = bench["values"][fmt]
            for col, key in (("instructions / step", "instr_per_step"), ("vs CasADi", "ratio_to_casadi")):
                if col in h and not quotes(v[key], row[h.index(col)], BENCH_QUOTE_SLACK):
                    problems.append(f"bench {fmt} {col}: the README says {row[h.index(col)]}, the data file {v[key]:.4g}")
        if f"{bench['casadi_instr_per_step']:.0f} instructions per step" not in text:
            problems.append(f"the README does not quote CasADi's {bench['casadi_instr_per_step']:.0f} instructions per step")
    return problems


# ---- running the commands ---------------------------------------------------------------------

def run_table1(out: Path) -> dict[str, dict[str, list[float]]]:
    """Run Table I's command into ``out``: {column: {row label: [values]}}."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(table1_command(out), cwd=ROOT, env=env, capture_output=True, text=True)
    if r.returncode not in (0, 3):  # 3: a controller overspeeds (the baseline PI does here), outputs written
        raise RuntimeError(f"hosmc simulate failed ({r.returncode}):\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    ctrls = json.loads((out / "metrics.json").read_text())["controllers"]
    names = list(ctrls)  # metrics.json keeps the --controller order
    if len(names) != len(COLUMNS):
        raise RuntimeError(f"metrics.json has controllers {names}, expected one per column {list(COLUMNS)}")
    return {col: {label: [metric(ctrls[name], k, s) for k, s in cells] for label, cells in ROWS.items()}
            for col, name in zip(COLUMNS, names)}


def compare_table1(got: dict[str, dict[str, list[float]]], doc: dict[str, Any]) -> list[str]:
    problems = []
    for col, rows in doc["table1"]["values"].items():
        for label, want in rows.items():
            stats = [s or "value" for _, s in ROWS[label]]
            for v, w, s in zip(got[col][label], want, stats):
                tol = doc["table1"]["rel_tol"][s]
                if abs(v - w) > tol * abs(w):
                    problems.append(f"{col} {label} ({s}): {v:.6g}, band {w:.6g} +- {100 * tol:g} %")
    return problems


def run_bench(out: Path, rel_tol: float = BENCH_REL_TOL_DEFAULT) -> dict[str, Any]:
    r = subprocess.run([sys.executable, "-m", "bench.run", "--no-sim", "--out", str(out)], cwd=ROOT,
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"bench.run failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    res = json.loads((out / "bench.json").read_text())
    chain = [row for row in res["rows"] if row["impl"] == "generated (ours)" and row["controller"].startswith("chain")]
    return {"command": "python -m bench.run --no-sim (make bench)", "rel_tol": rel_tol,
            "casadi_instr_per_step": res["casadi_instr_per_step"],
            "values": {row["format"]: {"instr_per_step": row["instr_per_step"],
                                       "ratio_to_casadi": row["ratio_to_casadi"]} for row in chain}}


def run_sil() -> dict[str, Any]:
    r = subprocess.run([sys.executable, "-m", "bench.sil_speed", "--duration", "60", "--repeat", "3"], cwd=ROOT,
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"bench.sil_speed failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    m = re.search(r"\| SIL lockstep, virtual bus \| ([\d.]+) \| ([\d.]+) \|", r.stdout)
    if not m:
        raise RuntimeError(f"bench.sil_speed printed no SIL row:\n{r.stdout}")
    r_ = float(m.group(2))
    return {"command": "python -m bench.sil_speed --duration 60 --repeat 3 (make bench-sil)",
            "band": [round(r_ / SIL_BAND_FACTOR, 3), round(r_ * SIL_BAND_FACTOR, 3)], "ratio_to_in_process": r_}


def check_expensive(doc: dict[str, Any]) -> list[str]:
    problems = []
    with tempfile.TemporaryDirectory() as tmp:
        b = run_bench(Path(tmp) / "bench")
    want = doc["bench"]
    for fmt, v in want["values"].items():
        for key, w in v.items():
            got = b["values"][fmt][key]
            if abs(got - w) > want["rel_tol"] * abs(w):
                problems.append(f"bench {fmt} {key}: {got:.4g}, band {w:.4g} +- {100 * want['rel_tol']:g} %")
        print(f"check-numbers: bench {fmt}: {b['values'][fmt]['instr_per_step']:.0f} instructions/step, "
              f"{b['values'][fmt]['ratio_to_casadi']:.3f}x CasADi")
    s = run_sil()
    lo, hi = doc["sil"]["band"]
    print(f"check-numbers: SIL lockstep (virtual bus) at {s['ratio_to_in_process']:.3f}x the in-process loop's speed")
    if not lo <= s["ratio_to_in_process"] <= hi:
        problems.append(f"SIL lockstep / in-process speed {s['ratio_to_in_process']:.3f} outside [{lo}, {hi}]")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.readme_numbers", description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="re-run Table I's command and rewrite its values")
    ap.add_argument("--update-expensive", action="store_true", help="re-run bench and sil, rewrite their values")
    ap.add_argument("--check-expensive", action="store_true", help="re-run bench and sil, hold them to their bands")
    a = ap.parse_args(argv)
    doc = load() if DATA.exists() else {}
    doc["_about"] = ("Figures the README quotes, with the command that produces each and its band. "
                     "Regenerate: python -m tools.readme_numbers --update (Table I) / --update-expensive; "
                     "check: python -m tools.readme_numbers (README text), tests/test_readme_numbers.py, "
                     "make check-numbers.")
    if a.update:
        with tempfile.TemporaryDirectory() as tmp:
            values = run_table1(Path(tmp))
        doc["table1"] = {"command": "hosmc simulate --scenario paper --duration 600 --seed 1 "
                                    + " ".join(f"--controller {c}" for c in COLUMNS.values()) + " (tools/readme_numbers.py)",
                         "rel_tol": doc.get("table1", {}).get("rel_tol", TABLE1_REL_TOL_DEFAULT),
                         "values": {c: {k: [float(f"{x:.6g}") for x in v] for k, v in rows.items()}
                                    for c, rows in values.items()}}
        for col, rows in doc["table1"]["values"].items():
            for label, v in rows.items():
                print(f"readme_numbers: Table I {col!r} {label!r}: {' / '.join(f'{x:.4g}' for x in v)}")
    if a.update_expensive:
        with tempfile.TemporaryDirectory() as tmp:
            doc["bench"] = run_bench(Path(tmp) / "bench", doc.get("bench", {}).get("rel_tol", BENCH_REL_TOL_DEFAULT))
        doc["sil"] = run_sil()
    if a.update or a.update_expensive:
        save(doc)
        print(f"readme_numbers: wrote {DATA.relative_to(ROOT)}")
    problems = check_readme(doc)
    if a.check_expensive:
        problems += check_expensive(doc)
    for p in problems:
        print(f"readme_numbers: {p}")
    if not problems:
        print("readme_numbers: the README quotes the data file" + (" and the expensive figures are in their bands"
                                                                   if a.check_expensive else ""))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
