"""The floors of issue 11 for the shipped default FOWT law, in generated C, in our plant.

    .venv/bin/python -m bench.law_floors [--out out/law_floors] [--format q] [--seed 1]

Runs (bench.ctrl_cases.run_case, one after the other; about 20 runs):

- ``constant`` (18 m/s, still water, 300 s): travel per 100 s after the 60 s skip, in ``plant``
  (our plant with its 1 Hz second-order actuator) and ``direct`` (no actuator dynamics), with
  and without the sensor stage; floor 2 deg per 100 s;
- ``paper`` (600 s) in ``plant``: baseline, ROSCO, the paper's explicit law (fowt_r3.toml) and
  the default law, sensors off and on; floors: default travel <= 2x ROSCO's, rotor-speed std
  <= 0.7x ROSCO's (same sensors);
- ``paper`` and ``step`` in ``direct``: the command's rate at every sample <= rate_max (rate
  violations 0).

Writes ``<out>/floors.json`` and ``<out>/floors.md`` and prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from bench.ctrl_cases import run_case
from codegen.controller import DEFAULT_FOWT_SPEC
from codegen.spec import shipped_spec

PAPER_SPEC = "fowt_r3.toml"


def controllers(fmt: str) -> dict[str, str]:
    return {"baseline": "baseline", "rosco": "rosco",
            "paper law": f"rbfnn-hosmc-c:{fmt},spec={shipped_spec(PAPER_SPEC)}",
            "default law": f"rbfnn-hosmc-c:{fmt},spec={shipped_spec(DEFAULT_FOWT_SPEC)}"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.law_floors")
    ap.add_argument("--out", default="out/law_floors")
    ap.add_argument("--format", default="q", choices=["f64", "f32", "q"])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    C = controllers(args.format)
    runs: list[dict[str, Any]] = []

    def run(label: str, case: str, host: str, sensors: bool) -> dict[str, Any]:
        m = run_case(C[label], case, host, args.seed, sensors=sensors)
        row = {"controller": label, "case": case, "host": host, "sensors": sensors, **m}
        runs.append(row)
        print(f"{label:12s} {case:9s} {host:7s} sensors={'on ' if sensors else 'off'} "
              f"speed std {m['rotor_speed_std_rpm']:.3f} rpm, travel {m['travel_deg']:.1f} deg "
              f"({m['travel_per_100s_deg']:.3g}/100 s), rate violations {m['rate_violations']}, "
              f"max cmd jump {m['max_jump_cmd_deg']:.3f} deg", flush=True)
        return m

    floors: list[tuple[str, str, bool]] = []
    for host in ("plant", "direct"):
        for sensors in (False, True):
            m = run("default law", "constant", host, sensors)
            floors.append((f"constant, {host}, sensors {'on' if sensors else 'off'}: travel per 100 s <= 2 deg",
                           f"{m['travel_per_100s_deg']:.3g} deg", m["travel_per_100s_deg"] <= 2.0))
    for sensors in (False, True):
        ms = {lab: run(lab, "paper", "plant", sensors) for lab in C}
        d, r = ms["default law"], ms["rosco"]
        tag = f"paper, plant, sensors {'on' if sensors else 'off'}"
        tr = d["travel_deg"] / r["travel_deg"]
        sr = d["rotor_speed_std_rpm"] / r["rotor_speed_std_rpm"]
        floors.append((f"{tag}: travel <= 2x ROSCO", f"{d['travel_deg']:.0f} / {r['travel_deg']:.0f} deg = {tr:.2f}x",
                       tr <= 2.0))
        floors.append((f"{tag}: rotor-speed std <= 0.7x ROSCO",
                       f"{d['rotor_speed_std_rpm']:.3f} / {r['rotor_speed_std_rpm']:.3f} rpm = {sr:.2f}x", sr <= 0.7))
    for case in ("paper", "step"):
        for sensors in (False, True):
            m = run("default law", case, "direct", sensors)
            floors.append((f"{case}, direct, sensors {'on' if sensors else 'off'}: command rate <= rate_max at every sample",
                           f"{m['rate_violations']} violations, max jump {m['max_jump_cmd_deg']:.3f} deg per 10 ms",
                           m["rate_violations"] == 0))
    lines = [f"# Issue-11 floors, default law {DEFAULT_FOWT_SPEC} in generated C ({args.format}), seed {args.seed}", "",
             "| floor | measured | met |", "|---|---|---|"]
    lines += [f"| {f} | {v} | {'yes' if ok else 'NO'} |" for f, v, ok in floors]
    lines += ["", "| controller | case | host | sensors | speed std [rpm] | travel [deg] | travel/100 s [deg] | "
              "ptfm pitch std [deg] | rate viol. |", "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | {r['case']} | {r['host']} | {'on' if r['sensors'] else 'off'} | "
              f"{r['rotor_speed_std_rpm']:.3f} | {r['travel_deg']:.1f} | {r['travel_per_100s_deg']:.3g} | "
              f"{r['platform_pitch_std_deg']:.3f} | {r['rate_violations']} |" for r in runs]
    text = "\n".join(lines) + "\n"
    (out / "floors.md").write_text(text)
    (out / "floors.json").write_text(json.dumps({"runs": runs, "floors": floors}, indent=1, default=str) + "\n")
    print(text)
    return 0 if all(ok for _, _, ok in floors) else 1


if __name__ == "__main__":
    sys.exit(main())
