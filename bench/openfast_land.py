"""Our land-based plant against OpenFAST on ROSCO's land deck, ROSCO's library in both.

Run: ``.venv/bin/python -m bench.openfast_land --openfast PATH [--cases steady,step,turbulent]
[--out out/openfast_land]``. Needs an OpenFAST executable (``$OPENFAST`` or ``--openfast``) and
the rosco wheel (make setup). Per case: the same hub wind for both (steady 18 m/s; 14 -> 20 m/s
at 60 s; the land-turbulent Kaimal record of seed 1 as a spatially uniform InflowWind file),
ROSCO called every 0.00625 s (the deck's DT) in both; statistics from 60 s; Welch spectra of
the tower-top fore-aft deflection and the generator speed, peaks in 0.2-0.6 Hz (tower) and
1.0-3.0 Hz (drivetrain). Our plant: ``land-*`` (fixed platform, two-mass drivetrain, first
tower fore-aft mode) with the pitch actuator made close to OpenFAST's (none): 10 Hz, 10 deg/s.
Prints a Markdown table and writes it with the time series into ``--out``. Several minutes.
``--write-reference`` also stores OpenFAST's statistics in ``tests/data/openfast_land.json``,
the table tests/test_openfast_land.py holds our plant to (no OpenFAST needed to re-check).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.signal import welch

from sim_python.discon import DisconController, prepare_rosco_infile, rosco_library
from sim_python.plant import Plant
from sim_python.runner import simulate
from sim_python.scenario import build_inputs, get_scenario, initial_state, with_changes

DT = 0.00625
SKIP = 60.0
REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / "openfast_land.json"
ACTUATOR = {"act_w0": 2 * np.pi * 10.0, "pitch_rate_max": np.radians(10.0)}


def _case(name: str):
    if name == "steady":
        sc = with_changes(get_scenario("land-constant"), value=18.0, duration=180.0)
    elif name == "step":
        sc = with_changes(get_scenario("land-step"), before=14.0, after=20.0, t_step=60.0,
                          duration=180.0)
    elif name == "turbulent":
        sc = with_changes(get_scenario("land-turbulent"), duration=600.0)
    else:
        raise ValueError(f"unknown case {name!r} (steady, step, turbulent)")
    return with_changes(sc, plant=replace(sc.plant, **ACTUATOR))


def _set(path: Path, values: dict[str, str]) -> None:
    """Replace the value (first token) of OpenFAST input lines whose second token is a key."""
    lines = path.read_text().splitlines()
    left = dict(values)
    for i, line in enumerate(lines):
        tok = line.split()
        if len(tok) >= 2 and tok[1] in left:
            lines[i] = f"{left.pop(tok[1])}   {tok[1]}   " + " ".join(tok[2:])
    if left:
        raise ValueError(f"{path.name}: keys not found: {', '.join(left)}")
    path.write_text("\n".join(lines) + "\n")


def _openfast_case(exe: Path, deck: Path, work: Path, sc, inputs, x0, lib: Path,
                   infile: Path) -> dict[str, np.ndarray]:
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(deck, work)
    fst = work / "NREL-5MW.fst"
    _set(fst, {"Echo": "False", "TMax": f"{sc.duration:g}", "DT": f"{DT}", "SumPrint": "False",
               "DT_Out": "0.025", "OutFileFmt": "1"})
    _set(work / "NRELOffshrBsline5MW_Onshore_ServoDyn.dat",
         {"DLL_FileName": f'"{lib}"', "DLL_InFile": f'"{infile}"'})
    beta = np.degrees(x0.beta)
    _set(work / "NRELOffshrBsline5MW_Onshore_ElastoDyn.dat",
         {"RotSpeed": f"{x0.omega * 30 / np.pi:.6f}", "BlPitch(1)": f"{beta:.6f}",
          "BlPitch(2)": f"{beta:.6f}", "BlPitch(3)": f"{beta:.6f}",
          "TTDspFA": f"{x0.tower:.6f}"})
    inflow = work / "NRELOffshrBsline5MW_InflowWind.dat"
    if sc.kind == "constant":
        _set(inflow, {"WindType": "1", "HWindSpeed": f"{sc.value:g}", "PLexp": "0"})
    else:
        t = np.arange(inputs.wind.size) * inputs.dt
        keep = slice(None, None, max(1, int(round(0.05 / inputs.dt))))
        rows = [f"{ti:.5f} {ui:.6f} 0 0 0 0 0 0" for ti, ui in zip(t[keep], inputs.wind[keep])]
        if sc.kind == "step":  # the step itself, not a 50 ms ramp
            rows = [f"0 {sc.before:g} 0 0 0 0 0 0", f"{sc.t_step - 1e-4:.4f} {sc.before:g} 0 0 0 0 0 0",
                    f"{sc.t_step:.4f} {sc.after:g} 0 0 0 0 0 0",
                    f"{sc.duration + 10:g} {sc.after:g} 0 0 0 0 0 0"]
        (work / "wind.hh").write_text("! time wind dir vert hshear vshear lvshear gust\n"
                                      + "\n".join(rows) + "\n")
        _set(inflow, {"WindType": "2", "Filename_Uni": '"wind.hh"'})
    log = work / "openfast.log"
    with log.open("w") as fh:
        rc = subprocess.run(["nice", "-n", "10", str(exe), fst.name], cwd=work, stdout=fh,
                            stderr=subprocess.STDOUT).returncode
    out = work / "NREL-5MW.out"
    if rc != 0 or not out.is_file():
        raise RuntimeError(f"OpenFAST failed ({rc}); see {log}")
    lines = out.read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.split()[:1] == ["Time"])
    names = lines[head].split()
    data = np.loadtxt(lines[head + 2:])
    return {n: data[:, i] for i, n in enumerate(names)}


def _peak(x: np.ndarray, dt: float, lo: float, hi: float) -> float:
    f, p = welch(x - np.mean(x), fs=1.0 / dt, nperseg=min(x.size, int(round(102.4 / dt))))
    band = (f >= lo) & (f <= hi)
    return float(f[band][np.argmax(p[band])])


def _stats(t, rotor, pitch, tower, gen, dt) -> dict[str, float]:
    w = t >= SKIP
    return {"rotor_mean": float(np.mean(rotor[w])), "rotor_std": float(np.std(rotor[w])),
            "rotor_max": float(np.max(rotor[w])), "pitch_mean": float(np.mean(pitch[w])),
            "pitch_std": float(np.std(pitch[w])), "tower_peak_hz": _peak(tower[w], dt, 0.2, 0.6),
            "drivetrain_peak_hz": _peak(gen[w], dt, 1.0, 3.0)}


def run_ours(name: str, lib: Path, infile: Path, out: Path):
    """Our land plant with ROSCO's library in case ``name``: (stats, scenario, inputs, x0, result)."""
    sc = _case(name)
    inputs = build_inputs(sc, sc.duration, DT / 2, 1)
    plant = Plant(sc.plant)
    x0 = initial_state(sc, plant)
    ctrl = DisconController(lib, infile, ts=DT, out_dir=out)
    try:
        r = simulate(ctrl, inputs, sc.duration, x0, plant=plant)
    finally:
        ctrl.close()
    stats = _stats(r["t"], r["rotor_speed_rpm"], r["blade_pitch_deg"], r["tower_top_defl_m"],
                   r["gen_speed_rpm"], DT)
    return stats, sc, inputs, x0, r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.openfast_land")
    ap.add_argument("--openfast", default=os.environ.get("OPENFAST"))
    ap.add_argument("--cases", default="steady,step,turbulent")
    ap.add_argument("--out", default="out/openfast_land")
    ap.add_argument("--write-reference", action="store_true",
                    help=f"store OpenFAST's statistics in {REFERENCE.relative_to(REFERENCE.parents[2])}")
    args = ap.parse_args(argv)
    if not args.openfast or not Path(args.openfast).is_file():
        print("bench.openfast_land: error: --openfast: no OpenFAST executable given or found")
        return 2
    found = rosco_library()
    if found is None:
        print("bench.openfast_land: error: the rosco wheel is not installed (make setup)")
        return 2
    lib, rosco_in = found
    out = Path(args.out).resolve()
    infile = prepare_rosco_infile(rosco_in, out / "rosco", logging_level=0)
    deck = rosco_in.parent
    rows = ["| case | host | rotor speed mean / std / max [rpm] | pitch mean / std [deg] | "
            "tower peak [Hz] | drivetrain peak [Hz] | wall [s] |", "|---|---|---|---|---|---|---|"]
    reference: dict[str, dict[str, float]] = {}
    for name in args.cases.split(","):
        w0 = time.perf_counter()
        ours, sc, inputs, x0, r = run_ours(name, lib, infile, out / "ours")
        w1 = time.perf_counter()
        of = _openfast_case(Path(args.openfast), deck, out / f"openfast_{name}", sc, inputs, x0,
                            lib, infile)
        w2 = time.perf_counter()
        theirs = _stats(of["Time"], of["RotSpeed"], of["BldPitch1"], of["TTDspFA"],
                        of["GenSpeed"], float(of["Time"][1] - of["Time"][0]))
        for host, s, wall in (("our plant", ours, w1 - w0), ("OpenFAST", theirs, w2 - w1)):
            rows.append(f"| {name} | {host} | {s['rotor_mean']:.3f} / {s['rotor_std']:.3f} / "
                        f"{s['rotor_max']:.2f} | {s['pitch_mean']:.2f} / {s['pitch_std']:.3f} | "
                        f"{s['tower_peak_hz']:.3f} | {s['drivetrain_peak_hz']:.2f} | {wall:.0f} |")
        ratio = {k: ours[k] / theirs[k] for k in ("rotor_std", "pitch_std", "tower_peak_hz",
                                                   "drivetrain_peak_hz")}
        rows.append(f"| {name} | ours / OpenFAST | std {ratio['rotor_std']:.2f} | std "
                    f"{ratio['pitch_std']:.2f} | {ratio['tower_peak_hz']:.3f} | "
                    f"{ratio['drivetrain_peak_hz']:.3f} | |")
        np.savez(out / f"{name}.npz", ours_t=r["t"], ours_rotor=r["rotor_speed_rpm"],
                 ours_pitch=r["blade_pitch_deg"], ours_tower=r["tower_top_defl_m"],
                 ours_gen=r["gen_speed_rpm"], of_t=of["Time"], of_rotor=of["RotSpeed"],
                 of_pitch=of["BldPitch1"], of_tower=of["TTDspFA"], of_gen=of["GenSpeed"])
        print("\n".join(rows[-3:]), flush=True)
        reference[name] = {k: round(v, 4) for k, v in theirs.items()}
    (out / "table.md").write_text("\n".join(rows) + "\n")
    print(f"wrote {out / 'table.md'}")
    if args.write_reference:
        old = json.loads(REFERENCE.read_text())["cases"] if REFERENCE.is_file() else {}
        doc = {"source": "python -m bench.openfast_land --write-reference (OpenFAST v5.0.0 from "
                         "../shared/vendor, ROSCO 2.10.6's land deck and library)",
               "dt": DT, "skip_s": SKIP, "cases": {**old, **reference}}
        REFERENCE.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        print(f"wrote {REFERENCE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
