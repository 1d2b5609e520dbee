"""The pitch-controller ECU as a Python node: the generated C (ctypes) behind the ECU's logic.

:class:`GeneratedStep` runs ``fowt_hosmc_step_<fmt>`` through ``codegen.target.GeneratedLaw``
on the raw bus integers exactly as the C binding ``generated_c/ecu/ecu_ctrl_fowt_<fmt>.c``
does (Q: raw integers straight through; float: raw * 2^-k; pitch_cmd -> PITCH_CMD raw Q.16
rounded half up after clamping to -5..95 deg; |w| with the runtime's sqrt twin).

:class:`EcuNode` answers sensor samples like ``ecu_template/ecu_main.c``: same E2E checks,
same watchdog (documented times in :class:`WatchdogConfig`: no good sample for ``timeout_ms``
or a bad sample -> HOLD the last command for ``hold_ms`` -> ramp to 90 deg at ``rate_dps`` ->
SAFE; ``recover_n`` good samples in a row -> NORMAL). Time is integer milliseconds handed in
by the caller, so the same node runs on the wall clock (:meth:`EcuNode.serve`) or on the
simulator's clock (:meth:`EcuNode.poll`, deterministic fault runs on the virtual bus).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import can

from can_bridge import codec, gen_ecu
from can_bridge.codec import Command, E2EStatus, Fault, Heartbeat, Mode, Sensors, Status
from can_bridge.log import CanLog
from can_bridge.nodes import ControllerNode

Q16 = 1 << 16
CMD_MIN_Q16, CMD_MAX_Q16, SAFE_Q16 = -5 * Q16, 95 * Q16, 90 * Q16
W_NORM_MAX_Q12 = 0xFFFFFF
HEARTBEAT_MS = 100


@dataclass(frozen=True)
class WatchdogConfig:
    """The ECU's documented times (defaults as ``ecu_main.c``; its options in brackets)."""

    period_ms: int = 10  #: tick [-p]
    timeout_ms: int = 200  #: no good sample this long -> HOLD [-T]
    hold_ms: int = 500  #: HOLD keeps the last command this long [-H]
    rate_dps: float = 8.0  #: then ramp to 90 deg at this rate [-r]
    recover_n: int = 3  #: good samples in a row back to NORMAL [-R]
    wait_first: bool = True  #: watchdog armed by the first good sample [-w]

    def __post_init__(self) -> None:
        if self.period_ms <= 0 or self.timeout_ms <= 0 or self.hold_ms < 0:
            raise ValueError("watchdog: period and timeout must be > 0, hold >= 0")
        if not 0 < self.rate_dps <= 100 or self.recover_n < 1:
            raise ValueError("watchdog: rate must be in (0, 100] deg/s, recover_n >= 1")

    @property
    def ramp_step_q16(self) -> int:
        """Command step per tick while ramping, Q.16 (as the C computes it)."""
        return math.floor(self.rate_dps * Q16 * self.period_ms / 1000.0 + 0.5)

    def safe_bound_s(self, held_deg: float) -> float:
        """Documented time from the last good sample to SAFE, holding ``held_deg``.

        timeout + hold + the ramp's ticks, plus two ticks of granularity (the timeout is seen
        at a tick, and the ramp starts at the tick after the hold ends).
        """
        ticks = math.ceil(abs(SAFE_Q16 - round(held_deg * Q16)) / self.ramp_step_q16)
        return (self.timeout_ms + self.hold_ms + (ticks + 2) * self.period_ms) / 1000.0

    def args(self) -> list[str]:
        """The same configuration as options of the C ECU program."""
        out = ["-p", str(self.period_ms), "-T", str(self.timeout_ms), "-H", str(self.hold_ms),
               "-r", repr(self.rate_dps), "-R", str(self.recover_n)]
        return out + (["-w"] if self.wait_first else [])


def round_half_up_q16(deg: float) -> int:
    """floor(deg * 2^16 + 1/2), exact (the DBC rule; C does the same with exact doubles)."""
    return math.floor(Fraction(deg) * Q16 + Fraction(1, 2))


class GeneratedStep:
    """The generated controller on raw bus integers, bit for bit as the C ECU binding.

    ``impl="c"`` (default) is the compiled C through ctypes, the same C the ECU program links.
    """

    def __init__(self, fmt: str, impl: str = "c", spec_name: str = gen_ecu.SPEC_NAME) -> None:
        from codegen.spec import load, shipped_spec
        from codegen.target import GeneratedLaw

        if fmt not in gen_ecu.FORMATS:
            raise ValueError(f"format must be one of {', '.join(gen_ecu.FORMATS)}, not {fmt!r}")
        self.fmt, self.impl = fmt, impl
        self.layout = gen_ecu.layout(spec_name)
        self.law = GeneratedLaw(load(shipped_spec(spec_name)), fmt, impl)
        self._map = [(i.name, i.message, i.signal, self.layout.input_frac[i.name])
                     for i in gen_ecu.INPUTS]

    def __call__(self, s: Sensors) -> tuple[int | None, int]:
        """One step: (PITCH_CMD raw Q.16 or None for NaN, controller flags)."""
        phys = {"rotor_speed": s.rotor_speed_rpm, "platform_pitch_rate": s.platform_pitch_rate_dps,
                "blade_pitch": s.blade_pitch_deg}
        ins: dict[str, Any] = {}
        for name, _msg, _sig, k in self._map:
            raw = int(phys[name] * (1 << k))  # exact: the value came off the bus as raw * 2^-k
            ins[name] = raw if self.fmt == "q" else raw * 2.0 ** -k
        out = self.law.raw_step(ins)
        flags = int(out["flags"])
        if self.fmt == "q":
            f = self.layout.pitch_cmd_frac
            raw = max(-5 << f, min(95 << f, int(out["pitch_cmd"])))
            return (raw + (1 << (f - 17))) >> (f - 16), flags
        v = float(out["pitch_cmd"])
        if math.isnan(v):
            return None, flags
        return round_half_up_q16(min(95.0, max(-5.0, v))), flags

    def weights(self) -> list[float]:
        """w1..wN as doubles (Q: raw * 2^-frac, int64 -> double rounded to nearest as in C)."""
        names = self.layout.weights
        if self.impl == "c":
            vals = [getattr(self.law.c_state, n) for n in names]
        else:
            vals = [self.law.state[n][0] for n in names]
        if self.fmt == "q":
            return [float(int(v)) * 2.0 ** -self.layout.weight_frac for v in vals]
        return [float(v) for v in vals]

    def w_norm_q12(self) -> int:
        """|w| as W_NORM raw (Q.12), the C binding's arithmetic in the same order."""
        from codegen.kernels import sqrt_f64

        ss = 0.0
        for i, w in enumerate(self.weights()):
            ss = w * w if i == 0 else ss + w * w
        t = float(sqrt_f64(ss)) * 4096.0
        if not t < 16777215.0:
            return W_NORM_MAX_Q12
        n = int(t)
        return n + 1 if t - n >= 0.5 else n


EcuLaw = Callable[[Sensors], "tuple[int | None, int]"]


def _decode_raw(name: str, data: bytes) -> dict[str, int] | None:
    """Raw signal integers without range checks (the C unpack does none; the ECU checks later)."""
    msg = codec.message(name)
    if len(data) != msg.length:
        return None
    raw = msg.decode(bytes(data), decode_choices=False, scaling=False)
    assert isinstance(raw, dict)
    return {k: int(v) for k, v in raw.items()}  # type: ignore[arg-type]


_RANGE = ((codec.SENSORS_A, "ROTOR_SPEED"), (codec.SENSORS_A, "PLATFORM_PITCH_RATE"),
          (codec.SENSORS_B, "PLATFORM_PITCH"), (codec.SENSORS_B, "BLADE_PITCH"))


def _in_range(name: str, signal: str, raw: int) -> bool:
    sig = codec.message(name).get_signal_by_name(signal)
    assert sig.minimum is not None and sig.maximum is not None
    return sig.minimum <= raw / (1 << codec.scale_bits(name, signal)) <= sig.maximum


class EcuNode(ControllerNode):
    """The ECU program's logic in Python (``ecu_main.c``), stepping a :data:`EcuLaw`.

    Call :meth:`start` once, then either :meth:`poll` with the caller's clock or :meth:`serve`
    (wall clock, in a thread). ``cmd_tx`` counts PITCH_CMD frames handed to the bus.
    """

    def __init__(self, bus: can.BusABC, law: EcuLaw, config: WatchdogConfig | None = None,
                 log: CanLog | None = None, w_norm_q12: Callable[[], int] | None = None) -> None:
        super().__init__(bus, step=lambda s: 0.0, log=log, heartbeat_period=0.0)
        self.law = law
        self.cfg = config or WatchdogConfig()
        self.w_norm_q12 = w_norm_q12 or getattr(law, "w_norm_q12", None)
        self.mode = Mode.INIT
        self.cmd_q16 = SAFE_Q16
        self.last_good_ms = self.fault_ms = self.t0_ms = 0
        self.last_seq, self.have_seq, self.good_run = 0, False, 0
        self.faults, self.flags = Fault.NONE, 0
        self._a: dict[str, int] | None = None  # type: ignore[assignment]
        self.cmd_tx = self.bad = 0
        self._next_tick = self._next_hb = 0
        self._started = False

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
        self._timers(t_ms)

    def _timers(self, t: int) -> None:
        if t >= self._next_tick:
            self.on_tick(t)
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
            self._timers(now())

    # ---- the ECU logic (ecu_main.c, function for function) -----------------------------------

    def handle(self, msg: can.Message) -> bool:
        """ControllerNode's entry point, on the wall clock."""
        before = self.cmd_tx
        self.handle_at(msg, time.monotonic_ns() // 1_000_000)
        return self.cmd_tx > before

    def handle_at(self, msg: can.Message, t: int) -> None:
        """on_frame(): one received frame at ``t`` ms."""
        name = codec.name_of(msg.arbitration_id)
        if name not in (codec.SENSORS_A, codec.SENSORS_B):
            self.stats.foreign += name is None
            return
        data = bytes(msg.data)
        verdict = self.checker.check(name, data)
        self.stats.note(verdict.status)
        fault = {E2EStatus.CRC_ERROR: Fault.CRC, E2EStatus.ALIVE_REPEAT: Fault.ALIVE_REPEAT,
                 E2EStatus.ALIVE_JUMP: Fault.ALIVE_JUMP}.get(verdict.status, Fault.NONE)
        if name == codec.SENSORS_A:
            self._a = None
            if fault in (Fault.CRC, Fault.ALIVE_REPEAT):
                self._bad_sample(fault, t)
            elif (a := _decode_raw(name, data)) is not None:
                self._a = a
                self.faults |= fault
            return
        if fault in (Fault.CRC, Fault.ALIVE_REPEAT):
            self._bad_sample(fault, t)
            return
        self.faults |= fault
        b = _decode_raw(name, data)
        a = self._a
        if b is None or a is None or a["SEQ"] != b["SEQ"]:
            self._bad_sample(Fault.STALE, t)  # half a sample: its other frame was lost or stale
            return
        self._a = None
        if self.have_seq and b["SEQ"] == self.last_seq:
            self._bad_sample(Fault.STALE, t)
            return
        raws = {"ROTOR_SPEED": a["ROTOR_SPEED"], "PLATFORM_PITCH_RATE": a["PLATFORM_PITCH_RATE"],
                "PLATFORM_PITCH": b["PLATFORM_PITCH"], "BLADE_PITCH": b["BLADE_PITCH"]}
        if not all(_in_range(m, s, raws[s]) for m, s in _RANGE):
            self._bad_sample(Fault.OUT_OF_RANGE, t)
            return
        self._good_sample(b["SEQ"], raws, t)

    def _good_sample(self, seq: int, raw: dict[str, int], t: int) -> None:
        s = Sensors(seq, raw["ROTOR_SPEED"] / (1 << 16), raw["PLATFORM_PITCH"] / (1 << 14),
                    raw["PLATFORM_PITCH_RATE"] / (1 << 14), raw["BLADE_PITCH"] / (1 << 12))
        cmd, flags = self.law(s)
        if cmd is None:
            self._bad_sample(Fault.OUT_OF_RANGE, t)
            return
        cmd = max(CMD_MIN_Q16, min(CMD_MAX_Q16, cmd))
        self.samples += 1
        self.last_seq, self.have_seq, self.last_good_ms, self.flags = seq, True, t, flags
        if self.mode in (Mode.NORMAL, Mode.INIT) or self._count_good() >= self.cfg.recover_n:
            self.mode, self.good_run, self.cmd_q16 = Mode.NORMAL, 0, cmd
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
            self.mode, self.cmd_q16 = Mode.SAFE, SAFE_Q16  # never had a good command: feather

    def on_tick(self, t: int) -> None:
        """on_tick(): watchdog and the fallback commands."""
        armed = self.mode is Mode.NORMAL or (self.mode is Mode.INIT and not self.cfg.wait_first)
        if armed and t - self.last_good_ms > self.cfg.timeout_ms:
            self.faults |= Fault.TIMEOUT
            self._enter_hold(t)
        if self.mode is Mode.HOLD and t - self.fault_ms >= self.cfg.hold_ms:
            self.mode = Mode.RAMP_TO_SAFE
        if self.mode is Mode.RAMP_TO_SAFE:
            step = self.cfg.ramp_step_q16
            self.cmd_q16 += max(-step, min(step, SAFE_Q16 - self.cmd_q16))
            if self.cmd_q16 == SAFE_Q16:
                self.mode = Mode.SAFE
        if self.mode in (Mode.HOLD, Mode.RAMP_TO_SAFE, Mode.SAFE):
            self._send_command_and_status()

    def _send_command_and_status(self) -> None:
        cmd = Command(self.last_seq, self.cmd_q16 / Q16, self.mode)
        self._send(codec.PITCH_CMD, codec.pack_command(cmd, self.alive.next(codec.PITCH_CMD)))
        self.cmd_tx += 1
        w = self.w_norm_q12() if self.w_norm_q12 is not None else 0
        st = Status(self.mode, self.faults, self.flags & 0xFFFF, min(w, W_NORM_MAX_Q12) / 4096)
        self._send(codec.CTRL_STATUS, codec.pack_status(st, self.alive.next(codec.CTRL_STATUS)))
        self.faults = Fault.NONE
