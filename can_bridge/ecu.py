"""The pitch-controller ECU as a Python node: the generated C (ctypes) behind the ECU's logic.

:class:`GeneratedStep` runs ``<p>_step_<fmt>`` through ``codegen.native.GeneratedLaw`` on the
raw bus integers exactly as the C binding ``generated_c/ecu/ecu_ctrl_fowt_<fmt>.c`` does (Q:
raw integers straight through; float: raw * 2^-k; pitch_cmd -> PITCH_CMD raw rounded half up
after clamping to the DBC range; |w| with the runtime's sqrt twin).

:class:`EcuNode` answers sensor samples like ``ecu_template/ecu_core.c``: same E2E checks,
same watchdog (documented times in :class:`WatchdogConfig`: no good sample for ``timeout_ms``
or a bad sample -> HOLD the last command for ``hold_ms`` -> ramp to the safe pitch (the DBC's
start value of PITCH_CMD) at ``rate_dps`` -> SAFE; ``recover_n`` good samples in a row -> NORMAL). Time is integer milliseconds handed in
by the caller, so the same node runs on the wall clock (:meth:`EcuNode.serve`) or on the
simulator's clock (:meth:`EcuNode.poll`, deterministic fault runs on the virtual bus).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any, ClassVar

import can

from can_bridge import codec
from can_bridge.codec import Fault, Heartbeat, Mode, Sensors
from can_bridge.log import CanLog
from can_bridge.nodes import E2E_FAULT, ControllerNode
from can_bridge.signals import bus_map
from codegen import safe_path
from codegen.controller import DEFAULT_FOWT_SPEC, Controller, shipped
from codegen.rounding import round_half_up, shift_round

FORMATS = ("f64", "f32", "q")
CMD = codec.command_format()  # PITCH_CMD's scale, range and safe value: the DBC's
W_NORM_MAX_RAW = 0xFFFFFF
HEARTBEAT_MS = 100  #: HEARTBEAT_ECU period (ECU_HEARTBEAT_MS in the C is generated from it)


class GenEcuError(RuntimeError):
    """The spec and the DBC do not fit together."""


@dataclass(frozen=True)
class WatchdogConfig:
    """The ECU's documented times (the C ECU's defaults are generated from these; its options
    in brackets)."""

    period_ms: int = 10  #: tick [-p]: the controller's sample time
    timeout_ms: int = 200  #: no good sample this long -> HOLD [-T]
    hold_ms: int = round(safe_path.HOLD_S * 1000)  #: HOLD keeps the last command this long [-H]
    rate_dps: float = safe_path.RATE_DPS  #: then ramp to the safe pitch at this rate [-r]
    recover_n: int = 3  #: good samples in a row back to NORMAL [-R]
    wait_first: bool = True  #: watchdog armed by the first good sample [-w 1]

    #: the options' documented ranges (ECU_MAX_* in the C: a tick of at most a minute, times of
    #: at most a day, so every product and difference of the C stays far inside its types)
    MAX_PERIOD_MS: ClassVar[int] = 60_000
    MAX_TIME_MS: ClassVar[int] = 86_400_000
    MAX_RECOVER_N: ClassVar[int] = 1000

    def __post_init__(self) -> None:
        if not (1 <= self.period_ms <= self.MAX_PERIOD_MS and 1 <= self.timeout_ms <= self.MAX_TIME_MS
                and 0 <= self.hold_ms <= self.MAX_TIME_MS):
            raise ValueError(f"watchdog: period 1..{self.MAX_PERIOD_MS} ms, timeout 1..{self.MAX_TIME_MS} ms, "
                             f"hold 0..{self.MAX_TIME_MS} ms")
        if not 0 < self.rate_dps <= 100 or not 1 <= self.recover_n <= self.MAX_RECOVER_N:
            raise ValueError(f"watchdog: rate must be in (0, 100] deg/s, recover_n 1..{self.MAX_RECOVER_N}")

    @classmethod
    def for_sample_time(cls, ts: float) -> WatchdogConfig:
        """The defaults with the tick at the controller's sample time (a whole number of ms)."""
        ms = round(ts * 1000)
        if ms < 1 or abs(ms - ts * 1000) > 1e-9:
            raise ValueError(f"the ECU ticks in whole milliseconds: sample time {ts} s is not one")
        return cls(period_ms=ms)

    @property
    def ramp_step_raw(self) -> int:
        """Command step per tick while ramping, PITCH_CMD raw (as the C computes it)."""
        return round_half_up(self.rate_dps * self.period_ms / 1000.0, CMD.frac)

    def safe_bound_s(self, held_deg: float) -> float:
        """Documented time from the last good sample to SAFE, holding ``held_deg``.

        timeout + hold + the ramp's ticks, plus two ticks of granularity (the timeout is seen
        at a tick, and the ramp starts at the tick after the hold ends).
        """
        ticks = math.ceil(abs(CMD.safe_raw - round_half_up(held_deg, CMD.frac)) / self.ramp_step_raw)
        return (self.timeout_ms + self.hold_ms + (ticks + 2) * self.period_ms) / 1000.0

    def args(self) -> list[str]:
        """The same configuration as options of the C ECU program."""
        return ["-p", str(self.period_ms), "-T", str(self.timeout_ms), "-H", str(self.hold_ms),
                "-r", repr(self.rate_dps), "-R", str(self.recover_n), "-w", str(int(self.wait_first))]


@dataclass(frozen=True)
class ControllerLayout:
    """What the binding needs to know about the generated controller."""

    prefix: str
    spec_name: str
    spec_sha: str
    pitch_cmd_frac: int  #: Q fraction bits of the pitch_cmd output (q build)
    weights: tuple[str, ...]  #: state members w1..wN
    weight_frac: int  #: Q fraction bits of the (wide) weight states


def layout(ctrl: Controller) -> ControllerLayout:
    """The binding's view of the controller (its op list and Q layout)."""
    prog, q = ctrl.program, ctrl.q
    weights = tuple(v.name for v in prog.states if v.wide)
    wfrac = {q.plan.var_frac[w] for w in weights}
    if len(wfrac) > 1:
        raise GenEcuError(f"{ctrl.spec.source}: expected weights w1..wN sharing one Q format (or no network)")
    lay = ControllerLayout(prog.name, ctrl.spec.source, ctrl.sha256, ctrl.output_frac("pitch_cmd"),
                           weights, wfrac.pop() if wfrac else 0)
    if lay.pitch_cmd_frac <= codec.command_format().frac or lay.pitch_cmd_frac > 30:
        raise GenEcuError(f"{lay.spec_name}: pitch_cmd Q.{lay.pitch_cmd_frac}: the binding needs more fraction "
                          f"bits than PITCH_CMD's {codec.command_format().frac} (a rounding right shift), at most 30")
    return lay


class GeneratedStep:
    """The generated controller on raw bus integers, bit for bit as the C ECU binding.

    ``impl="c"`` (default) is the compiled C through ctypes, the same C the ECU program links.
    """

    def __init__(self, fmt: str, impl: str = "c", ctrl: Controller | None = None) -> None:
        from codegen.native import GeneratedLaw

        if fmt not in FORMATS:
            raise ValueError(f"format must be one of {', '.join(FORMATS)}, not {fmt!r}")
        ctrl = ctrl or shipped(DEFAULT_FOWT_SPEC)
        self.fmt, self.impl = fmt, impl
        self.layout = layout(ctrl)
        self.law = GeneratedLaw(ctrl, fmt, impl)
        self._map = [(i.name, i.measurement, i.frac) for i in bus_map(ctrl).inputs]
        self.state_resets = 0  #: steps refused because check_state refused the state (then reset)
        self._raw_map = [(i.name, i.signal, i.frac) for i in bus_map(ctrl).inputs]
        self._raw_scale = [(name, sig, 2.0 ** -k) for name, sig, k in self._raw_map]  #: float inputs: raw * 2^-k
        f = self.layout.pitch_cmd_frac  # PITCH_CMD's range in the q output's format
        self._q_limits = tuple(shift_round(v, CMD.frac - f) for v in (CMD.min_raw, CMD.max_raw))
        self._q_shift = f - CMD.frac  #: the q pitch_cmd -> PITCH_CMD raw shift (> 0: layout checks it)
        self._deg_limits = (CMD.to_deg(CMD.min_raw), CMD.to_deg(CMD.max_raw))  #: the float formats' clamp
        #: the compiled step with its struct references, for step_raw (None: the Python reference)
        self._c: tuple[Any, Any, tuple[Any, ...], Any] | None = None
        #: law.check_state() of the C as one call: (its function, its references)
        self._c_check: tuple[Any, tuple[Any, ...]] | None = None
        if impl == "c" and set(self.law.out_names) >= {"pitch_cmd", "flags"}:
            import ctypes

            law = self.law
            refs = tuple(ctypes.byref(x) for x in (law.c_params, law.c_state, law.c_in, law.c_out))
            self._c = (law.c_in, law._step, refs, law.c_out)
            self._c_check = (law._check, refs[:2])
        self._w_scale = 2.0 ** -self.layout.weight_frac  #: Q weight raw -> double (exact)

    def __call__(self, s: Sensors) -> tuple[int | None, int]:
        """One step: (PITCH_CMD raw or None for NaN, controller flags). As the C binding, the
        state is checked first: a state check_state refuses (corrupted RAM) gives no command, a
        fresh controller and a count in ``state_resets``."""
        if self._state_refused():
            return None, 0
        ins: dict[str, Any] = {}
        for name, field, k in self._map:
            raw = round_half_up(getattr(s, field), k)  # exact: the value came off the bus as raw * 2^-k
            ins[name] = raw if self.fmt == "q" else raw * 2.0 ** -k
        out = self.law.raw_step(ins)
        return self._finish(out["pitch_cmd"], out["flags"])

    def step_raw(self, raws: dict[str, int]) -> tuple[int | None, int]:
        """:meth:`__call__` on the raw signal integers off the bus (``raws[signal]``): the same
        inputs without the round trip raw -> Sensors float -> raw (exact both ways), and for
        the C the structs passed by references made once."""
        if self._state_refused():
            return None, 0
        if self._c is None:
            ins = {name: raws[sig] if self.fmt == "q" else raws[sig] * 2.0 ** -k for name, sig, k in self._raw_map}
            res = self.law.raw_step(ins)
            return self._finish(res["pitch_cmd"], res["flags"])
        c_in, step, refs, out = self._c
        if self.fmt == "q":
            for name, sig, _ in self._raw_map:
                setattr(c_in, name, raws[sig])
        else:
            for name, sig, scale in self._raw_scale:
                setattr(c_in, name, raws[sig] * scale)
        step(*refs)
        return self._finish(out.pitch_cmd, out.flags)

    def _state_refused(self) -> bool:
        """The C binding's RAM guard: a state check_state refuses is reset (and counted)."""
        if self._c_check is not None:
            check, refs = self._c_check
            if check(*refs) == 0:  # law.check_state(), its references made once
                return False
        elif self.law.check_state() == 0:
            return False
        self.law.reset()
        self.state_resets += 1
        return True

    def _finish(self, pitch_cmd: Any, raw_flags: Any) -> tuple[int | None, int]:
        """The law's raw outputs -> (PITCH_CMD raw or None for NaN, flags), as the C binding."""
        flags = int(raw_flags)
        if self.fmt == "q":
            lo, hi = self._q_limits
            return shift_round(max(lo, min(hi, int(pitch_cmd))), self._q_shift), flags
        v = float(pitch_cmd)
        if math.isnan(v):
            return None, flags
        lo_deg, hi_deg = self._deg_limits
        return round_half_up(min(hi_deg, max(lo_deg, v)), CMD.frac), flags

    def weights(self) -> list[float]:
        """w1..wN as doubles (Q: raw * 2^-frac, int64 -> double rounded to nearest as in C)."""
        names = self.layout.weights
        if self.impl == "c":
            vals = [getattr(self.law.c_state, n) for n in names]
        else:
            vals = [self.law.state[n][0] for n in names]
        if self.fmt == "q":
            scale = self._w_scale
            return [float(int(v)) * scale for v in vals]
        return [float(v) for v in vals]

    def w_norm_raw(self) -> int:
        """|w| as W_NORM raw (Q.12), the C binding's arithmetic in the same order."""
        if not self.layout.weights:
            return 0  # no network: the C's sum is 0.0, sqrt 0.0, raw 0
        from codegen.kernels import sqrt_f64
        ss = 0.0
        for i, w in enumerate(self.weights()):
            ss = w * w if i == 0 else ss + w * w
        t = float(sqrt_f64(ss)) * 4096.0
        if not t < 16777215.0:
            return W_NORM_MAX_RAW
        n = int(t)
        return n + 1 if t - n >= 0.5 else n


EcuLaw = Callable[[Sensors], "tuple[int | None, int]"]


@cache
def in_fault_flag(ctrl: Controller | None = None) -> int:
    """The controller's FLAG_IN_FAULT bit (ECU_CTRL_FLAG_IN_FAULT in the C, generated from the
    default FOWT controller like the rest of ecu_ctrl.h)."""
    return 1 << (ctrl or shipped(DEFAULT_FOWT_SPEC)).program.flag_bit("IN_FAULT")


#: the pass-through's test hook: a measured platform pitch in this band [deg] reports the
#: controller's IN_FAULT bit (FAULT_PITCH_LO/HI in ecu_ctrl_passthrough.c)
PASSTHROUGH_FAULT_DEG = (20.0, 25.0)


def passthrough(s: Sensors) -> tuple[int | None, int]:
    """The twin of ``ecu_template/ecu_ctrl_passthrough.c``: the command is the measured blade
    pitch (as PITCH_CMD raw, rounded half up; exact, the sensor's scale is finer); flags 0, or
    the controller's IN_FAULT bit for a platform pitch in PASSTHROUGH_FAULT_DEG (the watchdog's
    test hook: the FOWT controller cannot raise it behind the ECU's DBC range checks)."""
    lo, hi = PASSTHROUGH_FAULT_DEG
    return round_half_up(s.blade_pitch_deg, CMD.frac), in_fault_flag() if lo <= s.platform_pitch_deg <= hi else 0


def _in_range(name: str, signal: str, raw: int) -> bool:
    sig = codec.message(name).get_signal_by_name(signal)
    assert sig.minimum is not None and sig.maximum is not None
    return sig.minimum <= raw / (1 << codec.scale_bits(name, signal)) <= sig.maximum


@cache
def _sensor_table() -> tuple[tuple[str, str, str, float, float, int, int], ...]:
    """Per sensor signal (Sensors field, message, signal, DBC min and max in raw units, scale
    bits k, position in codec.unpack_raw_list): what :func:`_in_range` and the Sensors of a good
    sample read, looked up once. ``min <= raw / 2**k`` is ``min * 2**k <= raw`` exactly (see
    codec._Layout)."""
    out = []
    for attr, msg, sig in codec.SENSOR_SIGNALS:
        s = codec.message(msg).get_signal_by_name(sig)
        assert s.minimum is not None and s.maximum is not None
        k = codec.scale_bits(msg, sig)
        out.append((attr, msg, sig, math.ldexp(s.minimum, k), math.ldexp(s.maximum, k), k,
                    codec.field_index(msg)[sig]))
    return tuple(out)


#: SEQ's position in codec.unpack_raw_list of SENSORS_A and SENSORS_B
_SEQ_A, _SEQ_B = (codec.field_index(m)["SEQ"] for m in (codec.SENSORS_A, codec.SENSORS_B))


class EcuNode(ControllerNode):
    """The ECU program's logic in Python (``ecu_core.c``), stepping a :data:`EcuLaw`.

    Call :meth:`start` once, then either :meth:`poll` with the caller's clock or :meth:`serve`
    (wall clock, in a thread); or, call for call as the C core's API, :meth:`handle_at`
    (``ecu_core_on_frame``) and :meth:`timers` (``ecu_core_timers``). ``cmd_tx`` counts
    PITCH_CMD frames handed to the bus. ``tests/test_ecu_core.py`` holds this class and the C
    core to the same frames, byte for byte.
    """

    def __init__(self, bus: can.BusABC, law: EcuLaw, config: WatchdogConfig | None = None,
                 log: CanLog | None = None, w_norm_raw: Callable[[], int] | None = None) -> None:
        super().__init__(bus, step=lambda s: 0.0, log=log, heartbeat_period=0.0)
        self.law = law
        #: the law on the raw integers (GeneratedStep.step_raw), else it gets Sensors
        self._law_raw: Callable[[dict[str, int]], tuple[int | None, int]] | None = getattr(law, "step_raw", None)
        self.cfg = config or WatchdogConfig()
        self.w_norm_raw = w_norm_raw or getattr(law, "w_norm_raw", None)
        self.mode = Mode.INIT
        self.cmd_raw = CMD.safe_raw
        self.last_good_ms = self.fault_ms = self.t0_ms = 0
        self.last_seq, self.have_seq, self.good_run = 0, False, 0
        self.faults, self.flags = Fault.NONE, 0
        #: SENSORS_A's raw integers (codec.unpack_raw_list) waiting for their SENSORS_B
        self._a: list[int] | None = None  # type: ignore[assignment]
        self.cmd_tx = self.bad = 0
        self._next_tick = self._next_hb = 0
        self._started = False
        #: every change of mode: (t ms, new mode, command raw, time of the last good sample ms)
        self.transitions: list[tuple[int, Mode, int, int]] = []
        self._in_fault = in_fault_flag()

    # ---- time ------------------------------------------------------------------------------

    def start(self, t_ms: int) -> None:
        """Power-up at ``t_ms`` (the C main before its loop)."""
        self.t0_ms = self.last_good_ms = t_ms
        self._next_tick, self._next_hb = t_ms + self.cfg.period_ms, t_ms
        self._started = True

    def poll(self, t_ms: int) -> None:
        """Handle every frame waiting on the bus at ``t_ms``, then the due ticks and heartbeat."""
        if not self._started:
            self.start(t_ms)
        while (msg := self._recv(0.0)) is not None:
            self.handle_at(msg, t_ms)
        self.timers(t_ms)

    def _note_mode(self, t: int) -> None:
        if not self.transitions or self.transitions[-1][1] is not self.mode:
            self.transitions.append((t, self.mode, self.cmd_raw, self.last_good_ms))

    def timers(self, t: int) -> None:
        """ecu_core_timers(): the tick when due (an overrun skips), then the heartbeat when due."""
        if t >= self._next_tick:
            self.on_tick(t)
            self._note_mode(t)
            self._next_tick += self.cfg.period_ms
            if self._next_tick < t:
                self._next_tick = t + self.cfg.period_ms  # overrun: skip, don't burst
        if t >= self._next_hb:
            hb = Heartbeat("ECU", int(self.mode), (t - self.t0_ms) % 2**32)
            self._send(codec.HEARTBEAT_ECU,
                       codec.pack_heartbeat(hb, self.alive.next(codec.HEARTBEAT_ECU)))
            self._next_hb = t + HEARTBEAT_MS

    def serve(self, stop: threading.Event, poll: float = 0.05) -> None:
        """Run on the wall clock until ``stop`` is set (the C main loop)."""
        def now() -> int:
            return time.monotonic_ns() // 1_000_000

        if not self._started:
            self.start(now())
        while not stop.is_set():
            wait = max(0, self._next_tick - now()) / 1000.0
            msg = self._recv(min(wait, poll))
            if msg is not None:
                self.handle_at(msg, now())
            self.timers(now())

    # ---- the ECU logic (ecu_core.c, function for function) -----------------------------------

    def handle(self, msg: can.Message) -> bool:
        """ControllerNode's entry point, on the wall clock."""
        before = self.cmd_tx
        self.handle_at(msg, time.monotonic_ns() // 1_000_000)
        return self.cmd_tx > before

    def handle_at(self, msg: can.Message, t: int) -> None:
        """ecu_core_on_frame(): one received frame at ``t`` ms."""
        self._on_frame(msg, t)
        self._note_mode(t)

    def _on_frame(self, msg: can.Message, t: int) -> None:
        name = codec.name_of(msg.arbitration_id)
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            name = None  # the C core takes only the exact standard IDs
        if name not in (codec.SENSORS_A, codec.SENSORS_B):
            self.stats.foreign += name is None
            return
        data = bytes(msg.data)
        verdict = self.checker.check(name, data)
        self.stats.note(verdict.status)
        fault = E2E_FAULT[verdict.status._value_]
        if name == codec.SENSORS_A:
            self._a = None
            if fault in (Fault.CRC, Fault.ALIVE_REPEAT):
                self._bad_sample(fault, t)
            elif (a := codec.unpack_raw_list(name, data)) is not None:
                self._a = a
                if fault is not Fault.NONE:
                    self.faults |= fault
            return
        if fault in (Fault.CRC, Fault.ALIVE_REPEAT):
            self._bad_sample(fault, t)
            return
        if fault is not Fault.NONE:
            self.faults |= fault
        b = codec.unpack_raw_list(name, data)
        a = self._a
        if b is None or a is None or a[_SEQ_A] != b[_SEQ_B]:
            self._bad_sample(Fault.STALE, t)  # half a sample: its other frame was lost or stale
            return
        self._a = None
        seq = b[_SEQ_B]
        if self.have_seq and seq == self.last_seq:
            self._bad_sample(Fault.STALE, t)
            return
        raws = {}
        for _, m, sig, lo, hi, _, i in _sensor_table():  # _in_range of each signal, in this order
            raw = (a if m == codec.SENSORS_A else b)[i]
            if not lo <= raw <= hi:
                self._bad_sample(Fault.OUT_OF_RANGE, t)
                return
            raws[sig] = raw
        self._good_sample(seq, raws, t)

    def _good_sample(self, seq: int, raw: dict[str, int], t: int) -> None:
        if self._law_raw is not None:
            cmd, flags = self._law_raw(raw)
        else:
            cmd, flags = self.law(Sensors(seq, **{a: raw[sig] / (1 << k) for a, _, sig, _, _, k, _ in _sensor_table()}))
        if cmd is None:
            self._bad_sample(Fault.OUT_OF_RANGE, t)
            return
        if flags & self._in_fault:
            self.flags = flags  # CTRL_STATUS shows the controller's fault flag
            self._bad_sample(Fault.OUT_OF_RANGE, t)
            return
        cmd = CMD.clamp(cmd)
        self.samples += 1
        self.last_seq, self.have_seq, self.last_good_ms, self.flags = seq, True, t, flags
        if self.mode in (Mode.NORMAL, Mode.INIT) or self._count_good() >= self.cfg.recover_n:
            self.mode, self.good_run, self.cmd_raw = Mode.NORMAL, 0, cmd
        self._send_command_and_status()

    def _count_good(self) -> int:
        self.good_run += 1
        return self.good_run

    def _bad_sample(self, fault: Fault, t: int) -> None:
        self.faults |= fault
        self.bad += 1
        self._a = None
        self._enter_hold(t)
        self._send_command_and_status()

    def _enter_hold(self, t: int) -> None:
        self.good_run = 0
        if self.mode is Mode.NORMAL:
            self.mode, self.fault_ms = Mode.HOLD, t
        elif self.mode is Mode.INIT:
            self.mode, self.cmd_raw = Mode.SAFE, CMD.safe_raw  # never had a good command: feather

    def on_tick(self, t: int) -> None:
        """on_tick(): watchdog and the fallback commands."""
        armed = self.mode is Mode.NORMAL or (self.mode is Mode.INIT and not self.cfg.wait_first)
        if armed and t - self.last_good_ms > self.cfg.timeout_ms:
            self.faults |= Fault.TIMEOUT
            self._enter_hold(t)
        if self.mode is Mode.HOLD and t - self.fault_ms >= self.cfg.hold_ms:
            self.mode = Mode.RAMP_TO_SAFE
        if self.mode is Mode.RAMP_TO_SAFE:
            step = self.cfg.ramp_step_raw
            self.cmd_raw += max(-step, min(step, CMD.safe_raw - self.cmd_raw))
            if self.cmd_raw == CMD.safe_raw:
                self.mode = Mode.SAFE
        if self.mode in (Mode.HOLD, Mode.RAMP_TO_SAFE, Mode.SAFE):
            self._send_command_and_status()

    def _send_command_and_status(self) -> None:
        # the raw integers the C core packs: the bytes pack_command(Command(seq, cmd_raw * 2^-16,
        # mode)) and pack_status(Status(mode, faults, flags, w / 4096)) make (tests/test_can_codec.py)
        mode = int(self.mode)
        self._send(codec.PITCH_CMD, codec.pack_raw(
            codec.PITCH_CMD, {"SEQ": self.last_seq, "PITCH_CMD": self.cmd_raw, "MODE": mode},
            self.alive.next(codec.PITCH_CMD)))
        self.cmd_tx += 1
        w = self.w_norm_raw() if self.w_norm_raw is not None else 0
        st = {"MODE": mode, "CTRL_FLAGS": self.flags & 0xFFFF, "W_NORM": min(w, W_NORM_MAX_RAW)}
        faults = int(self.faults)
        for bit, sig in codec.FAULT_BITS:
            st[sig] = 1 if faults & bit else 0
        self._send(codec.CTRL_STATUS, codec.pack_raw(codec.CTRL_STATUS, st, self.alive.next(codec.CTRL_STATUS)))
        self.faults = Fault.NONE
