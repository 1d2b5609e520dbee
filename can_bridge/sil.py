"""Software-in-the-loop: the sim_python plant against an ECU over CAN; one run and its accounting.

The loop is the run facade's (:mod:`sim_python.run`) with a :class:`SilController` in place of
the controller, so the plant, the inputs, the torque law and the logged channels are the same
code as ``hosmc simulate``. :class:`SilConfig` holds every option of a run and checks their
rules once; :func:`run` builds the buses (python-can, injected into the nodes), starts the ECU
(the Python node in a thread, or the generated C program as a process), runs the loop and
accounts for every command frame. :func:`reference` is the in-process loop with the same
quantisation that a lockstep run must equal bit for bit.

Faults (``can_bridge.faults`` SPEC) go on the simulator's transmit path, and for the Python ECU
also on its transmit path (same spec with seed + 1, but without ``silence``: silence is the
simulator going quiet while the ECU keeps talking, so its hold/ramp/safe commands are seen), so
lost, duplicated, corrupted and late commands are exercised and counted too.
"""

from __future__ import annotations

import dataclasses
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from can_bridge import codec
from can_bridge.bus import BusSpecError, make_bus, parse_spec
from can_bridge.codec import Mode
from can_bridge.ecu import EcuNode, GeneratedStep, WatchdogConfig
from can_bridge.ecu_process import start_c_ecu, stop_c_ecu
from can_bridge.faults import FaultInjector, FaultSpecError, FaultyBus, parse_fault_spec
from can_bridge.log import CanLog
from can_bridge.signals import QuantizedController
from can_bridge.sil_controller import MODES, SilController, SilSimNode, SimClock, miss_causes, stats_ms
from codegen.controller import DEFAULT_FOWT_SPEC, Controller, shipped
from sim_python.generated import GeneratedController
from sim_python.run import Case, CaseError
from sim_python.runner import SimResult

ECUS = ("python", "c")
FORMATS = ("f64", "f32", "q")
#: the watchdog timeout given to an ECU in lockstep: the simulator is the clock there, and a
#: wall-clock timeout would only fire on host hiccups (GC, UML scheduling) and break equality
LOCKSTEP_WATCHDOG_MS = 600_000


class SilError(RuntimeError):
    """A SIL run that cannot start (bad combination, ECU program failing)."""


def mode_of(realtime: bool, fault: str) -> str:
    """lockstep by default; realtime on request; faults without realtime run on sim time."""
    return "realtime" if realtime else ("simtime" if fault else "lockstep")


@dataclass(frozen=True)
class SilConfig:
    """One SIL run: every option, and its rules checked once (:meth:`check`)."""

    case: Case = Case(duration=30.0)
    bus: str = "virtual"
    ecu: str = "python"
    fmt: str = "q"
    mode: str = "lockstep"
    fault: str = ""
    watchdog: WatchdogConfig | None = None  #: None: the defaults at the controller's sample time
    log_path: Path | None = None
    deadline: float | None = None  #: realtime deadline after the tick [s] (default 0.8 ts)
    spec: str | None = None  #: FOWT spec file (None: the shipped one)

    @property
    def controller(self) -> Controller:
        from codegen.controller import load_controller

        return load_controller(self.spec) if self.spec else shipped(DEFAULT_FOWT_SPEC)

    @property
    def wd(self) -> WatchdogConfig:
        return self.watchdog or WatchdogConfig.for_sample_time(self.controller.sample_time)

    def check(self) -> None:
        """Raise SilError (message names the option) for the first rule the run breaks."""
        if self.ecu not in ECUS:
            raise SilError(f"--ecu: expected one of {', '.join(ECUS)}, got {self.ecu!r}")
        if self.fmt not in FORMATS:
            raise SilError(f"--format: expected one of {', '.join(FORMATS)}, got {self.fmt!r}")
        if self.mode not in MODES:
            raise SilError(f"mode: expected one of {', '.join(MODES)}, got {self.mode!r}")
        try:
            self.case.check()
            iface, channel = parse_spec(self.bus).interface, parse_spec(self.bus).channel
            parse_fault_spec(self.fault)
        except BusSpecError as exc:
            raise SilError(f"--bus: {exc}") from None
        except FaultSpecError as exc:
            raise SilError(f"--fault: {exc}") from None
        except CaseError as exc:
            raise SilError(str(exc)) from None
        if self.ecu == "c" and iface != "socketcan":
            raise SilError(f"--ecu c: the C ECU program speaks SocketCAN, it cannot join the in-process "
                           f"{iface!r} bus; use --bus socketcan:vcan0, or --ecu python")
        if self.mode == "simtime" and (self.ecu == "c" or iface != "virtual"):
            raise SilError("--fault: without --realtime faults run on the simulator's clock, which needs "
                           "--bus virtual --ecu python; add --realtime")
        if iface == "socketcan" and not Path(f"/sys/class/net/{channel}").exists():
            raise SilError(f"--bus {self.bus}: no network interface {channel!r} on this machine (a kernel "
                           "without CAN: run inside user-mode Linux, `.ci/uml-vcan-run -- hosmc sil ...`, "
                           "or use --bus virtual)")
        if abs(self.case.ts - self.controller.sample_time) > 1e-12:
            raise SilError(f"--ts: {self.case.ts} s differs from the controller's sample time "
                           f"{self.controller.sample_time} s")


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
    #: the Python ECU's changes of mode (EcuNode.transitions); None for the C ECU
    ecu_transitions: list[tuple[int, Mode, int, int]] | None = None
    #: the simulator's fault injector (None without faults)
    injector: FaultInjector | None = None

    def latency(self) -> dict[str, Any]:
        c = self.controller
        out = {"sensor_to_command": stats_ms(c.latency), "tick_jitter": stats_ms(c.jitter),
               "deadline_misses": c.misses, "overruns": c.overruns,
               "samples": len(c.samples)}
        if c.mode == "realtime":
            out["miss_causes"] = miss_causes(c)
        return out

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
            out["safe_bound_s"] = self.config.wd.safe_bound_s(prior[-1])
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


def run(cfg: SilConfig, progress: Callable[[float], None] | None = None) -> SilOutcome:
    """Run one SIL configuration end to end (plant, bus, ECU, faults, log)."""
    cfg.check()
    wall0 = time.perf_counter()
    setup = cfg.case.setup()
    ts = cfg.case.ts
    spec = parse_spec(cfg.bus)
    bus_spec = _virtual_channel() if spec.interface == "virtual" else cfg.bus
    fault = parse_fault_spec(cfg.fault)
    sim_clock = SimClock() if cfg.mode == "simtime" else None
    clock: Callable[[], float] = sim_clock or time.monotonic
    wd = cfg.wd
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
        inline = False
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
            ecu = EcuNode(ecu_bus, GeneratedStep(cfg.fmt, ctrl=cfg.controller), wd)
            # polled in line on sim time (simtime; lockstep on the virtual bus), else a thread
            inline = cfg.mode == "simtime" or (cfg.mode == "lockstep" and spec.interface == "virtual")
            if not inline:
                thread = threading.Thread(target=ecu.serve, args=(stop, 0.01), daemon=True)
                thread.start()
        else:
            proc = start_c_ecu(spec.channel, cfg.fmt, wd, batch=cfg.mode == "lockstep")
        ctrl = SilController(node, ts, cfg.mode, ecu.poll if ecu and inline else None, sim_clock,
                             cfg.deadline, name=f"sil-{cfg.ecu}-{cfg.fmt}")
        try:
            result = setup.run(ctrl, progress)
        finally:
            if thread is not None:
                stop.set()
                thread.join(timeout=5)
            summary = stop_c_ecu(proc) if proc is not None else {}
        if ecu is not None:
            summary = {"rx": ecu.stats.rx, "tx": ecu.stats.tx, "samples": ecu.samples,
                       "bad": ecu.bad, "mode": int(ecu.mode), "cmds": ecu.cmd_tx}
        if sim_clock is not None:
            sim_clock.t = cfg.case.total_duration + fault.delay + 1.0  # release what is delayed, then take
            if isinstance(ecu_bus, FaultyBus):
                ecu_bus.flush_due()
        ctrl.drain(0.0 if ctrl.ecu_poll is not None else 0.3)
        accounting = _account(summary["cmds"], node, ecu_bus)
        onset, end = _fault_window(sim_bus, ts)
    finally:
        if log is not None:
            log.stop()
        for close in reversed(closers):
            close()
    return SilOutcome(cfg, result, ctrl, accounting, summary, onset, end,
                      time.perf_counter() - wall0, ecu.transitions if ecu is not None else None,
                      sim_bus.injector if isinstance(sim_bus, FaultyBus) else None)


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


def reference(cfg: SilConfig) -> SimResult:
    """The in-process loop with the DBC's quantisation: what a lockstep run must equal."""
    ctrl = QuantizedController(GeneratedController(cfg.controller, cfg.fmt, "c"))
    try:
        return cfg.case.setup().run(ctrl)
    finally:
        ctrl.close()


def compare(res: SilOutcome) -> dict[str, Any]:
    """Which logged channels of a SIL run differ from :func:`reference`."""
    ref = reference(res.config)
    differ = [k for k in ref.channels if not np.array_equal(ref.channels[k], res.result.channels[k])]
    return {"equal": not differ, "differing_channels": differ}
