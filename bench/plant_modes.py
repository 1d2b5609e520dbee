"""Table I of the baseline PI and the HOSMC prototype with each plant flexibility and the sensors.

Run: ``.venv/bin/python -m bench.plant_modes [--duration 600] [--seed 1] [--out out/plant_modes]``.
Each row is one ``hosmc simulate --scenario paper --controller baseline --controller
rbfnn-hosmc --duration D --seed S`` with the ``--plant`` / ``--sensors`` options shown; the
metrics come from its metrics.json. About 15 s of wall time per row on an idle core.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
from pathlib import Path

from hosmc.cli import EXIT_OVERSPEED
from hosmc.cli import main as hosmc_main


def simulate_main(argv: list[str]) -> int:
    return hosmc_main(["simulate", *argv])

CASES: list[tuple[str, list[str]]] = [
    ("default (rigid, hub point, ideal sensors)", []),
    ("two-mass drivetrain", ["--plant", "drivetrain=two-mass"]),
    ("tower fore-aft mode", ["--plant", "tower_fa=on"]),
    ("rotor-effective wind", ["--plant", "rotor_effective_wind=on"]),
    ("all three", ["--plant", "drivetrain=two-mass", "--plant", "tower_fa=on",
                   "--plant", "rotor_effective_wind=on"]),
    ("sensors on (rigid plant)", ["--sensors", "on"]),
    ("all three + sensors", ["--plant", "drivetrain=two-mass", "--plant", "tower_fa=on",
                             "--plant", "rotor_effective_wind=on", "--sensors", "on"]),
]
CONTROLLERS = ("baseline", "rbfnn-hosmc")


def _row(m: dict) -> str:
    return (f"{m['rotor_speed_rpm']['mean']:.3f} / {m['rotor_speed_rpm']['std']:.3f} | "
            f"{m['platform_pitch_deg']['mean']:.3f} / {m['platform_pitch_deg']['std']:.3f} | "
            f"{m['platform_pitch_rate_deg_s']['std']:.3f} | {m['blade_pitch_travel_deg']:.0f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.plant_modes")
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="out/plant_modes")
    args = ap.parse_args(argv)
    lines = ["| plant | controller | rotor speed mean / std [rpm] | platform pitch mean / std "
             "[deg] | pitch rate std [deg/s] | blade-pitch travel [deg] |",
             "|---|---|---|---|---|---|"]
    for i, (label, opts) in enumerate(CASES):
        out = Path(args.out) / f"case{i}"
        cmd = ["--scenario", "paper", "--duration", str(args.duration), "--seed",
               str(args.seed), "--out", str(out), "--no-plots", "--no-progress"]
        for c in CONTROLLERS:
            cmd += ["--controller", c]
        with contextlib.redirect_stdout(io.StringIO()):
            rc = simulate_main(cmd + opts)
        if rc not in (0, EXIT_OVERSPEED):  # an overspeed (the baseline in turbulence) is a row, not a failure
            print(f"{label}: hosmc simulate failed with {rc}")
            return rc
        doc = json.loads((out / "metrics.json").read_text())
        for c in CONTROLLERS:
            lines.append(f"| {label} `{' '.join(opts) or '-'}` | {c} | "
                         f"{_row(doc['controllers'][c])} |")
        print(lines[-2], lines[-1], sep="\n", flush=True)
    (Path(args.out) / "table.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {Path(args.out) / 'table.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
