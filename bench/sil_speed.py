"""SIL speed: the lockstep loop over CAN against the same loop in process, in one run.

Run: ``.venv/bin/python -m bench.sil_speed [--duration 60] [--repeat 3] [--vcan]``
(``make bench-sil``; with ``--vcan`` inside user-mode Linux or on a kernel with vcan0, ``make
bench-sil-vcan``). The peer is the in-process loop with the DBC's quantisation (what lockstep
must equal bit for bit); the SIL is the Python ECU node on python-can's virtual bus, lockstep,
with the CAN log off and on, and with ``--vcan`` the generated C ECU program over SocketCAN
``vcan0``. Prints the median simulated/wall ratio of each, its ratio to the peer, and the
simulated time per second of this process's CPU (the simulator's side only: over vcan the ECU
is another process). The goal is >= 50x real time on the virtual bus and >= 10x over vcan.
Machines here are shared: quote the medians and ratios, and the load average printed with them.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path

from can_bridge import sil
from sim_python.run import Case


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.sil_speed")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--format", default="q")
    ap.add_argument("--vcan", action="store_true", help="also the C ECU program over socketcan:vcan0")
    args = ap.parse_args(argv)
    cfg = sil.SilConfig(case=Case(duration=args.duration), fmt=args.format)
    sil.reference(dataclasses.replace(cfg, case=Case(duration=1.0)))  # build and compile outside the timings
    vcan = dataclasses.replace(cfg, bus="socketcan:vcan0", ecu="c")
    if args.vcan:
        vcan.check()
    rows: dict[str, list[tuple[float, float]]] = {"in-process (peer)": [], "SIL lockstep, virtual bus": [],
                                                  "SIL lockstep, virtual bus, CAN log": []}
    if args.vcan:
        rows["SIL lockstep, vcan0, C ECU"] = []
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            c0, t0 = time.process_time(), time.perf_counter()
            sil.reference(cfg)
            rows["in-process (peer)"].append((time.perf_counter() - t0, time.process_time() - c0))
            logged = dataclasses.replace(cfg, log_path=Path(tmp) / "can.blf")
            runs = [("SIL lockstep, virtual bus", cfg), ("SIL lockstep, virtual bus, CAN log", logged)]
            if args.vcan:
                runs.append(("SIL lockstep, vcan0, C ECU", vcan))
            for name, c in runs:
                c0 = time.process_time()
                out = sil.run(c)
                rows[name].append((out.wall_time_s, time.process_time() - c0))
    peer = statistics.median(args.duration / w for w, _ in rows["in-process (peer)"])
    print(f"{args.duration:g} s of the paper scenario, format {args.format}, median of {args.repeat}, "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print("| loop | x real time | vs in-process | sim s per CPU s |\n|---|---:|---:|---:|")
    for name, xs in rows.items():
        m = statistics.median(args.duration / w for w, _ in xs)
        cpu = statistics.median(args.duration / c for _, c in xs)
        print(f"| {name} | {m:.1f} | {m / peer:.3f} | {cpu:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
