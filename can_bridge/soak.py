"""The soak: hours of SIL condensed into two runs, each with its checks, written as a report.

    python -m can_bridge.soak realtime [--duration 600] [--bus socketcan:vcan0] [--ecu c] [--format q] --out DIR
    python -m can_bridge.soak faults   [--duration 3600] [--fault SPEC] [--format q] --out DIR

``make soak`` runs both (the real-time one inside user-mode Linux, as ``make sil-vcan``):

* **realtime**: the paper scenario over a real SocketCAN bus at the controller rate on the wall
  clock, the generated C ECU program: sensor-to-command latency p50/p99/max, tick jitter,
  every deadline miss with its cause (:func:`can_bridge.sil_controller.miss_causes`: host
  stall, late command, lost frame), every command accounted for.
* **faults**: the same loop on the simulator's clock (the Python ECU polled on sim time, the
  virtual bus) with every fault type at once (:data:`ALL_FAULTS`: loss, delay, duplicates,
  reordering, bit flips, a babbling node, and a silence that repeats): nothing unaccounted, no
  NaN command and a finite plant, and every time the data stops the ECU reaches SAFE within its
  documented bound (:meth:`can_bridge.ecu.WatchdogConfig.safe_bound_s`, from the last good
  sample), then returns to NORMAL when the data does. Any SAFE reached elsewhere is held to the
  same bound.

Each run writes ``DIR/<run>.json``; the report ``DIR/soak.md`` and ``DIR/soak.json`` are
rendered from every run found there. Exit status 0 when every check of the run passes, 1 when
one fails, 2 for a usage error (one line).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from can_bridge import sil
from can_bridge.codec import Mode
from can_bridge.ecu import CMD, WatchdogConfig
from can_bridge.sil_controller import MISS_CAUSES
from sim_python.run import Case

#: every fault type at once; the silence (15 s every 300 s) is longer than the longest way to
#: SAFE (timeout + hold + a 100 deg ramp at 8 deg/s, about 13.2 s), so each window must end in SAFE
ALL_FAULTS = ("loss=0.02,delay=0.03,dup=0.02,reorder=0.02,bitflip=0.02,babble=0.05,babble_burst=4,"
              "silence=100s-115s,silence_every=300s,seed=11")
RUNS = ("realtime", "faults")


def _check(checks: list[dict[str, Any]], name: str, ok: bool, detail: str) -> None:
    checks.append({"check": name, "ok": bool(ok), "detail": detail})


def _finite_plant(res: sil.SilOutcome) -> bool:
    return all(bool(np.all(np.isfinite(v))) for v in res.result.channels.values())


def realtime(duration: float, bus: str = "socketcan:vcan0", ecu: str = "c", fmt: str = "q",
             watchdog: WatchdogConfig | None = None) -> dict[str, Any]:
    """The real-time soak; its JSON document (``checks``: what must hold)."""
    cfg = sil.SilConfig(case=Case(duration=duration), bus=bus, ecu=ecu, fmt=fmt, mode="realtime",
                        watchdog=watchdog)
    res = sil.run(cfg)
    lat, acc, c = res.latency(), res.accounting, res.controller
    checks: list[dict[str, Any]] = []
    n = lat["samples"]
    _check(checks, "every command accounted for", acc["unaccounted"] == 0 and acc["sent"] == acc["received"],
           f"sent {acc['sent']}, received {acc['received']}, unaccounted {acc['unaccounted']}")
    _check(checks, "no NaN or out-of-range command", c.cmds.non_finite == 0 and c.cmds.out_of_range == 0,
           f"non-finite {c.cmds.non_finite}, out of range {c.cmds.out_of_range}")
    _check(checks, "plant finite", _finite_plant(res), "every logged channel finite")
    causes = lat["miss_causes"]
    _check(checks, "every miss has a cause", sum(causes[k] for k in MISS_CAUSES) == lat["deadline_misses"],
           ", ".join(f"{k} {causes[k]}" for k in MISS_CAUSES))
    return {"run": "realtime", "bus": bus, "ecu": ecu, "format": fmt, "duration_s": duration,
            # the machine's load (1, 5, 15 min) when it started: make soak reads it on the host,
            # since inside user-mode Linux /proc/loadavg is the guest's (None: not given)
            "host_load_at_start": os.environ.get("SOAK_HOST_LOAD"),
            "rate_hz": round(1.0 / cfg.case.ts), "deadline_ms": c.deadline * 1e3, "samples": n,
            "watchdog": dataclasses.asdict(cfg.wd), "latency": lat["sensor_to_command"], "tick_jitter": lat["tick_jitter"],
            "deadline_misses": lat["deadline_misses"], "miss_causes": {k: causes[k] for k in MISS_CAUSES},
            "misses": causes["misses"], "overruns": lat["overruns"], "commands": acc,
            "command_modes": dict(c.cmds.modes), "ecu_summary": res.ecu_summary,
            "wall_time_s": round(res.wall_time_s, 1), "checks": checks}


def _windows(res: sil.SilOutcome, wd: WatchdogConfig) -> list[dict[str, Any]]:
    """Per silence window: the ECU's last good sample, SAFE, the bound, the recovery."""
    assert res.injector is not None and res.ecu_transitions is not None
    tr = res.ecu_transitions
    total = res.config.case.total_duration
    longest = wd.safe_bound_s(CMD.to_deg(CMD.min_raw))  # the farthest held command from the safe one
    out = []
    for a, b in res.injector.silence_windows(total):
        ws, we = round(a * 1000), round(b * 1000)
        safe = next(((t, lg) for t, m, _, lg in tr if m is Mode.SAFE and ws <= t), None)
        row: dict[str, Any] = {"start_s": a, "end_s": b, "safe_at_s": None, "last_good_s": None,
                               "time_to_safe_s": None, "bound_s": None, "held_deg": None,
                               "recovered_after_s": None, "ok": False}
        if min(b, total) - a < longest:
            row["ok"] = None  # the data (or the run) came back before SAFE was due: not a test of it
            out.append(row)
            continue
        if safe is not None and safe[0] < we + 1000:  # SAFE within the window (+ delayed frames)
            t_safe, last_good = safe
            held = [c for t, m, c, _ in tr if m is Mode.HOLD and t <= t_safe]
            held_deg = CMD.to_deg(held[-1]) if held else 90.0
            bound = wd.safe_bound_s(held_deg)
            row.update(safe_at_s=t_safe / 1000, last_good_s=last_good / 1000,
                       time_to_safe_s=(t_safe - last_good) / 1000, bound_s=bound, held_deg=held_deg,
                       ok=(t_safe - last_good) / 1000 <= bound)
        back = next((t for t, m, _, _ in tr if m is Mode.NORMAL and t >= we), None)
        if back is not None:
            row["recovered_after_s"] = (back - we) / 1000
        elif b < total:
            row["ok"] = False  # the data came back, the ECU did not
        out.append(row)
    return out


def _every_safe(res: sil.SilOutcome, wd: WatchdogConfig) -> tuple[int, float, list[float]]:
    """Every entry into SAFE (from NORMAL, via HOLD/RAMP): (count, worst margin to its bound,
    the late ones [s])."""
    assert res.ecu_transitions is not None
    tr = res.ecu_transitions
    n, worst, late = 0, math.inf, []
    held = None
    for t, m, c, lg in tr:
        if m is Mode.HOLD:
            held = c
        elif m is Mode.NORMAL:
            held = None
        elif m is Mode.SAFE and held is not None:
            n += 1
            margin = wd.safe_bound_s(CMD.to_deg(held)) - (t - lg) / 1000
            worst = min(worst, margin)
            if margin < 0:
                late.append(t / 1000)
            held = None
    return n, worst, late


def faults(duration: float, spec: str = ALL_FAULTS, fmt: str = "q",
           watchdog: WatchdogConfig | None = None) -> dict[str, Any]:
    """The fault soak on the simulator's clock; its JSON document."""
    cfg = sil.SilConfig(case=Case(duration=duration), bus="virtual", ecu="python", fmt=fmt, mode="simtime",
                        fault=spec, watchdog=watchdog)
    res = sil.run(cfg)
    wd = cfg.wd
    acc, c = res.accounting, res.controller
    assert res.injector is not None
    windows = _windows(res, wd)
    n_safe, worst, late = _every_safe(res, wd)
    checks: list[dict[str, Any]] = []
    _check(checks, "every command accounted for", acc["unaccounted"] == 0,
           f"sent {acc['sent']} = received {acc['received']} + lost {acc['lost_injected']} - duplicated "
           f"{acc['duplicated_injected']} + held {acc['pending']}; unaccounted {acc['unaccounted']}")
    _check(checks, "no NaN or out-of-range command", c.cmds.non_finite == 0 and c.cmds.out_of_range == 0
           and c.cmds.max_abs_deg <= 95.0, f"non-finite {c.cmds.non_finite}, out of range {c.cmds.out_of_range}, "
           f"max abs command {c.cmds.max_abs_deg:.3f} deg")
    _check(checks, "plant finite", _finite_plant(res), "every logged channel finite")
    full = [w for w in windows if w["ok"] is not None]
    _check(checks, "SAFE within its bound every time the data stops", bool(full) and all(w["ok"] for w in full),
           f"{sum(bool(w['ok']) for w in full)} of {len(full)} silences long enough to reach SAFE"
           + (f" ({len(windows) - len(full)} shorter ones not counted)" if len(full) < len(windows) else ""))
    _check(checks, "every SAFE within its bound", not late,
           f"{n_safe} entries into SAFE, worst margin {worst:.3f} s" + (f", late at {late}" if late else ""))
    modes: dict[str, int] = {}
    for _, m, _, _ in res.ecu_transitions or []:
        modes[m.name] = modes.get(m.name, 0) + 1
    return {"run": "faults", "fault": spec, "format": fmt, "duration_s": duration, "samples": len(c.samples),
            "watchdog": dataclasses.asdict(wd), "commands": acc, "injected": dict(res.injector.counts),
            "rejected_by_simulator": c.cmds.rejected, "ecu_summary": res.ecu_summary,
            "ecu_mode_entries": modes, "command_modes": dict(c.cmds.modes), "silences": windows,
            "safe_entries": n_safe, "worst_safe_margin_s": None if n_safe == 0 else worst,
            "wall_time_s": round(res.wall_time_s, 1), "checks": checks}


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def markdown(docs: dict[str, dict[str, Any]]) -> str:
    """The report of the runs present."""
    lines = ["# Soak", ""]
    if "realtime" in docs:
        r = docs["realtime"]
        la, ji, mc = r["latency"], r["tick_jitter"], r["miss_causes"]
        lines += [f"## Real time: {r['ecu']} ECU ({r['format']}) on {r['bus']}, {r['duration_s']:g} s at "
                  f"{r['rate_hz']} Hz (wall {r['wall_time_s']} s"
                  + (f"; load average of the machine at the start {r['host_load_at_start']}"
                     if r.get("host_load_at_start") else "") + ")", "",
                  "| samples | latency p50 [ms] | p99 | max | tick jitter p99 [ms] | max | deadline "
                  f"({r['deadline_ms']:.1f} ms) misses | host stall | late command | lost frame |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
                  f"| {r['samples']} | {_ms(la['p50_ms'])} | {_ms(la['p99_ms'])} | {_ms(la['max_ms'])} | "
                  f"{_ms(ji['p99_ms'])} | {_ms(ji['max_ms'])} | {r['deadline_misses']} | {mc['host_stall']} | "
                  f"{mc['late_command']} | {mc['lost_frame']} |", "",
                  f"Commands: {r['commands']}; modes seen by the simulator: {r['command_modes']}; ECU: "
                  f"{r['ecu_summary']}.", ""]
        if r["misses"]:
            lines += ["First misses (sample: cause, sensors sent / command on the bus / command read, "
                      "ms after the tick): " +
                      "; ".join(f"{m['sample']}: {m['cause']} {m['send_late_ms']} / {m['command_on_bus_after_tick_ms']}"
                                f" / {m['command_read_after_tick_ms']}" for m in r["misses"][:10]), ""]
        lines += _checks(r)
    if "faults" in docs:
        f = docs["faults"]
        lines += [f"## Every fault at once, {f['duration_s']:g} s on the simulator's clock (wall "
                  f"{f['wall_time_s']} s)", "", f"Fault spec `{f['fault']}`; injected on the simulator's "
                  f"side: {f['injected']}; watchdog {f['watchdog']}.", "",
                  "| silence [s] | last good [s] | SAFE at [s] | to SAFE [s] | bound [s] | held [deg] | "
                  "NORMAL again after [s] | ok |", "|---|---:|---:|---:|---:|---:|---:|---|"]
        for w in f["silences"]:
            lines.append(f"| {w['start_s']:g}-{w['end_s']:g} | {_ms(w['last_good_s'])} | {_ms(w['safe_at_s'])} | "
                         f"{_ms(w['time_to_safe_s'])} | {_ms(w['bound_s'])} | {_ms(w['held_deg'])} | "
                         f"{_ms(w['recovered_after_s'])} | "
                         f"{'yes' if w['ok'] else ('too short' if w['ok'] is None else 'NO')} |")
        lines += ["", f"Commands: {f['commands']}; rejected by the simulator's E2E check: "
                  f"{f['rejected_by_simulator']}; ECU: {f['ecu_summary']}; ECU mode entries: "
                  f"{f['ecu_mode_entries']}.", ""]
        lines += _checks(f)
    return "\n".join(lines).rstrip() + "\n"


def _checks(doc: dict[str, Any]) -> list[str]:
    return ["| check | result | detail |", "|---|---|---|",
            *(f"| {c['check']} | {'pass' if c['ok'] else 'FAIL'} | {c['detail']} |" for c in doc["checks"]), ""]


def write_report(out: Path) -> dict[str, dict[str, Any]]:
    """soak.md and soak.json from every run's JSON in ``out``."""
    docs = {r: json.loads((out / f"{r}.json").read_text()) for r in RUNS if (out / f"{r}.json").exists()}
    (out / "soak.json").write_text(json.dumps(docs, indent=2) + "\n")
    (out / "soak.md").write_text(markdown(docs))
    return docs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m can_bridge.soak")
    p.add_argument("run", choices=RUNS)
    p.add_argument("--duration", type=float, default=None, help="seconds (realtime 600, faults 3600)")
    p.add_argument("--bus", default="socketcan:vcan0", help="realtime: the bus (default socketcan:vcan0)")
    p.add_argument("--ecu", default="c", choices=sil.ECUS, help="realtime: the ECU (default c)")
    p.add_argument("--format", default="q", choices=sil.FORMATS)
    p.add_argument("--fault", default=ALL_FAULTS, help="faults: the fault spec (default: every kind at once)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    duration = args.duration if args.duration is not None else (600.0 if args.run == "realtime" else 3600.0)
    out = Path(args.out)
    t0 = time.perf_counter()
    try:
        out.mkdir(parents=True, exist_ok=True)
        if args.run == "realtime":
            doc = realtime(duration, args.bus, args.ecu, args.format)
        else:
            doc = faults(duration, args.fault, args.format)
    except sil.SilError as exc:
        print(f"soak: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"soak: error: {exc}", file=sys.stderr)
        return 2 if not out.is_dir() else 1
    (out / f"{args.run}.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    write_report(out)
    failed = [c["check"] for c in doc["checks"] if not c["ok"]]
    print(markdown({args.run: doc}), end="")
    print(f"soak {args.run}: {len(doc['checks']) - len(failed)} of {len(doc['checks'])} checks pass "
          f"({time.perf_counter() - t0:.0f} s); report {out / 'soak.md'}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
