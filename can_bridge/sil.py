"""Software-in-the-loop: the sim_python plant against an ECU over CAN, and its in-process twin.

Both loops are ``sim_python.runner.simulate`` with a different controller object, so the plant,
the inputs, the torque law and the logged channels are the same code:

* :class:`QuantizedController` (the reference): the generated controller in process, with the
  measurements and the command quantised exactly as the DBC does (sensors saturated to the DBC
  range, then round half up to 2^-k; command clamped to -5..95 deg, then Q.16).
* :class:`SilController`: sends SENSORS_A/B through a :class:`~can_bridge.nodes.SimNode` and
  applies the PITCH_CMD that comes back. Modes:

  - ``lockstep``: wait (<= 2 s) for the PITCH_CMD with the sample's SEQ, then step the plant.
    Bit-identical to the reference (tests assert equality of every logged channel).
  - ``realtime``: sample k is sent at t0 + k*ts on the wall clock (``time.sleep`` pacing, no
    busy wait); the matching command must arrive within ``deadline`` of the tick, otherwise it is
    a deadline miss and the newest command received so far (or the last one) is applied.
  - ``simtime``: the same paced protocol on the simulator's clock with the Python ECU polled
    after each send: deterministic and as fast as the CPU, for fault runs on the virtual bus.

Faults (``can_bridge.faults`` SPEC) go on the simulator's transmit path, and for the Python ECU
also on its transmit path (same spec with seed + 1, but without ``silence``: silence is the
simulator going quiet while the ECU keeps talking, so its hold/ramp/safe commands are seen), so
lost, duplicated, corrupted and late commands are exercised and counted too.
"""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np

from can_bridge import codec, prebuild
from can_bridge.bus import make_bus, parse_spec
from can_bridge.codec import Command as CanCommand
from can_bridge.codec import E2EStatus, Mode, Sensors, Status
from can_bridge.ecu import EcuNode, GeneratedStep, WatchdogConfig
from can_bridge.faults import FaultyBus, parse_fault_spec
from can_bridge.log import CanLog
from can_bridge.nodes import LockstepTimeout, SimNode
from sim_python.controllers import Command, Controller, Measurement
from sim_python.runner import SimResult

MODES = ("lockstep", "realtime", "simtime")
ECUS = ("python", "c")
LOCKSTEP_TIMEOUT_S = 2.0
#: the watchdog timeout given to an ECU in lockstep: the simulator is the clock there, and a
#: wall-clock timeout would only fire on host hiccups (GC, UML scheduling) and break equality
LOCKSTEP_WATCHDOG_MS = 600_000

_SIGNALS = (("rotor_speed_rpm", codec.SENSORS_A, "ROTOR_SPEED"),
            ("platform_pitch_deg", codec.SENSORS_B, "PLATFORM_PITCH"),
            ("platform_pitch_rate_deg_s", codec.SENSORS_A, "PLATFORM_PITCH_RATE"),
            ("blade_pitch_deg", codec.SENSORS_B, "BLADE_PITCH"))


# ---- the DBC quantisation, once ------------------------------------------------------------

def saturate(name: str, signal: str, value: float) -> float:
    """Clamp ``value`` to the DBC range of ``name.signal`` (a sensor saturates; NaN is an error)."""
    if math.isnan(value):
        raise codec.CodecError(f"{name}.{signal}: NaN")
    sig = codec.message(name).get_signal_by_name(signal)
    assert sig.minimum is not None and sig.maximum is not None
    return min(max(value, float(sig.minimum)), float(sig.maximum))


def sensors_of(m: Measurement, seq: int = 0) -> Sensors:
    """The sensor sample the simulator puts on the bus (saturated, not yet quantised)."""
    v = {attr: saturate(msg, sig, getattr(m, attr)) for attr, msg, sig in _SIGNALS}
    return Sensors(seq, v["rotor_speed_rpm"], v["platform_pitch_deg"],
                   v["platform_pitch_rate_deg_s"], v["blade_pitch_deg"])


def quantize_measurement(m: Measurement) -> Measurement:
    """``m`` as the ECU sees it after the bus."""
    s = codec.quantize_sensors(sensors_of(m))
    return dataclasses.replace(m, rotor_speed_rpm=s.rotor_speed_rpm,
                               platform_pitch_deg=s.platform_pitch_deg,
                               platform_pitch_rate_deg_s=s.platform_pitch_rate_dps,
                               blade_pitch_deg=s.blade_pitch_deg)


def quantize_command(deg: float) -> float:
    """A pitch command as PITCH_CMD carries it: clamped to -5..95 deg, Q.16 round half up."""
    v = saturate(codec.PITCH_CMD, "PITCH_CMD", deg)
    return codec.quantize(codec.PITCH_CMD, "PITCH_CMD", v) / (1 << 16)


class QuantizedController:
    """The in-process reference: ``inner`` behind the same quantisation as the CAN path."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.name = inner.name
        self.ts = inner.ts

    def step(self, m: Measurement) -> Command:
        c = self.inner.step(quantize_measurement(m))
        return Command(quantize_command(c.pitch_deg), c.gen_torque_nm, c.diag)

    def close(self) -> None:
        self.inner.close()


def reference_controller(fmt: str, ts: float = 0.01) -> QuantizedController:
    """The generated C (ctypes, sim_python's ``rbfnn-hosmc-c:<fmt>``) behind the quantisation."""
    from sim_python.controllers import ControllerContext, make_controller

    return QuantizedController(make_controller(f"rbfnn-hosmc-c:{fmt}", ControllerContext(ts=ts)))


# ---- the simulator's side of the bus -------------------------------------------------------

class SilSimNode(SimNode):
    """SimNode that counts received frames per message (for the command accounting)."""

    def __init__(self, bus: can.BusABC, timeout: float = LOCKSTEP_TIMEOUT_S,
                 log: CanLog | None = None) -> None:
        super().__init__(bus, timeout=timeout, log=log)
        self.rx_by_name: Counter[str] = Counter()

    def _recv(self, timeout: float) -> can.Message | None:
        msg = super()._recv(timeout)
        if msg is not None:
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
        self.last_status: Status | None = None
        self.latency: list[float] = []  #: sensor frame sent -> matching PITCH_CMD received [s]
        self.jitter: list[float] = []  #: realtime: actual - scheduled send time [s]
        self.misses = 0  #: samples without their PITCH_CMD in time
        self.overruns = 0  #: realtime: ticks that started a whole period late
        self.samples: list[tuple[float, int, float, bool]] = []  #: (t, mode, pitch, matched)

    def _take(self, msg: can.Message) -> CanCommand | None:
        """Account for one received frame; the command if it is an E2E-good PITCH_CMD."""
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
                self.last_status = codec.unpack_status(data)
                return None
            cmd = codec.unpack_command(data)
        except codec.CodecError:
            self.node.stats.decode_errors += 1
            self.cmds.out_of_range += name == codec.PITCH_CMD
            return None
        c = self.cmds
        c.accepted += 1
        c.modes[cmd.mode.name] += 1
        if not math.isfinite(cmd.pitch_cmd_deg):
            c.non_finite += 1
        else:
            c.max_abs_deg = max(c.max_abs_deg, abs(cmd.pitch_cmd_deg))
        return cmd

    def _wait(self, seq: int, until: float, t_send: float, clock: Callable[[], float],
              block: bool) -> tuple[CanCommand | None, bool]:
        """Take frames: (newest good command, whether the one for ``seq`` came).

        ``block``: wait until the PITCH_CMD for ``seq`` or ``until`` (later frames are taken
        next sample). Otherwise take everything already received, without waiting.
        """
        newest, matched = None, False
        while True:
            left = until - clock() if block else 0.0
            msg = self.node._recv(max(0.0, left))
            if msg is None:
                return newest, matched
            cmd = self._take(msg)
            if cmd is None:
                continue
            newest = cmd
            if cmd.seq == seq and not matched:
                matched = True
                if block:
                    self.latency.append(clock() - t_send)
                    return cmd, True

    def step(self, m: Measurement) -> Command:
        k, self.k = self.k, self.k + 1
        if self.applied is None:
            self.applied = quantize_command(m.blade_pitch_deg)  # before any command: hold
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
        self.node.send_sensors(sensors_of(m))
        self.node.seq = (seq + 1) % codec.SEQ_MOD
        if self.mode == "lockstep":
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
        self.misses += not matched
        if cmd is not None:
            self.applied, self.applied_mode = cmd.pitch_cmd_deg, cmd.mode
        self.samples.append((m.t, int(self.applied_mode), self.applied, matched))
        return Command(pitch_deg=self.applied, diag={"ecu_mode": float(self.applied_mode)})

    def drain(self, seconds: float) -> None:
        """Take what is still on the bus (end of run), waiting up to ``seconds`` for stragglers."""
        end = time.perf_counter() + seconds
        while (msg := self.node._recv(max(0.0, end - time.perf_counter()))) is not None:
            self._take(msg)

    def close(self) -> None:
        pass


# ---- statistics ---------------------------------------------------------------------------

def stats_ms(values: list[float]) -> dict[str, float | int | None]:
    """n, p50, p99, max, mean, std of a list of seconds, in milliseconds."""
    if not values:
        return {"n": 0, "p50_ms": None, "p99_ms": None, "max_ms": None, "mean_ms": None,
                "std_ms": None}
    a = np.asarray(values) * 1e3
    return {"n": int(a.size), "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max()),
            "mean_ms": float(a.mean()), "std_ms": float(a.std())}


# ---- one run ------------------------------------------------------------------------------

class SilError(RuntimeError):
    """A SIL run that cannot start (bad combination, ECU program failing)."""


@dataclass(frozen=True)
class SilConfig:
    """One SIL run."""

    bus: str = "virtual"
    ecu: str = "python"
    fmt: str = "q"
    mode: str = "lockstep"
    fault: str = ""
    scenario: str = "paper"
    duration: float = 30.0
    seed: int = 1
    watchdog: WatchdogConfig = WatchdogConfig()
    log_path: Path | None = None
    deadline: float | None = None  #: realtime deadline after the tick [s] (default 0.8 ts)

    def check(self) -> None:
        """Raise SilError (message names the option) for combinations that cannot run."""
        if self.ecu not in ECUS:
            raise SilError(f"--ecu: expected one of {', '.join(ECUS)}, got {self.ecu!r}")
        if self.mode not in MODES:
            raise SilError(f"mode: expected one of {', '.join(MODES)}, got {self.mode!r}")
        iface = parse_spec(self.bus).interface
        if self.ecu == "c" and iface != "socketcan":
            raise SilError(f"--ecu c: the C ECU program speaks SocketCAN; use --bus "
                           f"socketcan:CHANNEL (not {self.bus!r}), or --ecu python")
        if self.ecu == "c" and self.mode == "simtime":
            raise SilError("--fault with --ecu c needs --realtime: the C ECU's watchdog runs "
                           "on the wall clock")
        if self.mode == "simtime" and iface != "virtual":
            raise SilError("simtime (faults without --realtime) needs --bus virtual")
        parse_fault_spec(self.fault)


@dataclass
class SilOutcome:
    """Result of one SIL run."""

    config: SilConfig
    result: SimResult
    controller: SilController
    accounting: dict[str, int]
    ecu_summary: dict[str, int]
    fault_onset_s: float | None
    fault_end_s: float | None
    wall_time_s: float

    def latency(self) -> dict[str, Any]:
        c = self.controller
        return {"sensor_to_command": stats_ms(c.latency), "tick_jitter": stats_ms(c.jitter),
                "deadline_misses": c.misses, "overruns": c.overruns,
                "samples": len(c.samples)}

    def safe_state(self) -> dict[str, float | None]:
        """Time from the first lost sensor sample to SAFE, and from data back to NORMAL."""
        out: dict[str, float | None] = {"time_to_safe_s": None, "time_to_recover_s": None,
                                        "held_deg": None, "safe_bound_s": None}
        if self.fault_onset_s is None:
            return out
        t0 = self.fault_onset_s
        prior = [p for t, mo, p, _ in self.controller.samples if t < t0 and mo == Mode.NORMAL]
        if prior:
            out["held_deg"] = prior[-1]
            # counted from the last good sample, one period before the first lost one
            out["safe_bound_s"] = self.config.watchdog.safe_bound_s(prior[-1])
        ts = self.result.ts
        safe = [t for t, mo, _, _ in self.controller.samples if t >= t0 and mo == Mode.SAFE]
        if safe:
            out["time_to_safe_s"] = safe[0] - (t0 - ts)
        if self.fault_end_s is not None:
            back = [t for t, mo, _, _ in self.controller.samples
                    if t > self.fault_end_s and mo == Mode.NORMAL]
            if back:
                out["time_to_recover_s"] = back[0] - self.fault_end_s
        return out


def _virtual_channel() -> str:
    return f"virtual:sil-{uuid.uuid4().hex[:12]}"  # virtual channels are process-global


_SUMMARY = re.compile(r"ecu: rx=(\d+) tx=(\d+) samples=(\d+) bad=(\d+) mode=(\d+) cmds=(\d+)")


def start_c_ecu(channel: str, fmt: str, watchdog: WatchdogConfig) -> subprocess.Popen[str]:
    """Start the generated C ECU program on ``channel``; returns once it printed ``ready``."""
    exe = prebuild.ensure_built()[f"ecu_fowt_{fmt}"]
    proc = subprocess.Popen([str(exe), "-i", channel, *watchdog.args()], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    if line != "ready":
        rest = proc.communicate(timeout=5)[0]
        raise SilError(f"C ECU did not start: {line} {rest}".strip())
    return proc


def stop_c_ecu(proc: subprocess.Popen[str]) -> dict[str, int]:
    """SIGTERM the C ECU and parse its summary line (rx, tx, samples, bad, mode, cmds)."""
    proc.terminate()
    out = proc.communicate(timeout=10)[0]
    m = _SUMMARY.search(out)
    if proc.returncode != 0 or m is None:
        raise SilError(f"C ECU exited with {proc.returncode}: {out.strip()}")
    keys = ("rx", "tx", "samples", "bad", "mode", "cmds")
    return dict(zip(keys, map(int, m.groups())))


def run(cfg: SilConfig, progress: Callable[[float], None] | None = None) -> SilOutcome:
    """Run one SIL configuration end to end (plant, bus, ECU, faults, log)."""
    from sim_python.plant import Plant
    from sim_python.runner import simulate
    from sim_python.scenario import build_inputs, get_scenario, initial_state

    cfg.check()
    wall0 = time.perf_counter()
    sc = get_scenario(cfg.scenario)
    ts = cfg.watchdog.period_ms / 1000.0
    inputs = build_inputs(sc, cfg.duration, ts / 2.0, cfg.seed)
    plant = Plant()
    x0 = initial_state(sc, plant)
    spec = parse_spec(cfg.bus)
    bus_spec = _virtual_channel() if spec.interface == "virtual" else cfg.bus
    fault = parse_fault_spec(cfg.fault)
    sim_clock = SimClock() if cfg.mode == "simtime" else None
    clock: Callable[[], float] = sim_clock or time.monotonic
    wd = cfg.watchdog
    if cfg.mode == "lockstep":
        wd = dataclasses.replace(wd, timeout_ms=LOCKSTEP_WATCHDOG_MS)
    log = CanLog(cfg.log_path) if cfg.log_path is not None else None
    closers: list[Callable[[], None]] = []
    try:
        raw_sim = make_bus(bus_spec)
        closers.append(raw_sim.shutdown)
        sim_bus: can.BusABC = FaultyBus(raw_sim, fault, clock) if fault.active else raw_sim
        if sim_bus is not raw_sim:
            closers.append(sim_bus.shutdown)
        node = SilSimNode(sim_bus, log=log)
        ecu: EcuNode | None = None
        ecu_bus: can.BusABC | None = None
        proc = None
        stop = threading.Event()
        thread = None
        if cfg.ecu == "python":
            ids = [codec.message(n).frame_id for n in (codec.SENSORS_A, codec.SENSORS_B)]
            # Kernel filters only: python-can's software filter makes recv(0) return None
            # after a filtered frame although more wait, which would starve EcuNode.poll.
            kw: dict[str, Any] = ({"can_filters": [{"can_id": i, "can_mask": 0x7FF,
                                                    "extended": False} for i in ids]}
                                  if spec.interface == "socketcan" else {})
            raw_ecu = make_bus(bus_spec, **kw)
            closers.append(raw_ecu.shutdown)
            cmd_fault = dataclasses.replace(fault, seed=fault.seed + 1, silence=None)
            ecu_bus = FaultyBus(raw_ecu, cmd_fault, clock) if cmd_fault.active else raw_ecu
            if ecu_bus is not raw_ecu:
                closers.append(ecu_bus.shutdown)
            ecu = EcuNode(ecu_bus, GeneratedStep(cfg.fmt), wd)
            if cfg.mode != "simtime":
                thread = threading.Thread(target=ecu.serve, args=(stop, 0.01), daemon=True)
                thread.start()
        else:
            proc = start_c_ecu(spec.channel, cfg.fmt, wd)
        ctrl = SilController(node, ts, cfg.mode, ecu.poll if ecu and cfg.mode == "simtime"
                             else None, sim_clock, cfg.deadline,
                             name=f"sil-{cfg.ecu}-{cfg.fmt}")
        try:
            result = simulate(ctrl, inputs, cfg.duration, x0, plant=plant, progress=progress)
        finally:
            if thread is not None:
                stop.set()
                thread.join(timeout=5)
            summary = stop_c_ecu(proc) if proc is not None else {}
        if ecu is not None:
            summary = {"rx": ecu.stats.rx, "tx": ecu.stats.tx, "samples": ecu.samples,
                       "bad": ecu.bad, "mode": int(ecu.mode), "cmds": ecu.cmd_tx}
        if sim_clock is not None:
            sim_clock.t = cfg.duration + fault.delay + 1.0  # release what is delayed, then take
            if isinstance(ecu_bus, FaultyBus):
                ecu_bus.flush_due()
        ctrl.drain(0.0 if cfg.mode == "simtime" else 0.3)
        accounting = _account(summary["cmds"], node, ecu_bus)
        onset, end = _fault_window(sim_bus, ts)
    finally:
        if log is not None:
            log.stop()
        for close in reversed(closers):
            close()
    return SilOutcome(cfg, result, ctrl, accounting, summary, onset, end,
                      time.perf_counter() - wall0)


def _account(sent: int, node: SilSimNode, ecu_bus: can.BusABC | None) -> dict[str, int]:
    """Every PITCH_CMD the ECU sent: received by the simulator, dropped, or still held."""
    pid = codec.message(codec.PITCH_CMD).frame_id
    dropped = dup = pending = 0
    if isinstance(ecu_bus, FaultyBus):
        inj = ecu_bus.injector
        dropped = inj.count("lost", pid) + inj.count("silenced", pid)
        dup = inj.count("duplicated", pid)
        pending = sum(1 for f in inj.pending_frames() if f.arbitration_id == pid)
    received = node.rx_by_name[codec.PITCH_CMD]
    return {"sent": sent, "received": received, "lost_injected": dropped,
            "duplicated_injected": dup, "pending": pending,
            "unaccounted": sent - dropped + dup - pending - received}


def _fault_window(sim_bus: can.BusABC, ts: float) -> tuple[float | None, float | None]:
    """Sim times of the first and last sensor sample that lost a frame (2 frames per sample)."""
    if not isinstance(sim_bus, FaultyBus):
        return None, None
    ids = {codec.message(n).frame_id for n in (codec.SENSORS_A, codec.SENSORS_B)}
    idx = [e.index for e in sim_bus.injector.events
           if e.kind in ("lost", "silenced") and e.arbitration_id in ids]
    if not idx:
        return None, None
    return (min(idx) // 2) * ts, (max(idx) // 2) * ts
