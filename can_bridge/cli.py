"""``hosmc sil``: the FOWT closed loop with the controller as an ECU on a CAN bus.

The lead's CLI calls :func:`add_sil_arguments` on its ``sil`` sub-parser and :func:`run_sil`
with the parsed namespace. Writes to ``--out``: ``metrics.json`` (the shape of ``hosmc
simulate``'s, plus the bus, ECU, latency, fault and frame-accounting figures), ``can.blf`` (the
simulator's view of the bus: python-can's LogReader reads it, the DBC decodes it),
``table1.md``, ``timeseries.csv`` and plots. Bad arguments: one line on stderr naming the option,
exit 2, no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from can_bridge.bus import BusSpecError, parse_spec
from can_bridge.faults import FaultSpecError, format_fault_spec, parse_fault_spec

PROG = "hosmc sil"


class ArgError(Exception):
    """A bad command-line value; the message names the option."""


def add_sil_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sil`` options to ``parser``."""
    parser.add_argument("--bus", default="virtual", metavar="virtual|socketcan:CHANNEL",
                        help="bus: python-can virtual (in-process) or SocketCAN, e.g. "
                             "socketcan:vcan0 (default virtual)")
    parser.add_argument("--ecu", default="python", metavar="python|c",
                        help="the ECU: python (generated C via ctypes in a Python node) or c "
                             "(the generated ECU program, SocketCAN only); default python")
    parser.add_argument("--format", default="q", metavar="q|f32|f64",
                        help="numeric format of the generated controller (default q)")
    parser.add_argument("--realtime", action="store_true",
                        help="pace on the wall clock at the controller rate (default: lockstep)")
    parser.add_argument("--fault", default="", metavar="SPEC",
                        help="fault injection, e.g. loss=0.05,seed=3 or silence=5s-20s (keys: "
                             "loss delay dup reorder bitflip silence babble babble_burst "
                             "babble_id seed); without --realtime it runs on the simulator's "
                             "clock (virtual bus, python ECU)")
    parser.add_argument("--scenario", default="paper", help="input scenario (default paper)")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated time [s] (default: the scenario's, 600 for paper)")
    parser.add_argument("--seed", type=int, default=1, help="wind/wave seed (default 1)")
    parser.add_argument("--skip", type=float, default=60.0,
                        help="initial transient left out of the metrics [s] (default 60, at "
                             "most half the duration)")
    parser.add_argument("--reference", action="store_true",
                        help="also run the in-process loop with the same quantisation and "
                             "report whether the SIL trajectory equals it bit for bit")
    parser.add_argument("--out", default="out/sil", help="output folder (default out/sil)")
    parser.add_argument("--no-plots", action="store_true", help="do not write PNGs")


def _check(args: argparse.Namespace) -> tuple[str, float]:
    from sim_python.scenario import get_scenario

    from can_bridge.sil import ECUS

    try:
        sc = get_scenario(args.scenario)
    except ValueError as exc:
        raise ArgError(f"--scenario: {exc}") from None
    try:
        iface = parse_spec(args.bus).interface
    except BusSpecError as exc:
        raise ArgError(f"--bus: {exc}") from None
    if args.ecu not in ECUS:
        raise ArgError(f"--ecu: expected python or c, got {args.ecu!r}")
    if args.format not in ("q", "f32", "f64"):
        raise ArgError(f"--format: expected q, f32 or f64, got {args.format!r}")
    if args.ecu == "c" and iface != "socketcan":
        raise ArgError(f"--ecu c: the C ECU program speaks SocketCAN, it cannot join the "
                       f"in-process {iface!r} bus; use --bus socketcan:vcan0 or --ecu python")
    try:
        parse_fault_spec(args.fault)
    except FaultSpecError as exc:
        raise ArgError(f"--fault: {exc}") from None
    if args.fault and not args.realtime and (args.ecu == "c" or iface != "virtual"):
        raise ArgError("--fault: without --realtime faults run on the simulator's clock, which "
                       "needs --bus virtual --ecu python; add --realtime")
    duration = args.duration if args.duration is not None else sc.duration
    if not (math.isfinite(duration) and 0 < duration <= 86400):
        raise ArgError("--duration: must be a positive number of seconds (at most 86400)")
    if not 0 <= args.skip or not math.isfinite(args.skip):
        raise ArgError("--skip: must be >= 0")
    if args.seed < 0:
        raise ArgError("--seed: must be >= 0")
    return sc.name, duration


def run_sil(args: argparse.Namespace) -> int:
    """Run the ``sil`` command; returns the process exit code."""
    try:
        scenario, duration = _check(args)
    except ArgError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    from sim_python.cli import write_timeseries
    from sim_python.metrics import PAPER_TABLE1, compute_metrics, table1_markdown
    from sim_python.runner import ProgressBar

    from can_bridge import sil
    from can_bridge.log import summarize

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mode = "realtime" if args.realtime else ("simtime" if args.fault else "lockstep")
    cfg = sil.SilConfig(bus=args.bus, ecu=args.ecu, fmt=args.format, mode=mode,
                        fault=args.fault, scenario=scenario, duration=duration, seed=args.seed,
                        log_path=out / "can.blf")
    skip = min(args.skip, duration / 2)
    wall0 = time.perf_counter()
    bar = None if duration < 30 else ProgressBar(f"sil {args.ecu}/{args.format} {mode}")
    try:
        res = sil.run(cfg, progress=bar)
    except sil.SilError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, TimeoutError, RuntimeError) as exc:  # bus down, ECU silent, build failed
        print(f"{PROG}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    r = res.result
    metrics = {r.name: compute_metrics(r, skip)}
    m = metrics[r.name]
    m["wall_time_s"] = r.wall_time_s
    m["realtime_factor"] = r.realtime_factor
    m["finite"] = all(bool(np.all(np.isfinite(r[k]))) for k in r.channels)
    doc: dict[str, Any] = {
        "scenario": scenario, "seed": args.seed, "duration_s": duration,
        "metrics_window_start_s": skip, "controllers": metrics, "paper_table1": PAPER_TABLE1,
        "sim_time_s": duration, "wall_time_s": 0.0,
        "sil": {"bus": args.bus, "interface": parse_spec(args.bus).interface,
                "ecu": args.ecu, "format": args.format, "mode": mode,
                "fault": format_fault_spec(parse_fault_spec(args.fault)),
                "latency": res.latency(), "commands": res.accounting,
                "command_modes": dict(res.controller.cmds.modes),
                "commands_rejected": res.controller.cmds.rejected,
                "max_abs_command_deg": res.controller.cmds.max_abs_deg,
                "non_finite_commands": res.controller.cmds.non_finite,
                "safe_state": res.safe_state(), "ecu_summary": res.ecu_summary,
                "log": "can.blf", "log_frames": dict(summarize(out / "can.blf")),
                "sil_wall_time_s": res.wall_time_s,
                "speed_x_realtime": duration / max(res.wall_time_s, 1e-9)},
    }
    if args.reference:
        doc["sil"]["reference"] = _compare_reference(res, cfg)
    doc["wall_time_s"] = time.perf_counter() - wall0
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=True))
    table = table1_markdown(metrics)
    (out / "table1.md").write_text(
        f"# Table I, SIL ({args.ecu} ECU, {args.format}, {mode}, bus {args.bus}), scenario "
        f"{scenario}, seed {args.seed}, {duration:g} s, metrics from t >= {skip:g} s\n\n" + table)
    write_timeseries([r], out / "timeseries.csv")
    if not args.no_plots:
        from sim_python.plots import write_plots
        write_plots([r], out)
    lat = doc["sil"]["latency"]["sensor_to_command"]
    acc = res.accounting
    print(table, end="")
    print(f"sil: {args.ecu} ECU ({args.format}) on {args.bus}, {mode}: {duration:g} s simulated "
          f"in {res.wall_time_s:.1f} s ({doc['sil']['speed_x_realtime']:.1f}x real time); "
          f"latency p50 {_ms(lat['p50_ms'])} p99 {_ms(lat['p99_ms'])} max {_ms(lat['max_ms'])}; "
          f"deadline misses {doc['sil']['latency']['deadline_misses']}; commands sent "
          f"{acc['sent']} received {acc['received']} lost {acc['lost_injected']} "
          f"unaccounted {acc['unaccounted']}")
    if args.reference:
        print(f"sil: equals the in-process loop bit for bit: {doc['sil']['reference']['equal']}")
    print(f"wrote {out}/metrics.json, can.blf, timeseries.csv, table1.md"
          + ("" if args.no_plots else " and PNGs"))
    return 0


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f} ms"


def _compare_reference(res: Any, cfg: Any) -> dict[str, Any]:
    """Run the in-process loop with the same quantisation; which channels differ."""
    from sim_python.plant import Plant
    from sim_python.runner import simulate
    from sim_python.scenario import build_inputs, get_scenario, initial_state

    from can_bridge.sil import reference_controller

    sc = get_scenario(cfg.scenario)
    ts = res.result.ts
    plant = Plant()
    ref = simulate(reference_controller(cfg.fmt, ts),
                   build_inputs(sc, cfg.duration, ts / 2, cfg.seed), cfg.duration,
                   initial_state(sc, plant), plant=plant)
    differ = [k for k in ref.channels
              if not np.array_equal(ref.channels[k], res.result.channels[k])]
    return {"equal": not differ, "differing_channels": differ}


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry: ``python -m can_bridge.cli [options]``."""
    parser = argparse.ArgumentParser(prog=PROG)
    add_sil_arguments(parser)
    return run_sil(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
