"""`hosmc`: derive, check, generate, replay, discon, simulate, sil, sweep.

The application shell: every subcommand parses its options, calls the libraries (codegen,
sim_python, can_bridge) and prints. A user's mistake (bad spec, bad option, bad record, an
output folder that cannot be written) is one line on stderr and exit code 2; a controller or
a bus failing during a run is exit 1; a simulate run whose rotor speed exceeded the overspeed
limit is exit 3 (its outputs written, one line per such controller); tracebacks are for bugs
only.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import Any, Callable, Sequence

from codegen import __version__
from codegen.spec import SpecError

FORMATS = ("f64", "f32", "q")
EXIT_OVERSPEED = 3
"""`hosmc simulate`: the run finished and wrote its outputs, but a controller's rotor speed
exceeded the overspeed limit (sim_python.metrics.ROTOR_SPEED_LIMIT_RPM) in the metric window"""


class UserError(Exception):
    """A mistake in the user's input (option, record, file): one line, exit 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> Any:  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def writable_dir(path: str, option: str = "--out") -> Path:
    """Create the folder (and its parents) and check it can be written: by writing a probe
    file into it, since permission bits do not tell (root, read-only mounts, /proc)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{option} {path}: is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"{option} {path}: cannot create the folder ({e.strerror})") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".hosmc-probe-", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise UserError(f"{option} {path}: the folder is not writable ({e.strerror})") from None
    return p


# ---------------------------------------------------------------- codegen commands

def cmd_derive(args: argparse.Namespace) -> int:
    from codegen.derive_report import derive_document, derive_text

    if not 1 <= args.order <= 8:
        raise UserError(f"--order: must be in 1..8 (got {args.order})")
    gains = None
    if args.gains is not None:
        gains = [g.strip() for g in args.gains.split(",")]
        if len(gains) != args.order:
            raise UserError(f"--gains: must have r = {args.order} comma-separated values (got {len(gains)})")
        for i, g in enumerate(gains):
            try:
                val = float(g)
            except ValueError:
                raise UserError(f"--gains: entry {i + 1} is not a number ({g!r})") from None
            if not val > 0 or val == float("inf"):
                raise UserError(f"--gains: entry {i + 1} must be finite and > 0 (got {g})")
    doc = derive_document(args.order, gains)
    if args.format == "json":
        print(json.dumps(doc, indent=2))
    else:
        print(derive_text(doc, args.order, gains, args.format == "latex"))
    return 0


#: the wind speed [m/s] of the plant trim at which a FOWT spec's input gain is compared with the
#: plant's (the paper scenario's mean wind; g_sn keeps its sign over the whole of region 3)
INPUT_GAIN_CHECK_WIND = 18.0


def input_gain_mismatch(spec: Any) -> str | None:
    """For a FOWT spec: why the sign of ``fowt.input_gain`` makes the loop diverge on the
    plant (its linearised d(de/dt)/d(pitch), sim_python.hosmc_prototype.input_gain_from_plant,
    has the other sign), or None. The law inverts the input gain, so a flipped sign turns the
    pitch loop into positive feedback."""
    if spec.fowt is None:
        return None
    from sim_python.hosmc_prototype import input_gain_from_plant

    f = spec.fowt
    g_plant = input_gain_from_plant(INPUT_GAIN_CHECK_WIND, k_y=f.k_y, w_rd=f.rated_rotor_speed)[0]
    if (f.input_gain > 0) == (g_plant > 0):
        return None
    return (f"fowt.input_gain: {f.input_gain:+g} rpm/s per deg has the opposite sign of the plant's "
            f"d(de/dt)/d(pitch) = {g_plant:+.4g} rpm/s per deg (sim_python's linearisation at the "
            f"{INPUT_GAIN_CHECK_WIND:g} m/s trim): the pitch loop would be positive feedback and diverge")


def cmd_check(args: argparse.Namespace) -> int:
    from codegen.check import check, format_result
    from codegen.spec import load

    spec = load(args.spec)
    if not args.duration > 0:
        raise UserError(f"--duration: must be > 0 (got {args.duration})")
    bad_sign = input_gain_mismatch(spec)
    if bad_sign is not None:
        raise UserError(bad_sign)
    res = check(spec, duration=args.duration, n_states=args.states)
    print(format_result(spec, res))
    return 0 if res.converged else 1


def cmd_generate(args: argparse.Namespace) -> int:
    from codegen.controller import load_controller
    from codegen.generate import generate_files

    ctrl = load_controller(args.spec)
    out = writable_dir(args.out)
    bad_sign = input_gain_mismatch(ctrl.spec)
    if bad_sign is not None:  # the C is what was asked for; `hosmc check` refuses such a spec
        print(f"hosmc generate: warning: {bad_sign}", file=sys.stderr)
    for p in generate_files(ctrl, list(FORMATS) if args.format == "all" else [args.format], out):
        print(p)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from codegen.controller import load_controller
    from codegen.generate import write_texts
    from codegen.replay import ParseError, StateRefused, build_c, parse_records, run_python

    ctrl = load_controller(args.spec)
    if args.describe:
        doc: dict[str, Any] = {"spec": ctrl.spec.source, "format": args.format, "fields": ctrl.fields(args.format)}
        if args.format == "q":  # where the fixed-point step keeps a range check (codegen.qbounds)
            from codegen.qbounds import saturation_sites

            doc["range_checks"] = saturation_sites(ctrl.program, ctrl.q.bounds)
        print(json.dumps(doc, indent=2))
        return 0
    if args.impl == "python":
        try:
            rows = parse_records(ctrl, args.format, sys.stdin)
            run_python(ctrl, args.format, rows, sys.stdout)
        except (ParseError, StateRefused) as e:
            raise UserError(str(e)) from None
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        gen = Path(args.gen_dir) if args.gen_dir else Path(tmp) / "gen"
        if not args.gen_dir:
            write_texts(ctrl.texts_for([args.format]), gen)
        exe = build_c(gen, ctrl, args.format, Path(tmp))
        res = subprocess.run([str(exe)], stdin=sys.stdin, stdout=sys.stdout, stderr=subprocess.PIPE, text=True)
        if res.returncode != 0:
            raise UserError(res.stderr.strip().splitlines()[-1] if res.stderr.strip() else f"replay exited {res.returncode}")
    return 0


def cmd_discon(args: argparse.Namespace) -> int:
    from codegen import discon
    from codegen.controller import load_controller

    ctrl = load_controller(args.spec)
    out = writable_dir(args.out)
    src = Path(args.src) if args.src else discon.generate(ctrl, out)[0].parent
    print(discon.build(ctrl, src, out))
    return 0


# ---------------------------------------------------------------- runs

def _add_case_arguments(p: argparse.ArgumentParser, out: str, campaign: bool = False) -> None:
    """The options of a case (``campaign``: without --seed and --wind-speed, which sweep lists)."""
    from sim_python.scenario import SCENARIOS

    p.add_argument("--scenario", default="paper", help=f"input scenario ({', '.join(SCENARIOS)}); default paper")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time [s] (default: the scenario's, 600 for paper)")
    if not campaign:
        p.add_argument("--seed", type=int, default=1, help="wind/wave seed, >= 0 (default 1)")
    p.add_argument("--skip", type=float, default=None,
                   help="initial transient left out of the metrics [s] (default 60, at most half the run)")
    p.add_argument("--plant", action="append", default=None, metavar="KEY=VALUE",
                   help="plant setting, repeatable: drivetrain=two-mass, tower_fa=on, platform=fixed, "
                        "rotor_effective_wind=on, or any numeric PlantParams field (docs/plant.md); "
                        "default: the scenario's")
    p.add_argument("--sensors", choices=("on", "off"), default=None,
                   help="sensor noise and quantisation between plant and controller (seeded from --seed); "
                        "default: the scenario's")
    _add_load_case_arguments(p, wind=not campaign)
    p.add_argument("--out", default=out, help=f"output folder (default {out})")
    p.add_argument("--no-plots", action="store_true", help="do not write PNGs")


def _add_load_case_arguments(p: argparse.ArgumentParser, wind: bool) -> None:
    """--wind-speed (``wind``), --turbulence, --hs, --tp: the load case over the scenario's."""
    if wind:
        p.add_argument("--wind-speed", type=float, default=None, metavar="M_S",
                       help="mean hub wind [m/s], 3..25 (Kaimal mean of a turbulent scenario, the value of "
                            "'constant'; the run starts from the trim at it); default: the scenario's, 18 for paper")
    p.add_argument("--turbulence", type=float, default=None, metavar="PERCENT",
                   help="turbulence intensity in percent, 1..50 (15 means 15 %%); default: the scenario's, "
                        "15 for paper")
    p.add_argument("--hs", type=float, default=None, metavar="M",
                   help="JONSWAP significant wave height [m]; default: the scenario's, 5.18 for paper")
    p.add_argument("--tp", type=float, default=None, metavar="S",
                   help="JONSWAP peak period [s], 3..25; default: the scenario's, 12 for paper")


def _case(args: argparse.Namespace, ts: float, substeps: int = 1) -> Any:
    """The run's Case from the shared options."""
    from sim_python.run import Case

    return Case(scenario=args.scenario, duration=args.duration, seed=getattr(args, "seed", 1), ts=ts,
                substeps=substeps,
                skip=args.skip, plant=tuple(args.plant or ()),
                sensors=None if args.sensors is None else args.sensors == "on",
                wind_speed=getattr(args, "wind_speed", None), turbulence=args.turbulence, hs=args.hs, tp=args.tp)


def _default_ts() -> float:
    """The run's controller sample time: the shipped FOWT controller's."""
    from codegen.controller import DEFAULT_FOWT_SPEC
    from codegen.spec import load, shipped_spec

    return load(shipped_spec(DEFAULT_FOWT_SPEC)).controller.sample_time


def _unique_names(specs: list[str]) -> list[str]:
    names: list[str] = []
    for s in specs:
        # a DISCON is named after its library (the ",infile=" part would make names unreadable)
        n = s if not s.startswith("discon:") else "discon:" + Path(s[7:].partition(",infile=")[0]).stem
        base, i = n, 2
        while n in names:
            n = f"{base}#{i}"
            i += 1
        names.append(n)
    return names


def _check_controllers(specs: list[str], discon_infile: str | None) -> None:
    from sim_python.registry import controller_names

    for c in specs:
        name = c.partition(":")[0]
        if name not in controller_names():
            raise UserError(f"--controller: unknown controller {name!r} (known: {', '.join(controller_names())})")
        if name == "discon":
            path, _, own_infile = c.partition(":")[2].partition(",infile=")
            if not path or not Path(path).is_file():
                raise UserError(f"--controller: DISCON library not found: {path!r}")
            infile = own_infile or discon_infile
            if not infile or not Path(infile).is_file():
                raise UserError(f"--discon-infile: parameter file needed for {c!r} "
                                f"(got {infile!r}; or use discon:PATH,infile=FILE)")


def _make(spec: str, ctx: Any) -> Any:
    from sim_python.registry import make_controller

    ctrl = make_controller(spec, ctx)
    lib = getattr(getattr(ctrl, "law", None), "library", None)
    if lib is not None:
        print(f"{spec}: generated C built in {lib.parent}", file=sys.stderr)
    return ctrl


def cmd_simulate(args: argparse.Namespace) -> int:
    from sim_python.controller import ControllerContext
    from sim_python.metrics import overspeed_lines
    from sim_python.run import CaseError, ControllerBuildError, ControllerRunError, run_case

    case = _case(args, args.ts if args.ts is not None else _default_ts(), args.substeps)
    try:
        case.check()
    except CaseError as e:
        raise UserError(str(e)) from None
    specs = args.controller or ["baseline", "rbfnn-hosmc"]
    _check_controllers(specs, args.discon_infile)
    out = writable_dir(args.out)
    ctx = ControllerContext(ts=case.ts, discon_infile=args.discon_infile, out_dir=str(out))
    makers: list[tuple[str, Callable[[], Any]]] = [
        (name, partial(_make, spec, ctx)) for spec, name in zip(specs, _unique_names(specs))]
    try:
        report = run_case(case, makers, progress=not args.no_progress)
    except ControllerBuildError as e:
        raise UserError(str(e)) from None
    except ControllerRunError as e:
        print(f"hosmc simulate: error: {e}", file=sys.stderr)
        return 1
    try:
        report.write(out, plots=not args.no_plots)
    except OSError as e:  # the folder was writable when checked: full disk, quota, removed
        raise UserError(f"--out {out}: cannot write {e.filename} ({e.strerror})") from None
    print(report.table(), end="")
    print(f"wrote {out}/metrics.json, timeseries.csv, table1.md, *.outb" + ("" if args.no_plots else " and PNGs")
          + f" (wall {report.wall_time_s:.1f} s)")
    over = overspeed_lines(report.metrics())
    for line in over:
        print(f"hosmc simulate: {line}", file=sys.stderr)
    return EXIT_OVERSPEED if over else 0


def cmd_sil(args: argparse.Namespace) -> int:
    from can_bridge import sil
    from can_bridge.bus import parse_spec
    from can_bridge.faults import format_fault_spec, parse_fault_spec
    from can_bridge.log import summarize
    from codegen.controller import DEFAULT_FOWT_SPEC, load_controller, shipped
    from sim_python.run import Report, progress_bar

    ts = (load_controller(args.spec) if args.spec else shipped(DEFAULT_FOWT_SPEC)).sample_time
    case = _case(args, ts)
    cfg = sil.SilConfig(case=case, bus=args.bus, ecu=args.ecu, fmt=args.format,
                        mode=sil.mode_of(args.realtime, args.fault), fault=args.fault, spec=args.spec)
    try:
        cfg.check()
    except sil.SilError as e:
        raise UserError(str(e)) from None
    out = writable_dir(args.out)
    cfg = dataclasses.replace(cfg, log_path=out / "can.blf")
    wall0 = time.perf_counter()
    try:
        res = sil.run(cfg, progress=progress_bar(f"sil {args.ecu}/{args.format} {cfg.mode}", case))
    except (OSError, TimeoutError, RuntimeError) as exc:  # bus down, ECU silent, build failed
        print(f"hosmc sil: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    c = res.controller
    info: dict[str, Any] = {
        "bus": args.bus, "interface": parse_spec(args.bus).interface, "ecu": args.ecu, "format": args.format,
        "mode": cfg.mode, "fault": format_fault_spec(parse_fault_spec(args.fault)), "latency": res.latency(),
        "commands": res.accounting, "command_modes": dict(c.cmds.modes), "commands_rejected": c.cmds.rejected,
        "max_abs_command_deg": c.cmds.max_abs_deg, "non_finite_commands": c.cmds.non_finite,
        "safe_state": res.safe_state(), "ecu_summary": res.ecu_summary, "log": "can.blf",
        "log_frames": dict(summarize(out / "can.blf")), "sil_wall_time_s": res.wall_time_s,
        "speed_x_realtime": case.total_duration / max(res.wall_time_s, 1e-9)}
    if args.reference:
        info["reference"] = sil.compare(res)
    report = Report(case, [res.result], extra={"sil": info})
    report.wall_time_s = time.perf_counter() - wall0
    report.write(out, title=f"SIL ({args.ecu} ECU, {args.format}, {cfg.mode}, bus {args.bus})",
                 plots=not args.no_plots)
    lat, acc = info["latency"]["sensor_to_command"], res.accounting
    ms = lambda v: "-" if v is None else f"{v:.3f} ms"  # noqa: E731
    print(report.table(), end="")
    print(f"sil: {args.ecu} ECU ({args.format}) on {args.bus}, {cfg.mode}: {case.total_duration:g} s simulated "
          f"in {res.wall_time_s:.1f} s ({info['speed_x_realtime']:.1f}x real time); latency p50 {ms(lat['p50_ms'])} "
          f"p99 {ms(lat['p99_ms'])} max {ms(lat['max_ms'])}; deadline misses {info['latency']['deadline_misses']}"
          f"{_miss_causes(info['latency'])}; "
          f"commands sent {acc['sent']} received {acc['received']} lost {acc['lost_injected']} "
          f"unaccounted {acc['unaccounted']}")
    if args.reference:
        print(f"sil: equals the in-process loop bit for bit: {info['reference']['equal']}")
    print(f"wrote {out}/metrics.json, can.blf, timeseries.csv, table1.md, *.outb" + ("" if args.no_plots else " and PNGs"))
    return 0


def _number_list(text: str, option: str, kind: Callable[[str], Any]) -> list[Any]:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{option}: {text!r} is not a comma-separated list of "
                        f"{'integers' if kind is int else 'numbers'}") from None
    if not values:
        raise UserError(f"{option}: give at least one value")
    return values


def cmd_sweep(args: argparse.Namespace) -> int:
    from sim_python import campaign
    from sim_python.controller import ControllerContext
    from sim_python.registry import make_controller
    from sim_python.run import CaseError
    from sim_python.runner import ProgressBar

    winds = _number_list(args.wind_speeds, "--wind-speeds", float)
    seeds = _number_list(args.seeds, "--seeds", int)
    if args.jobs is not None and args.jobs < 1:
        raise UserError(f"--jobs: must be >= 1 (got {args.jobs})")
    if args.scheduler is not None and args.engine != "dask":
        raise UserError("--scheduler: only with --engine dask")
    specs = args.controller or ["baseline", "rbfnn-hosmc"]
    _check_controllers(specs, args.discon_infile)
    base = _case(args, args.ts if args.ts is not None else _default_ts(), args.substeps)
    try:
        tasks = campaign.campaign_cases(base, winds, seeds, list(zip(_unique_names(specs), specs)),
                                        args.discon_infile, outb=args.outb)
    except CaseError as e:
        raise UserError(str(e)) from None
    out = writable_dir(args.out)
    # Build each controller once here: a spec or library that does not load is the user's
    # mistake (exit 2) before any case runs, and the generated C is compiled into the cache once.
    ctx = ControllerContext(ts=base.ts, discon_infile=args.discon_infile)
    for spec in specs:
        try:
            make_controller(spec, ctx).close()
        except Exception as exc:  # the message names the controller; the cause is the user's
            raise UserError(f"--controller {spec}: {exc}") from None
    jobs = args.jobs or min(os.cpu_count() or 1, len(tasks))
    try:
        engine = campaign.make_engine(args.engine, jobs, args.scheduler)
    except CaseError as e:
        raise UserError(str(e)) from None
    except OSError as e:  # no scheduler at that address
        raise UserError(f"--scheduler {args.scheduler}: cannot connect ({e})") from None
    where = getattr(engine, "address", None)
    print(f"sweep: {len(tasks)} cases ({len(winds)} wind speeds x {len(seeds)} seeds x {len(specs)} controllers, "
          f"{base.total_duration:g} s each) on {engine.name} with {engine.workers} workers"
          + (f" at {where}" if where else ""), file=sys.stderr)
    bar = None if args.no_progress else ProgressBar(f"sweep, {len(tasks)} cases")

    def failed(task: Any, error: str) -> None:
        print(f"sweep: case failed: {task.label()}: {error}", file=sys.stderr)

    try:
        res = campaign.run_campaign(tasks, engine, progress=bar, on_failure=failed)
    finally:
        engine.close()
    res.extra = {"scheduler": where, "jobs": jobs}
    res.write(out, plots=not args.no_plots)
    print((out / "campaign.md").read_text(), end="")
    n_bad = len(res.failed)
    print(f"sweep: {len(tasks) - n_bad} of {len(tasks)} cases ran, {n_bad} failed; wall {res.wall_time_s:.1f} s on "
          f"{engine.name} ({engine.workers} workers); wrote {out}/campaign.md, campaign.csv, campaign.json, "
          f"cases/" + ("" if args.no_plots else ", campaign_stats.png, tradeoff.png"))
    return 1 if n_bad else 0

def _miss_causes(latency: dict[str, Any]) -> str:
    """ " (host stall 5, late command 1, lost frame 0)" for a realtime run, else ""."""
    c = latency.get("miss_causes")
    if not c or not latency["deadline_misses"]:
        return ""
    return " (" + ", ".join(f"{k.replace('_', ' ')} {c[k]}" for k in ("host_stall", "late_command", "lost_frame")) + ")"


# ---------------------------------------------------------------- the parser

def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hosmc", description="RBFNN-HOSMC: derive, check, generate C, replay, simulate, SIL")
    p.add_argument("--version", action="version", version=f"hosmc {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    d = sub.add_parser("derive", help="Hong's HOSMC, psi_r, V0 and dV0/dsigma_r for order r, exact")
    d.add_argument("--order", type=int, required=True, help="relative degree r, 1..8")
    d.add_argument("--gains", help="l1,...,lr (substituted exactly)")
    d.add_argument("--format", choices=["text", "latex", "json"], default="text")
    d.set_defaults(func=cmd_derive)

    c = sub.add_parser("check", help="does the spec stabilise the undisturbed chain sigma_r' = u?")
    c.add_argument("--spec", required=True)
    c.add_argument("--duration", type=float, default=30.0, help="simulated time, s")
    c.add_argument("--states", type=int, default=10, help="initial states on the homogeneous unit sphere")
    c.set_defaults(func=cmd_check)

    g = sub.add_parser("generate", help="the spec's controller as C99 in f64, f32 and/or q")
    g.add_argument("--spec", required=True)
    g.add_argument("--format", choices=[*FORMATS, "all"], default="all")
    g.add_argument("--out", required=True, help="output folder")
    g.set_defaults(func=cmd_generate)

    r = sub.add_parser("replay", help="input records (hex raw bits) in, output + state records out")
    r.add_argument("--spec", required=True)
    r.add_argument("--format", choices=FORMATS, required=True)
    r.add_argument("--impl", choices=["c", "python"], default="python")
    r.add_argument("--describe", action="store_true", help="print the record fields as JSON")
    r.add_argument("--gen-dir", help="generated C to build (default: generate into a temp dir)")
    r.set_defaults(func=cmd_replay)

    dc = sub.add_parser("discon", help="the FOWT controller as a Bladed-style DISCON library")
    dc.add_argument("--spec", default=str(_shipped_path()), help="FOWT spec (default: the shipped one)")
    dc.add_argument("--src", help="an existing DISCON folder to build (e.g. generated_c/discon)")
    dc.add_argument("--out", required=True, help="output folder of the library")
    dc.set_defaults(func=cmd_discon)

    s = sub.add_parser("simulate", help="closed-loop runs of several controllers on one scenario, Table I, plots")
    _add_case_arguments(s, "out/simulate")
    s.add_argument("--controller", action="append", default=None, metavar="NAME[:SPEC]",
                   help="controller to run, repeatable: baseline, rbfnn-hosmc[:default|paper[,key=value...]], "
                        "rbfnn-hosmc-c:FMT, rbfnn-hosmc-ref:FMT, hosmc-design[:SET,key=value...], "
                        "discon:PATH[,infile=FILE], rosco (the rosco wheel's library and NREL-5MW DISCON.IN) "
                        "(default: baseline and rbfnn-hosmc)")
    s.add_argument("--discon-infile", default=None, metavar="FILE",
                   help="parameter file (accINFILE) for discon:PATH controllers")
    s.add_argument("--ts", type=float, default=None,
                   help="controller sample time [s] (default: the shipped FOWT controller's)")
    s.add_argument("--substeps", type=int, default=1, help="RK4 plant steps per controller step (default 1)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)

    si = sub.add_parser("sil", help="the FOWT closed loop with the controller as an ECU on a CAN bus")
    _add_case_arguments(si, "out/sil")
    si.add_argument("--bus", default="virtual", metavar="virtual|socketcan:CHANNEL",
                    help="bus: python-can virtual (in-process) or SocketCAN, e.g. socketcan:vcan0 (default virtual)")
    si.add_argument("--ecu", default="python", metavar="python|c",
                    help="the ECU: python (generated C via ctypes in a Python node) or c (the generated ECU "
                         "program, SocketCAN only); default python")
    si.add_argument("--format", default="q", metavar="q|f32|f64", help="numeric format (default q)")
    si.add_argument("--spec", default=None, help="FOWT spec (default: the shipped one)")
    si.add_argument("--realtime", action="store_true", help="pace on the wall clock at the controller rate "
                                                              "(default: lockstep)")
    si.add_argument("--fault", default="", metavar="SPEC",
                    help="fault injection, e.g. loss=0.05,seed=3 or silence=5s-20s (keys: loss delay dup reorder "
                         "bitflip silence silence_every babble babble_burst babble_id seed); without --realtime it runs on the "
                         "simulator's clock (virtual bus, python ECU)")
    si.add_argument("--reference", action="store_true",
                    help="also run the in-process loop with the same quantisation and report whether the SIL "
                         "trajectory equals it bit for bit")
    si.set_defaults(func=cmd_sil)

    w = sub.add_parser("sweep", help="a load-case campaign: every (wind speed, seed, controller) on a local "
                                     "process pool or on Dask; per-case metrics and the campaign table")
    w.add_argument("--wind-speeds", default="13,16,18,20,24", metavar="V1,V2,...",
                   help="mean wind speeds [m/s], 3..25 (default 13,16,18,20,24)")
    w.add_argument("--seeds", default="1", metavar="S1,S2,...", help="wind/wave seeds, >= 0 (default 1)")
    w.add_argument("--controller", action="append", default=None, metavar="NAME[:SPEC]",
                   help="controller, repeatable, as for simulate (default: baseline and rbfnn-hosmc)")
    w.add_argument("--discon-infile", default=None, metavar="FILE",
                   help="parameter file (accINFILE) for discon:PATH controllers")
    _add_case_arguments(w, "out/sweep", campaign=True)
    w.add_argument("--ts", type=float, default=None,
                   help="controller sample time [s] (default: the shipped FOWT controller's)")
    w.add_argument("--substeps", type=int, default=1, help="RK4 plant steps per controller step (default 1)")
    w.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: the CPU count, at most the number of cases); with "
                        "--engine dask and no --scheduler, the LocalCluster's workers")
    w.add_argument("--engine", choices=("local", "dask"), default="local",
                   help="local: a process pool on this machine (default); dask: a Dask cluster")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://host:8786 (default: a distributed.LocalCluster "
                        "with --jobs workers); the workers need this package installed")
    w.add_argument("--outb", action="store_true", help="also write each case's OpenFAST .outb")
    w.add_argument("--no-progress", action="store_true", help="no progress bar")
    w.set_defaults(func=cmd_sweep)
    return p


def _shipped_path() -> Path:
    from codegen.controller import DEFAULT_FOWT_SPEC
    from codegen.spec import shipped_spec

    return shipped_spec(DEFAULT_FOWT_SPEC)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (SpecError, UserError) as e:
        sys.stderr.write(f"hosmc {args.command}: error: {e}\n")
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
