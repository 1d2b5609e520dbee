"""`make run`: the main job end to end on the embedded default.

1. derive Hong's HOSMC for r = 3 (exact exponents) and check the chain spec;
2. generate C for the default FOWT spec in every format, compile it warning-free and replay
   random trajectories through it: C == Python reference, bit for bit;
3. simulate the paper scenario (600 s) with the baseline PI, the paper's law (fowt_r3.toml) and the
   default law (fowt_r2_implicit.toml) in generated C in process, the DISCON and ROSCO;
4. run the generated C controller over SIL: lockstep over real SocketCAN vcan0 with the C
   ECU program (inside user-mode Linux when the kernel has no CAN), else the virtual bus;
5. write Table I beside the paper's numbers, the figures and a Markdown report into one
   folder, and print its path.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from can_bridge import prebuild
from codegen import discon
from codegen.check import check
from codegen.controller import DEFAULT_FOWT_SPEC, Controller, shipped
from codegen.derive_report import derive_document
from codegen.generate import generate_files
from codegen.records import FORMATS
from codegen.replay import build_c, encode_inputs, parse_inputs, run_c, run_python_lanes
from codegen.rounding import round_half_up_array
from codegen.spec import load, shipped_spec
from hosmc.cli import EXIT_OVERSPEED
from hosmc.report import table_one
from sim_python.discon import prepare_rosco_infile, rosco_library
from sim_python.metrics import overspeed_lines

CHAIN_SPEC = "chain_r3_stable.toml"
PAPER_SPEC = "fowt_r3.toml"  # the paper's law (explicit r = 3, actuator inverse), reproducible beside the default
DEFAULT_FORMAT = "q"  # what a PLC without an FPU runs; f32/f64 are one option away
ROOT = Path(__file__).resolve().parents[1]  # the checkout (for .ci/uml-vcan-run)


T0 = time.perf_counter()


def say(msg: str) -> None:
    """A progress line; stage headers carry the time since the start."""
    stamp = f" ({time.perf_counter() - T0:.0f} s)" if msg.startswith("[") else ""
    print(msg + stamp, flush=True)


def replay_proof(ctrl: Controller, gen: Path, build: Path, steps: int = 2000, lanes: int = 8) -> dict[str, int]:
    """Random trajectories (``lanes`` of steps / lanes each, the state carried within each)
    through the compiled C and the reference; the number of records that differ."""
    prog = ctrl.program
    out = {}
    rng = np.random.default_rng(0)
    lo = np.array([v.lo for v in prog.inputs])
    hi = np.array([v.hi for v in prog.inputs])
    for fmt in FORMATS:
        exe = build_c(gen, ctrl, fmt, build)
        trajs, texts = [], []
        for _ in range(lanes):
            x = rng.uniform(lo, hi, size=(steps // lanes, len(lo)))
            if fmt == "f32":
                x = x.astype(np.float32)
            elif fmt == "q":
                x = round_half_up_array(x, np.array([ctrl.q.plan.var_frac[v.name] for v in prog.inputs]))
            texts.append(encode_inputs(ctrl, fmt, x))
            trajs.append(parse_inputs(ctrl, fmt, texts[-1].splitlines()))  # the records, as C reads them
        py = run_python_lanes(ctrl, fmt, trajs)
        out[fmt] = sum(a != b for text, p in zip(texts, py) for a, b in zip(run_c(exe, text), p, strict=True))
    return out


def vcan_mode() -> tuple[str, list[str]]:
    """How to reach a real vcan0: ('native'|'uml'|'none', command prefix)."""
    if Path("/sys/class/net/vcan0").exists():
        return "native", []
    runner = ROOT / ".ci" / "uml-vcan-run"
    if runner.exists():
        res = subprocess.run([str(runner), "--check"], capture_output=True, text=True)
        if res.returncode == 0:
            return "uml", [str(runner), "-t", "1200", "--"]
        return "none", [res.stdout.strip().splitlines()[-1] if res.stdout.strip() else "uml-vcan-run --check failed"]
    return "none", ["no .ci/uml-vcan-run"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="make run")
    ap.add_argument("--out", default="out/run")
    ap.add_argument("--format", default=DEFAULT_FORMAT, choices=["f64", "f32", "q"])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bus", choices=["auto", "virtual", "vcan"], default="auto")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = Path(args.out).resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    py = sys.executable
    hosmc = [py, "-m", "hosmc.cli"]
    report: list[str] = ["# hosmc-plc main job", ""]

    say("[1/5] derive and check")
    doc = derive_document(3, None)
    chain = load(shipped_spec(CHAIN_SPEC))
    res = check(chain)
    say(f"      r = 3: beta = {doc['beta']}, homogeneous = {doc['homogeneity']['homogeneous']}, "
        f"dV0/dsigma_3 == psi_3: {doc['dV0_dsigma_r_equals_psi_r']}; check {CHAIN_SPEC}: "
        f"{'converges' if res.converged else 'does not converge'}")
    report += ["## Derivation", "", f"- r = 3, kappa = {doc['kappa']}, beta = {', '.join(doc['beta'])}, "
               f"homogeneous: {doc['homogeneity']['homogeneous']}", f"- psi_3 = `{doc['psi_r']}`",
               f"- `hosmc check` {CHAIN_SPEC}: {'converges' if res.converged else 'does not converge'}", ""]

    say("[2/5] generate, build and prove the C (f64, f32, q)")
    ctrl = shipped(DEFAULT_FOWT_SPEC)
    gen = out / "generated_c"
    generate_files(ctrl, list(FORMATS), gen)
    build = out / "build"
    build.mkdir()
    mism = replay_proof(ctrl, gen, build)
    say(f"      {DEFAULT_FOWT_SPEC}: compiled with -Werror; replay of 2000 random steps (8 trajectories of 250, "
        f"state carried), mismatching records: {mism}")
    report += ["## Generated C", "", f"- spec `{DEFAULT_FOWT_SPEC}`, files in `generated_c/`, compiled with "
               "`-std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wdouble-promotion -Wshadow`",
               "- replay, 2000 random steps per format (8 trajectories of 250, the state carried within each), "
               f"records differing C vs Python: {mism}", ""]

    say(f"[3/5] simulate the paper scenario, {args.duration:g} s: baseline, the paper's law and the default law in "
        f"generated C ({args.format}) in process, the generated DISCON library, ROSCO")
    discon.generate(ctrl, gen)
    lib = discon.build(ctrl, gen / "discon", build / "discon")
    paper = f"rbfnn-hosmc-c:{args.format},spec={shipped_spec(PAPER_SPEC)}"
    controllers = ["baseline", paper, f"rbfnn-hosmc-c:{args.format}",
                   f"discon:{lib},infile={gen / 'discon' / f'{ctrl.name}_discon.in'}"]
    names = {"baseline": "baseline", paper: f"paper's law, generated C ({args.format})",
             f"rbfnn-hosmc-c:{args.format}": f"default law, generated C ({args.format})",
             controllers[3]: "default law, generated DISCON (f32)"}
    rosco = rosco_library()
    if rosco is not None:
        controllers.append(f"discon:{rosco[0]},infile={prepare_rosco_infile(rosco[1], build / 'rosco')}")
        names[controllers[-1]] = "ROSCO 2.10.6"
    else:
        say("      ROSCO not installed (make setup installs it with pip --no-deps): its column is left out")
    sim_dir = out / "simulate"
    sim_cmd = [*hosmc, "simulate", "--scenario", "paper", "--duration", str(args.duration), "--seed",
               str(args.seed), "--out", str(sim_dir), "--no-progress"]
    for c in controllers:
        sim_cmd += ["--controller", c]

    # [4/5] runs beside [3/5]: independent stages, one core each (the SIL over vcan is one
    # user-mode Linux process with one CPU)
    mode, prefix = ("none", ["--bus virtual"]) if args.bus == "virtual" else vcan_mode()
    sil_dir = out / "sil"
    common = ["--format", args.format, "--scenario", "paper", "--duration", str(args.duration), "--seed",
              str(args.seed), "--out", str(sil_dir), "--reference"]
    if mode in ("native", "uml"):
        bus_desc = f"real SocketCAN vcan0 ({'kernel' if mode == 'native' else 'inside user-mode Linux'}), C ECU program"
        prebuild.ensure_built()  # on the host: gcc inside user-mode Linux is about 20x slower
        sil_cmd = [*prefix, *hosmc, "sil", "--bus", "socketcan:vcan0", "--ecu", "c", *common]
    else:
        bus_desc = f"python-can virtual bus, Python node running the generated C (no vcan: {prefix[0]})"
        sil_cmd = [*hosmc, "sil", "--bus", "virtual", "--ecu", "python", *common]
    sil_proc = subprocess.Popen(sil_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    r = subprocess.run(sim_cmd, capture_output=True, text=True, cwd=build)  # ROSCO writes its files into cwd
    if r.returncode not in (0, EXIT_OVERSPEED):  # an overspeed is a finding to report, not a failed stage
        sil_proc.kill()
        say(r.stdout[-3000:] + r.stderr[-3000:])
        return 1
    sim_metrics = json.loads((sim_dir / "metrics.json").read_text())
    labels = [names[c] for c in controllers]  # metrics.json keeps the --controller order
    over = overspeed_lines(dict(zip(labels, sim_metrics["controllers"].values())))
    for line in over:
        say(f"      {line}")

    say("[4/5] SIL: the generated C controller over CAN, lockstep (run beside [3/5])")
    say(f"      bus: {bus_desc}")
    sil_out = sil_proc.communicate()[0]
    sil_ok = sil_proc.returncode == 0 and (sil_dir / "metrics.json").exists()
    if not sil_ok and mode != "none":
        say(f"      vcan SIL failed (exit {sil_proc.returncode}): {sil_out.strip().splitlines()[-1:]}; "
            "falling back to the virtual bus")
        bus_desc = "python-can virtual bus (the vcan run failed), Python node running the generated C"
        r = subprocess.run([*hosmc, "sil", "--bus", "virtual", "--ecu", "python", *common], capture_output=True,
                           text=True, cwd=ROOT)
        sil_ok, sil_out = r.returncode == 0 and (sil_dir / "metrics.json").exists(), r.stdout + r.stderr
    if not sil_ok:
        say(sil_out[-2000:])
        return 1
    sil_metrics = json.loads((sil_dir / "metrics.json").read_text())

    say("[5/5] Table I and the report")
    table = table_one(sim_metrics, labels, sil_metrics, args.format)
    say(table)
    sil = sil_metrics.get("sil", {})
    lat = sil.get("latency", {}).get("sensor_to_command", {})
    sil_lines = [f"- bus: {bus_desc}",
                 f"- lockstep speed: {sil.get('speed_x_realtime', float('nan')):.1f}x real time; sensor-to-command "
                 f"latency p50 {lat.get('p50_ms', float('nan')):.3g} ms, p99 {lat.get('p99_ms', float('nan')):.3g} ms",
                 f"- commands: {json.dumps(sil.get('commands', {}))}",
                 f"- CAN log: `sil/{Path(str(sil.get('log', 'can.blf'))).name}` (python-can LogReader, decoded with "
                 "`can_bridge/fowt.dbc`)"]
    if "reference" in sil:
        sil_lines.append("- trajectory equal, bit for bit, to the in-process loop with the same CAN quantisation: "
                         f"{sil['reference'].get('equal')}")
    for line in sil_lines:
        say("      " + line[2:])
    report += [f"## Paper scenario ({args.duration:g} s, wind 18 m/s TI 15 %, waves Hs 5.18 m Tp 12 s, seed "
               f"{args.seed}; statistics after the first 60 s)", "", table, "",
               "The SIL column runs the same controller with every signal quantised by the DBC, so its trajectory "
               "differs from the in-process column (a switching law amplifies the last bit); the SIL run is compared "
               "bit for bit with an in-process loop that quantises the same way.", "",
               *(f"**{line}** (`hosmc simulate` exits {EXIT_OVERSPEED} on such a run)\n" for line in over),
               "## SIL", "", *sil_lines, ""]
    report += ["## Figures", "", "In process (`simulate/`):", ""]
    report += [f"![{png.stem}](simulate/{png.name})" for png in sorted(sim_dir.glob("*.png"))]
    report += ["", "Over SIL (`sil/`):", ""]
    report += [f"![{png.stem}](sil/{png.name})" for png in sorted(sil_dir.glob("*.png"))]
    (out / "report.md").write_text("\n".join(report) + "\n")
    (out / "table1.md").write_text(table + "\n")
    say(f"done in {time.perf_counter() - t0:.0f} s; report: {out / 'report.md'}")
    say(f"output folder: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
