"""Simulator node and controller node of the lockstep SIL. Buses are passed in, never created.

Lockstep cycle (one controller sample ``k``):

1. :class:`SimNode` sends SENSORS_A and SENSORS_B with ``SEQ = k mod 4096``;
2. :class:`ControllerNode` joins them, checks E2E, calls ``step(sensors)`` and answers with
   PITCH_CMD (``SEQ`` echoed) and CTRL_STATUS;
3. the simulator waits (timeout >= 1 s) for the PITCH_CMD with the matching ``SEQ`` and only then
   steps the plant with it.

The controller's ``step`` is any callable, so the generated C can be plugged in through ctypes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import can

from can_bridge import codec
from can_bridge.bus import FastVirtualBus
from can_bridge.codec import Command, E2EStatus, Fault, Mode, Sensors, Status
from can_bridge.log import CanLog

MIN_TIMEOUT = 1.0  # s: UML/CI latency is noisy; a lockstep wait shorter than this flakes


class LockstepTimeout(TimeoutError):
    """No matching PITCH_CMD arrived in time."""


@dataclass(frozen=True)
class StepOutput:
    """What a controller step returns: the command and its diagnostics."""

    pitch_cmd_deg: float
    flags: int = 0  #: controller flags (what it clamped); low 16 bits go on the bus
    w_norm: float = 0.0  #: adaptation norm |w|


StepFn = Callable[[Sensors], "StepOutput | float"]


class Plant(Protocol):
    """The simulator side of the loop (``sim_python`` adapts its plant to this)."""

    def sensors(self) -> Sensors:
        """Current measurements (``seq`` is ignored: the node numbers samples)."""
        ...

    def apply(self, command: Command) -> None:
        """Advance the plant by one controller sample with this command."""
        ...


@dataclass
class NodeStats:
    """Frame accounting of one node."""

    tx: int = 0
    rx: int = 0
    e2e: dict[str, int] = field(default_factory=dict)  # E2EStatus value -> count
    decode_errors: int = 0
    stale: int = 0  # commands whose SEQ did not match the one awaited
    foreign: int = 0  # frames outside the DBC

    def note(self, status: E2EStatus) -> None:
        key = status._value_  # the value itself: Enum.value is a descriptor call
        self.e2e[key] = self.e2e.get(key, 0) + 1


#: the CTRL_STATUS fault bit of each E2E verdict (OK: none), keyed by the verdict's value (a
#: str hashes in C, an Enum member in Python)
E2E_FAULT = {E2EStatus.OK.value: Fault.NONE, E2EStatus.CRC_ERROR.value: Fault.CRC,
             E2EStatus.ALIVE_REPEAT.value: Fault.ALIVE_REPEAT, E2EStatus.ALIVE_JUMP.value: Fault.ALIVE_JUMP}


class _Node:
    def __init__(self, bus: can.BusABC, log: CanLog | None) -> None:
        self.bus = bus
        self.log = log
        self.alive = codec.AliveCounters()
        self.checker = codec.E2EChecker()
        self.stats = NodeStats()
        #: FastVirtualBus.send_data: the same frame without the sender's Message (no log to write it to)
        self._send_data = bus.send_data if isinstance(bus, FastVirtualBus) and log is None else None
        #: a read that does not wait: FastVirtualBus.recv_nowait, else recv(timeout=0)
        self._recv_now: Callable[[], can.Message | None] = (
            bus.recv_nowait if isinstance(bus, FastVirtualBus) else lambda: bus.recv(timeout=0.0))

    def _send(self, name: str, data: bytes) -> None:
        if self._send_data is not None:
            self._send_data(codec.frame_id(name), data)
            self.stats.tx += 1
            return
        msg = codec.to_message(name, data)
        log = self.log
        if log is not None:
            msg.timestamp = time.time()  # the log's; the bus stamps its own frames
        self.bus.send(msg)
        self.stats.tx += 1
        if log is not None:
            log.write(msg, is_rx=False)

    def _recv(self, timeout: float) -> can.Message | None:
        msg = self._recv_now() if timeout == 0 else self.bus.recv(timeout=timeout)
        if msg is not None:
            self.stats.rx += 1
            if self.log is not None:
                self.log.write(msg, is_rx=True)
        return msg


class SimNode(_Node):
    """Sends sensor samples and waits for the matching command (the simulator's side)."""

    def __init__(self, bus: can.BusABC, timeout: float = 2.0, log: CanLog | None = None):
        if timeout < MIN_TIMEOUT:
            raise ValueError(f"timeout = {timeout} s: lockstep needs >= {MIN_TIMEOUT} s")
        super().__init__(bus, log)
        self.timeout = timeout
        self.seq = 0
        self.last_status: Status | None = None

    def send_sensors(self, s: Sensors) -> Sensors:
        """Number and send one sample; returns it as the ECU will decode it (quantised)."""
        return codec.unpack_sensors(*self.transmit_sensors(s))

    def transmit_sensors(self, s: Sensors) -> tuple[bytes, bytes]:
        """Number and send one sample; returns the two payloads sent."""
        return self.transmit_values([getattr(s, attr) for attr, _, _ in codec.SENSOR_SIGNALS])

    def transmit_values(self, values: list[float]) -> tuple[bytes, bytes]:
        """:meth:`transmit_sensors` of the sample with these fields, in :data:`codec.SENSOR_SIGNALS`
        order (no Sensors object made)."""
        a, b = codec.pack_sensor_values(self.seq, values, self.alive.next(codec.SENSORS_A))
        self.alive.next(codec.SENSORS_B)  # both counters advance together
        self._send(codec.SENSORS_A, a)
        self._send(codec.SENSORS_B, b)
        return a, b

    def wait_command(self, seq: int) -> Command:
        """The PITCH_CMD answering ``seq``; other frames are accounted for and skipped."""
        deadline = time.monotonic() + self.timeout
        while (left := deadline - time.monotonic()) > 0:
            msg = self._recv(left)
            if msg is None:
                break
            name = codec.name_of(msg.arbitration_id)
            if name not in (codec.PITCH_CMD, codec.CTRL_STATUS):
                self.stats.foreign += name is None
                continue
            data = bytes(msg.data)
            verdict = self.checker.check(name, data)
            self.stats.note(verdict.status)
            if verdict.status is E2EStatus.CRC_ERROR:
                continue
            try:
                if name == codec.CTRL_STATUS:
                    self.last_status = codec.unpack_status(data)
                    continue
                cmd = codec.unpack_command(data)
            except codec.CodecError:
                self.stats.decode_errors += 1
                continue
            if cmd.seq == seq:
                return cmd
            self.stats.stale += 1
        raise LockstepTimeout(f"no PITCH_CMD for SEQ {seq} within {self.timeout} s")

    def exchange(self, s: Sensors) -> tuple[Sensors, Command]:
        """One lockstep cycle: send, wait for the matching command; (sent sample, command)."""
        sent = self.send_sensors(s)
        cmd = self.wait_command(sent.seq)
        self.seq = (self.seq + 1) % codec.SEQ_MOD
        return sent, cmd

    def run(self, plant: Plant, steps: int) -> list[tuple[Sensors, Command]]:
        """Lockstep loop for ``steps`` samples; returns the (sensors, command) trajectory."""
        out = []
        for _ in range(steps):
            sent, cmd = self.exchange(plant.sensors())
            plant.apply(cmd)
            out.append((sent, cmd))
        return out

    def heartbeat(self, state: int = 1) -> None:
        """Send HEARTBEAT_SIM (state 1 = running)."""
        hb = codec.Heartbeat("SIM", state, int(time.monotonic() * 1000) % 2**32)
        self._send(codec.HEARTBEAT_SIM, codec.pack_heartbeat(hb, self.alive.next(codec.HEARTBEAT_SIM)))


class ControllerNode(_Node):
    """Answers each complete, E2E-good sensor sample with ``step(sensors)``.

    A sample whose frames fail E2E or decoding gets no PITCH_CMD, only a CTRL_STATUS in
    ``HOLD`` with the fault bits: the simulator then times out (lockstep) or, for the C ECU,
    the watchdog takes over.
    """

    def __init__(self, bus: can.BusABC, step: StepFn, log: CanLog | None = None,
                 heartbeat_period: float = 0.1) -> None:
        super().__init__(bus, log)
        self.step = step
        self.heartbeat_period = heartbeat_period
        self._a: dict[str, float | int] | None = None
        self._faults = Fault.NONE
        self._next_hb = 0.0
        self._t0 = time.monotonic()
        self.mode = Mode.INIT
        self.samples = 0

    def handle(self, msg: can.Message) -> bool:
        """Process one frame; True when a PITCH_CMD was sent."""
        name = codec.name_of(msg.arbitration_id)
        if name not in (codec.SENSORS_A, codec.SENSORS_B):
            self.stats.foreign += name is None
            return False
        data = bytes(msg.data)
        verdict = self.checker.check(name, data)
        self.stats.note(verdict.status)
        self._faults |= E2E_FAULT[verdict.status._value_]
        if verdict.status in (E2EStatus.CRC_ERROR, E2EStatus.ALIVE_REPEAT):
            self._a = None
            return self._status(Mode.HOLD) if name == codec.SENSORS_B else False
        try:
            values = codec.unpack(name, data)
        except codec.CodecError:
            self.stats.decode_errors += 1
            self._faults |= Fault.OUT_OF_RANGE
            self._a = None
            return self._status(Mode.HOLD) if name == codec.SENSORS_B else False
        if name == codec.SENSORS_A:
            self._a = values
            return False
        a, self._a = self._a, None
        if a is None or a["SEQ"] != values["SEQ"]:
            self.stats.stale += 1
            return self._status(Mode.HOLD)
        s = Sensors(int(values["SEQ"]), float(a["ROTOR_SPEED"]), float(values["PLATFORM_PITCH"]),
                    float(a["PLATFORM_PITCH_RATE"]), float(values["BLADE_PITCH"]))
        out = self.step(s)
        if not isinstance(out, StepOutput):
            out = StepOutput(float(out))
        self.mode = Mode.NORMAL
        # count before sending: the peer may read the counter as soon as the command arrives
        self.samples += 1
        self._send(codec.PITCH_CMD, codec.pack_command(
            Command(s.seq, out.pitch_cmd_deg, self.mode), self.alive.next(codec.PITCH_CMD)))
        self._status(self.mode, out)
        return True

    def _status(self, mode: Mode, out: StepOutput | None = None) -> bool:
        st = Status(mode, self._faults, (out.flags if out else 0) & 0xFFFF,
                    min(out.w_norm, 4095.999755859375) if out else 0.0)
        self._faults = Fault.NONE
        self._send(codec.CTRL_STATUS, codec.pack_status(st, self.alive.next(codec.CTRL_STATUS)))
        return False

    def heartbeat(self) -> None:
        """Send HEARTBEAT_ECU (state = current mode)."""
        hb = codec.Heartbeat("ECU", int(self.mode),
                             int((time.monotonic() - self._t0) * 1000) % 2**32)
        self._send(codec.HEARTBEAT_ECU, codec.pack_heartbeat(hb, self.alive.next(codec.HEARTBEAT_ECU)))

    def serve(self, stop: threading.Event, poll: float = 0.05) -> None:
        """Answer frames until ``stop`` is set (run it in a thread or process)."""
        while not stop.is_set():
            now = time.monotonic()
            if self.heartbeat_period > 0 and now >= self._next_hb:
                self.heartbeat()
                self._next_hb = now + self.heartbeat_period
            msg = self._recv(poll)
            if msg is not None:
                self.handle(msg)


def in_process(plant: Plant, step: StepFn, steps: int) -> list[tuple[Sensors, Command]]:
    """The same loop without a bus, with the same CAN quantisation: the lockstep reference."""
    out = []
    for k in range(steps):
        raw = plant.sensors()
        s = codec.quantize_sensors(Sensors(k % codec.SEQ_MOD, raw.rotor_speed_rpm,
                                           raw.platform_pitch_deg, raw.platform_pitch_rate_deg_s,
                                           raw.blade_pitch_deg))
        res = step(s)
        pitch = res.pitch_cmd_deg if isinstance(res, StepOutput) else float(res)
        cmd = codec.unpack_command(codec.pack_command(Command(s.seq, pitch, Mode.NORMAL), 0))
        plant.apply(cmd)
        out.append((s, cmd))
    return out
