"""The generated C ECU program as a child process on a SocketCAN channel."""

from __future__ import annotations

import os
import re
import subprocess

from can_bridge import prebuild
from can_bridge.ecu import WatchdogConfig


class EcuProcessError(RuntimeError):
    """The ECU program did not start or did not end cleanly (its output in the message)."""


_SUMMARY = re.compile(r"ecu: rx=(\d+) tx=(\d+) samples=(\d+) bad=(\d+) mode=(\d+) cmds=(\d+)")


def start_c_ecu(channel: str, fmt: str, watchdog: WatchdogConfig,
                batch: bool = False) -> subprocess.Popen[str]:
    """Start the generated C ECU program on ``channel``; returns once it printed ``ready``.

    ``batch``: schedule it SCHED_BATCH (lockstep): a frame that wakes it then does not preempt
    the sender, so the simulator puts both sensor frames on the bus before the ECU runs, and
    each sample costs two context switches instead of four. The frames and their order are
    the same; only when the ECU gets the CPU changes. Not for real time: there the ECU must
    preempt on wake-up to answer within its deadline.
    """
    exe = prebuild.ensure_built()[f"ecu_fowt_{fmt}"]
    proc = subprocess.Popen([str(exe), "-i", channel, *watchdog.args()], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    if batch and hasattr(os, "SCHED_BATCH"):
        try:
            os.sched_setscheduler(proc.pid, os.SCHED_BATCH, os.sched_param(0))
        except OSError:
            pass  # a policy the kernel refuses: the default policy, slower, the same frames
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    if line != "ready":
        rest = proc.communicate(timeout=5)[0]
        raise EcuProcessError(f"C ECU did not start: {line} {rest}".strip())
    return proc


def stop_c_ecu(proc: subprocess.Popen[str]) -> dict[str, int]:
    """SIGTERM the C ECU and parse its summary line (rx, tx, samples, bad, mode, cmds)."""
    proc.terminate()
    out = proc.communicate(timeout=10)[0]
    m = _SUMMARY.search(out)
    if proc.returncode != 0 or m is None:
        raise EcuProcessError(f"C ECU exited with {proc.returncode}: {out.strip()}")
    keys = ("rx", "tx", "samples", "bad", "mode", "cmds")
    return dict(zip(keys, map(int, m.groups())))
