"""The simulator's side of the SIL: a sim_python Controller whose step goes over CAN.

:class:`SilController` sends SENSORS_A/B through a :class:`SilSimNode` and applies the
PITCH_CMD that comes back. Modes:

- ``lockstep``: wait (<= 2 s) for the PITCH_CMD with the sample's SEQ, then step the plant.
  Bit-identical to the in-process reference (:class:`can_bridge.signals.QuantizedController`).
  A Python ECU on the virtual bus is polled right after the send (on the simulator's clock)
  instead of answering from a thread: the same frames, without the thread hand-offs.
- ``realtime``: sample k is sent at t0 + k*ts on the wall clock (``time.sleep`` pacing, no busy
  wait); the matching command must be read within ``deadline`` of the tick, otherwise it is a
  deadline miss (its cause: :func:`miss_causes`) and the newest command received so far (or
  the last one) is applied.
- ``simtime``: the same paced protocol on the simulator's clock with the Python ECU polled after
  each send: deterministic and as fast as the CPU, for fault runs on the virtual bus.

Every received frame is accounted for (:class:`CommandLog`), with the sensor-to-command latency
and the tick jitter.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from can_bridge import codec
from can_bridge.codec import E2EStatus, Mode, Status
from can_bridge.log import CanLog
from can_bridge.nodes import LockstepTimeout, SimNode
from can_bridge.signals import sensor_values
from sim_python.controller import Command, Measurement

MODES = ("lockstep", "realtime", "simtime")
LOCKSTEP_TIMEOUT_S = 2.0


class SilSimNode(SimNode):
    """SimNode that counts received frames per message (for the command accounting)."""

    def __init__(self, bus: can.BusABC, timeout: float = LOCKSTEP_TIMEOUT_S,
                 log: CanLog | None = None) -> None:
        super().__init__(bus, timeout=timeout, log=log)
        self.rx_by_name: Counter[str] = Counter()

    def _recv(self, timeout: float) -> can.Message | None:
        # SimNode._recv, in line (once per frame)
        msg = self._recv_now() if timeout == 0 else self.bus.recv(timeout=timeout)
        if msg is not None:
            self.stats.rx += 1
            if self.log is not None:
                self.log.write(msg, is_rx=True)
            self.rx_by_name[codec.name_of(msg.arbitration_id) or "foreign"] += 1
        return msg


@dataclass
class CommandLog:
    """What the simulator saw of the commands (one entry per accepted PITCH_CMD)."""

    accepted: int = 0  #: E2E-good PITCH_CMD frames (CRC ok, not a repeat)
    rejected: dict[str, int] = field(default_factory=dict)  #: E2E verdict -> count
    max_abs_deg: float = 0.0
    non_finite: int = 0
    out_of_range: int = 0
    modes: Counter[str] = field(default_factory=Counter)


class SimClock:
    """The simulator's clock in seconds (``simtime`` mode), for the fault injectors."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class SilController:
    """sim_python Controller whose step goes over CAN (see the module doc for the modes)."""

    def __init__(self, node: SilSimNode, ts: float, mode: str = "lockstep",
                 ecu_poll: Callable[[int], None] | None = None, sim_clock: SimClock | None = None,
                 deadline: float | None = None, name: str = "sil") -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, not {mode!r}")
        if mode == "simtime" and (ecu_poll is None or sim_clock is None):
            raise ValueError("simtime needs the ECU's poll function and the simulator clock")
        self.node, self.ts, self.mode, self.name = node, ts, mode, name
        self.ecu_poll, self.sim_clock = ecu_poll, sim_clock
        self.deadline = 0.8 * ts if deadline is None else deadline
        self.k = 0
        self.t0 = 0.0
        self.applied: float | None = None
        self.applied_mode = Mode.INIT
        self.cmds = CommandLog()
        self._status: Status | None = None
        self._status_data: bytes | None = None  #: the newest good CTRL_STATUS, decoded when asked
        self.latency: list[float] = []  #: sensor frame sent -> matching PITCH_CMD received [s]
        self.jitter: list[float] = []  #: realtime: actual - scheduled send time [s]
        self.misses = 0  #: samples without their PITCH_CMD in time
        self.overruns = 0  #: realtime: ticks that started a whole period late
        self.samples: list[tuple[float, int, float, bool]] = []  #: (t, mode, pitch, matched)
        #: realtime: per sample (SEQ, tick, send) on the perf clock, and send on the bus clock
        self.sends: list[tuple[int, float, float, float]] = []
        #: realtime: per E2E-good PITCH_CMD taken (SEQ, read on the perf clock, bus timestamp)
        self.arrivals: list[tuple[int, float, float]] = []

    @property
    def last_status(self) -> Status | None:
        """The newest E2E-good CTRL_STATUS (decoded on the first look: most runs never look)."""
        if self._status is None and self._status_data is not None:
            self._status = codec.unpack_status(self._status_data)
        return self._status

    def _take(self, msg: can.Message) -> tuple[int, float, Mode] | None:
        """Account for one received frame; the command's (seq, pitch_cmd_deg, mode) if it is an
        E2E-good PITCH_CMD."""
        name = codec.name_of(msg.arbitration_id)
        if name not in (codec.PITCH_CMD, codec.CTRL_STATUS):
            return None
        data = bytes(msg.data)
        verdict = self.node.checker.check(name, data)
        self.node.stats.note(verdict.status)
        if verdict.status in (E2EStatus.CRC_ERROR, E2EStatus.ALIVE_REPEAT):
            if name == codec.PITCH_CMD:
                r = self.cmds.rejected
                r[verdict.status.value] = r.get(verdict.status.value, 0) + 1
            return None
        try:
            if name == codec.CTRL_STATUS:
                codec.unpack_values(name, data)  # unpack_status's checks, now (a bad frame is counted)
                self._status, self._status_data = None, data
                return None
            cmd = codec.unpack_command_fields(data)
        except codec.CodecError:
            self.node.stats.decode_errors += 1
            self.cmds.out_of_range += name == codec.PITCH_CMD
            return None
        c = self.cmds
        c.accepted += 1
        pitch = cmd[1]
        c.modes[cmd[2]._name_] += 1  # the name itself: Enum.name is a descriptor call
        if not math.isfinite(pitch):
            c.non_finite += 1
        else:
            c.max_abs_deg = max(c.max_abs_deg, abs(pitch))
        return cmd

    def _wait(self, seq: int, until: float, t_send: float, clock: Callable[[], float],
              block: bool) -> tuple[tuple[int, float, Mode] | None, bool]:
        """Take frames: (newest good command as (seq, pitch_cmd_deg, mode), whether the one for
        ``seq`` came).

        ``block``: wait until the PITCH_CMD for ``seq`` or ``until`` (later frames are taken
        next sample). Otherwise take everything already received, without waiting.
        """
        newest, matched = None, False
        # lockstep: each read waits the node's timeout, and the clock is read only after a frame
        # that is not the answer (a clock read is a system call in user-mode Linux, and a fixed
        # timeout is set on the socket once): the wait ends after `timeout` without a frame or
        # at the first frame after `until`
        fixed = block and self.mode == "lockstep"
        left = self.node.timeout if fixed else 0.0
        while True:
            if block and not fixed:
                left = until - clock()
            msg = self.node._recv(max(0.0, left))
            if msg is None:
                return newest, matched
            cmd = self._take(msg)
            if cmd is not None:
                if self.mode == "realtime":
                    self.arrivals.append((cmd[0], clock(), msg.timestamp))
                newest = cmd
                if cmd[0] == seq and not matched:
                    matched = True
                    if block:
                        self.latency.append(clock() - t_send)
                        return cmd, True
            if fixed and clock() >= until:
                return newest, matched

    def step(self, m: Measurement) -> Command:
        k, self.k = self.k, self.k + 1
        if self.applied is None:
            self.applied = codec.quantize_command(m.blade_pitch_deg)  # before any command: hold
        clock: Callable[[], float] = time.perf_counter
        if self.mode == "realtime":
            if k == 0:
                self.t0 = clock()
            target = self.t0 + k * self.ts
            now = clock()
            if now < target:
                time.sleep(target - now)
                now = clock()
            self.jitter.append(now - target)
            self.overruns += now - target >= self.ts
        elif self.mode == "simtime":
            assert self.sim_clock is not None
            self.sim_clock.t = m.t
        seq = self.node.seq
        t_send = clock()
        if self.mode == "realtime":
            self.sends.append((seq, target, t_send, time.time()))
        self.node.transmit_values(sensor_values(m))
        self.node.seq = (seq + 1) % codec.SEQ_MOD
        if self.mode == "lockstep" and self.ecu_poll is not None:
            # an in-process ECU on the virtual bus answers when polled: no thread wake-ups
            self.ecu_poll(round(m.t * 1000))
            cmd, matched = self._wait(seq, 0.0, t_send, clock, False)
            if not matched:
                raise LockstepTimeout(f"no PITCH_CMD for SEQ {seq} after the ECU was polled")
            self.latency.append(clock() - t_send)
        elif self.mode == "lockstep":
            cmd, matched = self._wait(seq, t_send + self.node.timeout, t_send, clock, True)
            if not matched:
                raise LockstepTimeout(f"no PITCH_CMD for SEQ {seq} within {self.node.timeout} s")
        elif self.mode == "simtime":
            assert self.ecu_poll is not None
            self.ecu_poll(round(m.t * 1000))
            # everything the ECU sent at this tick: the answer, then any HOLD/ramp command
            cmd, matched = self._wait(seq, 0.0, t_send, clock, False)
        else:
            cmd, matched = self._wait(seq, target + self.deadline, t_send, clock, True)
            # read after the deadline (the simulator itself was descheduled): a miss all the same
            matched = matched and t_send + self.latency[-1] <= target + self.deadline
        self.misses += not matched
        if cmd is not None:
            _, self.applied, self.applied_mode = cmd
        self.samples.append((m.t, int(self.applied_mode), self.applied, matched))
        return Command(pitch_deg=self.applied, diag={"ecu_mode": float(self.applied_mode)})

    def drain(self, seconds: float) -> None:
        """Take what is still on the bus (end of run), waiting up to ``seconds`` for stragglers."""
        end = time.perf_counter() + seconds
        while (msg := self.node._recv(max(0.0, end - time.perf_counter()))) is not None:
            self._take(msg)

    def close(self) -> None:
        pass


#: why a realtime sample had no command by its deadline (:func:`miss_causes`)
MISS_CAUSES = ("host_stall", "late_command", "lost_frame")


def miss_causes(ctrl: SilController) -> dict[str, Any]:
    """Classify every realtime deadline miss by its cause, from the times the run recorded.

    For a sample whose PITCH_CMD did not come within the deadline after its tick:

    * ``host_stall``: the simulator was late, not the ECU: it sent the sensors more than half
      the deadline after the tick (its sleep overran), or the command was on the bus before
      the deadline and the simulator read it only later (bus timestamps: the kernel's receive
      time on SocketCAN, the sender's on the virtual bus);
    * ``late_command``: sent in time, the command reached the bus after the deadline (the ECU
      process answered late);
    * ``lost_frame``: the command for that sample never arrived (or not E2E-good).

    Returns the counts, and per miss (sample, cause, how late the sensors went out, when the
    command was on the bus and when it was read, after the tick [ms]; None when it never
    came), the first 50.
    """
    first: dict[int, tuple[float, float]] = {}
    out: dict[str, Any] = {c: 0 for c in MISS_CAUSES}
    details: list[dict[str, Any]] = []
    # SEQ wraps at 4096: a command answers the latest sample sent with its SEQ before it came
    by_seq: dict[int, list[int]] = {}
    for k, (seq, _, _, _) in enumerate(ctrl.sends):
        by_seq.setdefault(seq, []).append(k)
    arrivals = sorted(ctrl.arrivals, key=lambda a: a[1])
    for seq, read, bus_ts in arrivals:
        ks = [k for k in by_seq.get(seq, []) if ctrl.sends[k][2] <= read]
        if ks and ks[-1] not in first:
            first[ks[-1]] = (read, bus_ts)
    for k, (_, tick, sent, sent_epoch) in enumerate(ctrl.sends):
        matched = k < len(ctrl.samples) and ctrl.samples[k][3]
        if matched:
            continue
        deadline = tick + ctrl.deadline
        got = first.get(k)
        on_bus = None if got is None else sent + (got[1] - sent_epoch)  # bus time on the perf clock
        if sent - tick > ctrl.deadline / 2:
            cause = "host_stall"
        elif on_bus is None:
            cause = "lost_frame"
        else:
            cause = "host_stall" if on_bus <= deadline else "late_command"
        out[cause] += 1
        if len(details) < 50:
            details.append({"sample": k, "cause": cause, "send_late_ms": round((sent - tick) * 1e3, 3),
                            "command_on_bus_after_tick_ms": None if on_bus is None else round((on_bus - tick) * 1e3, 3),
                            "command_read_after_tick_ms": None if got is None else round((got[0] - tick) * 1e3, 3)})
    out["misses"] = details
    return out


def stats_ms(values: list[float]) -> dict[str, float | int | None]:
    """n, p50, p99, max, mean, std of a list of seconds, in milliseconds."""
    if not values:
        return {"n": 0, "p50_ms": None, "p99_ms": None, "max_ms": None, "mean_ms": None,
                "std_ms": None}
    a = np.asarray(values) * 1e3
    return {"n": int(a.size), "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max()),
            "mean_ms": float(a.mean()), "std_ms": float(a.std())}
