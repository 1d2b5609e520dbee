"""The C ECU's state machine on the host with a fake clock, frame for frame against its Python twin.

``build/vcan/ecu_replay*`` (``can_bridge/c/ecu_replay.c``: the core ``generated_c/ecu/ecu_core.c``
with the pass-through or a generated FOWT binding) takes records ``S t`` (power-up), ``F t
id#hex`` (a received frame) and ``T t`` (the timers) on stdin and prints every frame the ECU
sends. :class:`can_bridge.ecu.EcuNode` gets the same frames at the same times (``handle_at``,
``timers``) on a python-can virtual bus. Both must send the same frames, bytes and order, and
end with the same counters. On top of the equality, the watchdog's times are checked against
:class:`WatchdogConfig` to the tick, from below and from above, so a bug made in both twins
(a doubled timeout, a late ramp) still fails.
"""

from __future__ import annotations

import math
import random
import re
import subprocess
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import can
import pytest

from can_bridge import codec, prebuild
from can_bridge.codec import Fault, Mode, Sensors
from can_bridge.ecu import (CMD, HEARTBEAT_MS, PASSTHROUGH_FAULT_DEG, EcuLaw, EcuNode, GeneratedStep, WatchdogConfig,
                            in_fault_flag, layout, passthrough)
from can_bridge.signals import bus_map
from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from codegen.rounding import round_half_up

A_ID = codec.message(codec.SENSORS_A).frame_id
B_ID = codec.message(codec.SENSORS_B).frame_id
CMD_ID = codec.message(codec.PITCH_CMD).frame_id
STATUS_ID = codec.message(codec.CTRL_STATUS).frame_id
HB_ID = codec.message(codec.HEARTBEAT_ECU).frame_id
SUMMARY = re.compile(r"ecu: rx=(\d+) tx=(\d+) samples=(\d+) bad=(\d+) mode=(\d+) cmds=(\d+)")


@pytest.fixture(scope="module")
def programs() -> dict[str, Path]:
    return prebuild.ensure_built()


# ---- the script: what a simulator (and a faulty bus) hands the ECU ------------------------

@dataclass(frozen=True)
class Rec:
    kind: str  #: "S", "F" or "T"
    t: int
    can_id: int = 0
    data: bytes = b""

    def line(self) -> str:
        return f"{self.kind} {self.t}" + (f" {self.can_id:X}#{self.data.hex()}" if self.kind == "F" else "")


def sensor_raws(k: int) -> dict[str, int]:
    """A smooth, moving sample k as raw DBC integers (the controller does something with it)."""
    s = Sensors(0, 12.1 + 0.3 * math.sin(0.05 * k), 1.8 + 0.5 * math.sin(0.02 * k),
                0.3 * math.cos(0.02 * k), 8.0 + 2.0 * math.sin(0.03 * k))
    return {sig: round_half_up(getattr(s, f), codec.scale_bits(m, sig)) for f, m, sig in codec.SENSOR_SIGNALS}


def frame(name: str, raws: dict[str, int], alive: int) -> bytes:
    """A payload from raw integers, in range or not, with its alive counter and a good CRC."""
    values = {"CRC": 0, "ALIVE": alive % codec.ALIVE_MOD, **raws}
    data = bytearray(codec.message(name).encode(values, scaling=False, strict=False))
    data[0] = codec.frame_crc(name, bytes(data))
    return bytes(data)


@dataclass
class Script:
    """Records in time order, with a simulator's counters (alive per message, SEQ)."""

    recs: list[Rec] = field(default_factory=list)
    alive: dict[int, int] = field(default_factory=lambda: {A_ID: 0, B_ID: 0})
    seq: int = 0
    k: int = 0

    def start(self, t: int) -> Script:
        self.recs.append(Rec("S", t))
        return self

    def tick(self, t: int) -> Script:
        self.recs.append(Rec("T", t))
        return self

    def raw(self, t: int, can_id: int, data: bytes) -> Script:
        self.recs.append(Rec("F", t, can_id, data))
        return self

    def half(self, t: int, can_id: int, raws: dict[str, int] | None = None, seq: int | None = None,
             alive: int | None = None, mutate: Callable[[bytearray], None] | None = None) -> Script:
        """One frame of the current sample (SENSORS_A or _B), its alive counter advanced."""
        name = codec.SENSORS_A if can_id == A_ID else codec.SENSORS_B
        vals = raws if raws is not None else sensor_raws(self.k)
        sigs = {s.name for s in codec.message(name).signals} - {"CRC", "ALIVE"}
        body = {s: v for s, v in vals.items() if s in sigs} | {"SEQ": self.seq if seq is None else seq}
        a = self.alive[can_id] if alive is None else alive
        self.alive[can_id] = (a + 1) % codec.ALIVE_MOD
        data = bytearray(frame(name, body, a))
        if mutate is not None:
            mutate(data)
        return self.raw(t, can_id, bytes(data))

    def sample(self, t: int, raws: dict[str, int] | None = None, tick: bool = True) -> Script:
        """A whole sample at t (A, B, then the timers), the next SEQ."""
        self.half(t, A_ID, raws).half(t, B_ID, raws)
        self.next_sample()
        return self.tick(t) if tick else self

    def next_sample(self) -> None:
        self.seq, self.k = (self.seq + 1) % codec.SEQ_MOD, self.k + 1

    def quiet(self, t0: int, t1: int, every: int = 1) -> Script:
        """No frames from t0 to t1 (exclusive), the timers every ``every`` ms."""
        for t in range(t0, t1, every):
            self.tick(t)
        return self


def flip(byte: int, bit: int) -> Callable[[bytearray], None]:
    def f(d: bytearray) -> None:
        d[byte] ^= 1 << bit
    return f


# ---- the two ECUs ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Sent:
    rec: int  #: index of the record that made the ECU send it
    t: int
    can_id: int
    data: bytes

    def line(self) -> str:
        return f"{self.rec + 1} {self.t} {self.can_id:03X}#{self.data.hex().upper()}"


@dataclass
class Run:
    sent: list[Sent]
    summary: dict[str, int]

    kinds: list[str] = field(default_factory=list)  #: the script's record kinds

    def commands(self) -> list[tuple[int, codec.Command]]:
        return [(s.t, codec.unpack_command(s.data)) for s in self.sent if s.can_id == CMD_ID]

    def answers(self) -> list[tuple[int, codec.Command]]:
        """The commands sent for a received frame (not by a tick)."""
        return [(s.t, codec.unpack_command(s.data)) for s in self.sent
                if s.can_id == CMD_ID and self.kinds[s.rec] == "F"]

    def statuses(self) -> list[tuple[int, codec.Status]]:
        return [(s.t, codec.unpack_status(s.data)) for s in self.sent if s.can_id == STATUS_ID]

    def first(self, mode: Mode, after: int = -1) -> int:
        return next(t for t, c in self.commands() if c.mode is mode and t > after)


def run_c(exe: Path, script: Script, args: list[str]) -> Run:
    text = "".join(r.line() + "\n" for r in script.recs)
    proc = subprocess.run([str(exe), *args], input=text, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    m = SUMMARY.fullmatch(lines[-1])
    assert m is not None, lines[-1]
    sent = []
    for ln in lines[:-1]:
        n, t, f = ln.split()
        ident, hexdata = f.split("#")
        sent.append(Sent(int(n) - 1, int(t), int(ident, 16), bytes.fromhex(hexdata)))
    keys = ("rx", "tx", "samples", "bad", "mode", "cmds")
    return Run(sent, dict(zip(keys, map(int, m.groups()))), [r.kind for r in script.recs])


def run_python(law: EcuLaw, cfg: WatchdogConfig, script: Script) -> Run:
    channel = f"ecu-core-{uuid.uuid4().hex[:12]}"
    with can.Bus(interface="virtual", channel=channel) as ecu_bus, \
            can.Bus(interface="virtual", channel=channel) as peer:
        ecu = EcuNode(ecu_bus, law, cfg)
        sent: list[Sent] = []
        for i, r in enumerate(script.recs):
            if r.kind == "S":
                ecu.start(r.t)
            elif r.kind == "T":
                ecu.timers(r.t)
            else:
                ext = r.can_id & 0x80000000 != 0
                ecu.handle_at(can.Message(arbitration_id=r.can_id & (0x1FFFFFFF if ext else 0x7FF),
                                          is_extended_id=ext, is_remote_frame=r.can_id & 0x40000000 != 0,
                                          data=r.data, dlc=len(r.data)), r.t)
            while (m := peer.recv(0.0)) is not None:
                sent.append(Sent(i, r.t, m.arbitration_id, bytes(m.data)))
        rx = sum(r.kind == "F" for r in script.recs)
        return Run(sent, {"rx": rx, "tx": ecu.stats.tx, "samples": ecu.samples, "bad": ecu.bad,
                          "mode": int(ecu.mode), "cmds": ecu.cmd_tx}, [r.kind for r in script.recs])


def assert_same(c: Run, py: Run) -> None:
    """Identical frames (bytes, in order, at the same call) and counters."""
    for i, (a, b) in enumerate(zip(c.sent, py.sent)):
        assert a == b, (f"frame {i} differs: C {a.line()} vs Python {b.line()}; before: "
                        f"{[s.line() for s in c.sent[max(0, i - 3):i]]}")
    assert len(c.sent) == len(py.sent), f"C sent {len(c.sent)} frames, Python {len(py.sent)}"
    assert c.summary == py.summary


@dataclass(frozen=True)
class Binding:
    exe: str
    law: Callable[[], EcuLaw]


BINDINGS = {"passthrough": Binding("ecu_replay", lambda: passthrough),
            "fowt_q": Binding("ecu_replay_fowt_q", lambda: GeneratedStep("q"))}
#: the float bindings too, in lockstep (the watchdog does not depend on the format)
FLOAT_BINDINGS = {f"fowt_{f}": Binding(f"ecu_replay_fowt_{f}", lambda f=f: GeneratedStep(f)) for f in ("f32", "f64")}


def both(programs: dict[str, Path], binding: str, script: Script,
         cfg: WatchdogConfig | None) -> Run:
    """Run the script through the C core and EcuNode; assert equality; the C run.

    ``cfg`` None: the C program on its own defaults (no options), Python on WatchdogConfig().
    """
    b = (BINDINGS | FLOAT_BINDINGS)[binding]
    c = run_c(programs[b.exe], script, [] if cfg is None else cfg.args())
    py = run_python(b.law(), cfg or WatchdogConfig(), script)
    assert_same(c, py)
    assert c.summary["rx"] == sum(r.kind == "F" for r in script.recs)
    return c


def lockstep(n: int, period: int = 10, t0: int = 0) -> Script:
    s = Script().start(t0)
    for k in range(n):
        s.sample(t0 + (k + 1) * period)
    return s


# ---- the cases ------------------------------------------------------------------------------

@pytest.mark.parametrize("binding", sorted(BINDINGS | FLOAT_BINDINGS))
def test_lockstep(programs: dict[str, Path], binding: str) -> None:
    n = 300
    run = both(programs, binding, lockstep(n), WatchdogConfig())
    cmds = run.commands()
    assert [c.seq for _, c in cmds] == list(range(n))
    assert all(c.mode is Mode.NORMAL for _, c in cmds)
    if binding == "passthrough":
        assert [c.pitch_cmd_deg for _, c in cmds] == [sensor_raws(k)["BLADE_PITCH"] / 4096 for k in range(n)]
    else:
        assert len({c.pitch_cmd_deg for _, c in cmds}) > 50  # the controller moves
        if layout(shipped(DEFAULT_FOWT_SPEC)).weights:
            assert any(st.w_norm > 0 for _, st in run.statuses())
        else:  # the default law has no network: |w| reads 0
            assert all(st.w_norm == 0 for _, st in run.statuses()) and run.statuses()
    hb = [s for s in run.sent if s.can_id == HB_ID]
    assert [s.t for s in hb] == list(range(10, n * 10 + 1, HEARTBEAT_MS))  # the first timers call, then every 100 ms
    assert run.summary == {"rx": 2 * n, "tx": 2 * n + len(hb), "samples": n, "bad": 0,
                           "mode": int(Mode.NORMAL), "cmds": n}


def test_lockstep_against_the_bit_true_reference(programs: dict[str, Path]) -> None:
    """The C core + C controller against EcuNode + the Python reference of the q controller."""
    script = lockstep(25)
    c = run_c(programs["ecu_replay_fowt_q"], script, WatchdogConfig().args())
    assert_same(c, run_python(GeneratedStep("q", impl="python"), WatchdogConfig(), script))


def _timeout_script(cfg: WatchdogConfig, n_good: int, quiet_ms: int, n_back: int) -> tuple[Script, int]:
    """n_good samples, then no frames for quiet_ms (the timers at every tick), then n_back samples."""
    s = lockstep(n_good, cfg.period_ms)
    t_last = n_good * cfg.period_ms
    s.quiet(t_last + cfg.period_ms, t_last + quiet_ms, every=cfg.period_ms)
    t = t_last + quiet_ms
    for _ in range(n_back):
        s.sample(t)
        t += cfg.period_ms
    return s, t_last


@pytest.mark.parametrize("binding", sorted(BINDINGS))
@pytest.mark.parametrize("cfg", [WatchdogConfig(), WatchdogConfig(period_ms=10, timeout_ms=95, hold_ms=333,
                                                                  rate_dps=37.5, recover_n=5)],
                         ids=["documented", "odd-times"])
def test_timeout_hold_ramp_safe_recover(programs: dict[str, Path], binding: str, cfg: WatchdogConfig) -> None:
    held_deg_guess = 20.0
    quiet = cfg.timeout_ms + cfg.hold_ms + int(1000 * abs(90 - held_deg_guess) / cfg.rate_dps) + 2000
    script, t_good = _timeout_script(cfg, 40, quiet, cfg.recover_n + 3)
    run = both(programs, binding, script, cfg)
    p = cfg.period_ms
    t_hold = run.first(Mode.HOLD)
    t_ramp = run.first(Mode.RAMP_TO_SAFE)
    t_safe = run.first(Mode.SAFE)
    # HOLD at the first tick strictly after the timeout, RAMP at the first tick hold_ms later
    assert t_good + cfg.timeout_ms < t_hold <= t_good + cfg.timeout_ms + p
    assert t_hold + cfg.hold_ms <= t_ramp < t_hold + cfg.hold_ms + p
    cmds = run.commands()
    held = [c for t, c in cmds if c.mode is Mode.HOLD]
    assert {c.pitch_cmd_deg for c in held} == {cmds[39][1].pitch_cmd_deg}  # the last good command
    assert all(c.seq == 39 for c in held)  # SEQ of the last good sample
    assert len(held) == (t_ramp - t_hold) // p  # a command every tick
    step = cfg.ramp_step_raw
    gap = CMD.safe_raw - round_half_up(held[0].pitch_cmd_deg, CMD.frac)
    n_ramp = math.ceil(abs(gap) / step)
    assert t_safe == t_ramp + (n_ramp - 1) * p  # one step per tick, the last one lands on 90 deg
    assert (t_safe - t_good) / 1000 <= cfg.safe_bound_s(held[0].pitch_cmd_deg)
    ramp = [round_half_up(c.pitch_cmd_deg, CMD.frac) for t, c in cmds if t_ramp <= t < t_safe]
    assert all(b - a == step for a, b in zip(ramp, ramp[1:]))
    assert [t for t, c in cmds if c.mode is Mode.NORMAL][:40] == [10 * (k + 1) for k in range(40)]
    timeouts = [t for t, st in run.statuses() if st.faults & Fault.TIMEOUT]
    assert timeouts == [t_hold]  # latched once, reported with the first HOLD status
    # data back: recover_n - 1 answers with the fallback (SAFE, 90 deg), then NORMAL
    back = [c for t, c in run.answers() if t >= t_good + quiet]
    assert [c.mode for c in back[:cfg.recover_n - 1]] == [Mode.SAFE] * (cfg.recover_n - 1)
    assert all(c.pitch_cmd_deg == 90.0 for c in back[:cfg.recover_n - 1])
    assert back[cfg.recover_n - 1].mode is Mode.NORMAL and back[-1].mode is Mode.NORMAL
    assert run.summary["mode"] == int(Mode.NORMAL)


def test_a_bad_sample_during_recovery_restarts_the_count(programs: dict[str, Path]) -> None:
    cfg = WatchdogConfig(timeout_ms=50, hold_ms=30, rate_dps=100.0, recover_n=4)
    s = lockstep(10)
    s.quiet(101, 2000, every=5)
    t = 2000
    for k in range(10):
        if k == 2:
            s.half(t, A_ID).half(t, B_ID, mutate=flip(5, 3))  # bad CRC: the run of good ones restarts
            s.next_sample()
            s.tick(t)
        else:
            s.sample(t)
        t += 10
    run = both(programs, "passthrough", s, cfg)
    modes = [c.mode for tt, c in run.answers() if tt >= 2000]
    # good, good, bad (SAFE, CRC), then 4 good ones: 3 more SAFE, the 4th NORMAL
    assert modes[:6] == [Mode.SAFE] * 6 and modes[6] is Mode.NORMAL, modes


def test_e2e_faults(programs: dict[str, Path]) -> None:
    """CRC errors, wrong lengths, alive repeats and jumps, stale and half samples, foreign IDs:
    the fault bits each one sets and the mode of the answer, besides C == Python."""
    cfg = WatchdogConfig(recover_n=2)
    s = lockstep(20)
    t = 210
    C, R, J, S, N = Fault.CRC, Fault.ALIVE_REPEAT, Fault.ALIVE_JUMP, Fault.STALE, Fault.NONE
    H, OK = Mode.HOLD, Mode.NORMAL
    # name, frames, fault bits reported, the answers' modes (a bad A is answered at once)
    cases: list[tuple[str, Callable[[int], object], Fault, list[Mode]]] = [
        ("crc A", lambda t: s.half(t, A_ID, mutate=flip(3, 0)).half(t, B_ID), C | S, [H, H]),
        ("crc B", lambda t: s.half(t, A_ID).half(t, B_ID, mutate=flip(7, 7)), C, [H]),
        ("crc byte", lambda t: s.half(t, A_ID, mutate=flip(0, 4)).half(t, B_ID), C | S, [H, H]),
        ("short A", lambda t: s.half(t, A_ID, mutate=lambda d: d.__delitem__(slice(7, None))).half(t, B_ID),
         C | S, [H, H]),
        ("long B", lambda t: s.half(t, A_ID).half(t, B_ID, mutate=lambda d: d.append(0)), C, [H]),
        ("repeat A", lambda t: s.half(t, A_ID, alive=(s.alive[A_ID] - 1) % 16).half(t, B_ID), R | S, [H, H]),
        ("repeat B", lambda t: s.half(t, A_ID).half(t, B_ID, alive=(s.alive[B_ID] - 1) % 16), R, [H]),
        ("jump A", lambda t: s.half(t, A_ID, alive=(s.alive[A_ID] + 3) % 16).half(t, B_ID), J, [OK]),
        ("jump B", lambda t: s.half(t, A_ID).half(t, B_ID, alive=(s.alive[B_ID] + 5) % 16), J, [OK]),
        ("stale seq", lambda t: s.half(t, A_ID, seq=(s.seq - 1) % 4096).half(t, B_ID, seq=(s.seq - 1) % 4096),
         S, [H]),
        ("B only", lambda t: s.half(t, B_ID), S, [H]),
        ("A only", lambda t: s.half(t, A_ID), N, []),
        ("seq mismatch", lambda t: s.half(t, A_ID).half(t, B_ID, seq=(s.seq + 7) % 4096), S, [H]),
        ("A twice", lambda t: s.half(t, A_ID).half(t, A_ID).half(t, B_ID), N, [OK]),
        ("extended id", lambda t: s.raw(t, A_ID | 0x80000000, bytes(8)).half(t, A_ID).half(t, B_ID), N, [OK]),
        ("remote id", lambda t: s.raw(t, B_ID | 0x40000000, b"").half(t, A_ID).half(t, B_ID), N, [OK]),
        ("foreign id", lambda t: s.raw(t, 0x000, bytes(8)).raw(t, CMD_ID, bytes(8)).half(t, A_ID).half(t, B_ID),
         N, [OK]),
        ("empty A", lambda t: s.raw(t, A_ID, b"").half(t, A_ID).half(t, B_ID), C, [H, H]),
    ]
    spans = []
    for _, make, _, _ in cases:
        first = len(s.recs)
        make(t)
        s.next_sample()
        s.tick(t)
        spans.append((first, len(s.recs)))
        for _ in range(3):  # good samples between the cases: back to NORMAL
            t += 10
            s.sample(t)
        t += 10
    run = both(programs, "passthrough", s, cfg)
    for (name, _, fault, modes), (lo, hi) in zip(cases, spans):
        got = [codec.unpack_status(x.data).faults for x in run.sent if x.can_id == STATUS_ID and lo <= x.rec < hi]
        union = Fault.NONE
        for f in got:
            union |= f
        assert union == fault, f"{name}: faults {union!r}, expected {fault!r}"
        answers = [codec.unpack_command(x.data).mode for x in run.sent
                   if x.can_id == CMD_ID and lo <= x.rec < hi and run.kinds[x.rec] == "F"]
        assert answers == modes, f"{name}: answers {answers}, expected {modes}"
    assert run.summary["mode"] == int(Mode.NORMAL)


def test_out_of_range_signals(programs: dict[str, Path]) -> None:
    """Each sensor signal just inside (good) and just outside (bad) its DBC range."""
    s = lockstep(5)
    t = 60
    expect: list[bool] = []
    for _, msg, sig in codec.SENSOR_SIGNALS:
        sg = codec.message(msg).get_signal_by_name(sig)
        k = codec.scale_bits(msg, sig)
        lo, hi = round_half_up(float(sg.minimum), k), round_half_up(float(sg.maximum), k)
        bits = range(-(1 << (sg.length - 1)), 1 << (sg.length - 1)) if sg.is_signed else range(1 << sg.length)
        for raw in (lo, hi, hi + 1, lo - 1):
            if raw not in bits:
                continue  # not representable in the frame
            ok = lo <= raw <= hi
            r = dict(sensor_raws(s.k), **{sig: raw})
            s.sample(t, r)
            expect.append(ok)
            t += 10
            for _ in range(3):
                s.sample(t)
                t += 10
    run = both(programs, "passthrough", s, WatchdogConfig())
    ranged = [st for _, st in run.statuses() if st.faults & Fault.OUT_OF_RANGE]
    assert len(ranged) == expect.count(False) >= 7
    assert run.summary["bad"] == expect.count(False)
    at_limit = [c.mode for _, c in run.answers()][5::4]  # each limit sample is followed by 3 good ones
    assert at_limit == [Mode.NORMAL if ok else Mode.HOLD for ok in expect]


def test_bad_frames_before_the_first_good_sample_feather_at_once(programs: dict[str, Path]) -> None:
    s = Script().start(0).quiet(0, 50)
    s.half(50, A_ID, mutate=flip(4, 1)).half(50, B_ID)
    s.next_sample()
    s.tick(50)
    s.quiet(51, 100)
    for k in range(5):
        s.sample(100 + 10 * k)
    run = both(programs, "fowt_q", s, WatchdogConfig())
    cmds = run.commands()
    assert cmds[0][1].mode is Mode.SAFE and cmds[0][1].pitch_cmd_deg == 90.0 and cmds[0][0] == 50
    assert [c.mode for t, c in run.answers() if t >= 100][:3] == [Mode.SAFE, Mode.SAFE, Mode.NORMAL]


def test_wait_first_off_arms_the_watchdog_at_power_up(programs: dict[str, Path]) -> None:
    cfg = WatchdogConfig(wait_first=False)
    run = both(programs, "passthrough", Script().start(0).quiet(0, 400), cfg)
    safe = run.commands()
    assert safe and all(c.mode is Mode.SAFE and c.pitch_cmd_deg == 90.0 for _, c in safe)
    assert cfg.timeout_ms < safe[0][0] <= cfg.timeout_ms + cfg.period_ms  # INIT -> SAFE at the timeout tick


def test_the_c_defaults_are_the_python_defaults(programs: dict[str, Path]) -> None:
    """No options to the C program, WatchdogConfig() in Python: start-up silence (wait_first),
    a timeout through HOLD, the ramp and SAFE, and the recovery give the same frames."""
    wd = WatchdogConfig()
    s = Script().start(0).quiet(0, 3 * wd.timeout_ms)  # before the first sample: no timeout
    t = 3 * wd.timeout_ms
    for _ in range(30):
        s.sample(t)
        t += wd.period_ms
    quiet = wd.timeout_ms + wd.hold_ms + int(1000 * 90 / wd.rate_dps) + 500
    s.quiet(t, t + quiet, every=wd.period_ms)
    t += quiet
    for _ in range(wd.recover_n + 2):
        s.sample(t)
        t += wd.period_ms
    for binding in ("passthrough", "fowt_q"):
        run = both(programs, binding, s, None)
        cmds = run.commands()
        assert cmds[0][0] == 3 * wd.timeout_ms and cmds[0][1].mode is Mode.NORMAL
        t_good = cmds[29][0]
        assert t_good + wd.timeout_ms < run.first(Mode.HOLD) <= t_good + wd.timeout_ms + wd.period_ms
        assert run.first(Mode.RAMP_TO_SAFE) - run.first(Mode.HOLD) == wd.hold_ms
        assert run.summary["mode"] == int(Mode.NORMAL)


def _random_script(seed: int, n: int) -> Script:
    """Everything at once, seeded: losses, corruptions, repeats, reordering, gaps, junk."""
    rng = random.Random(seed)
    s = Script().start(0)
    t = 0
    for _ in range(n):
        t += rng.choice((10, 10, 10, 10, 3, 17, 1))
        r = rng.random()
        if r < 0.55:
            s.sample(t, tick=False)
        elif r < 0.65:
            s.half(t, rng.choice((A_ID, B_ID)))
        elif r < 0.72:
            s.half(t, A_ID, mutate=flip(rng.randrange(8), rng.randrange(8))).half(t, B_ID)
            s.next_sample()
        elif r < 0.77:
            s.half(t, A_ID, alive=rng.randrange(16)).half(t, B_ID, alive=rng.randrange(16))
            s.next_sample()
        elif r < 0.82:
            s.half(t, B_ID).half(t, A_ID)  # reordered
            s.next_sample()
        elif r < 0.86:
            raws = dict(sensor_raws(s.k), ROTOR_SPEED=rng.randrange(1 << 21))
            s.sample(t, raws, tick=False)
        elif r < 0.90:
            s.raw(t, rng.choice((A_ID, B_ID, 0x7FF, 0x123)), bytes(rng.randrange(256) for _ in range(rng.randrange(9))))
        elif r < 0.95:
            gap = rng.randrange(50, 1500)
            s.quiet(t, t + gap, every=rng.choice((3, 10)))
            t += gap
        else:
            s.seq = rng.randrange(4096)
        s.tick(t)
    return s


@pytest.mark.parametrize("binding", sorted(BINDINGS))
def test_random_mix_of_everything(programs: dict[str, Path], binding: str) -> None:
    cfg = WatchdogConfig(timeout_ms=60, hold_ms=120, rate_dps=60.0, recover_n=3)
    run = both(programs, binding, _random_script(20240611, 800), cfg)
    modes = {c.mode for _, c in run.commands()}
    assert modes == set(Mode) - {Mode.INIT}, modes  # every path was taken
    assert all(-5 <= c.pitch_cmd_deg <= 95 for _, c in run.commands())


def test_replay_rejects_a_malformed_record(programs: dict[str, Path]) -> None:
    proc = subprocess.run([str(programs["ecu_replay"])], input="S 0\nF 10 110#zz\n",
                          capture_output=True, text=True, timeout=10)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "line 2" in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["-p", "0"], "expected -p 1..60000"), (["-T", "abc"], "-T abc: expected an integer"),
    (["-r", "101"], "(0, 100] deg/s"), (["-R", "0"], "-R 1..1000"), (["-w", "2"], "-w 0|1"),
    (["-p", "10", "extra"], "unexpected argument extra")])
def test_ecu_program_options_are_one_line_and_exit_2(programs: dict[str, Path], args: list[str],
                                                     message: str) -> None:
    proc = subprocess.run([str(programs["ecu_fowt_q"]), *args], capture_output=True, text=True, timeout=10)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr


def test_watchdog_config_limits_are_the_c_limits() -> None:
    from can_bridge import gen_ecu
    h = gen_ecu.render(shipped(DEFAULT_FOWT_SPEC))["ecu_ctrl.h"]
    for key in ("MAX_PERIOD_MS", "MAX_TIME_MS", "MAX_RECOVER_N"):
        assert f"#define ECU_{key} {getattr(WatchdogConfig, key)} " in h
    assert f"#define ECU_HEARTBEAT_MS {HEARTBEAT_MS} " in h
    with pytest.raises(ValueError):
        WatchdogConfig(period_ms=WatchdogConfig.MAX_PERIOD_MS + 1)
    with pytest.raises(ValueError):
        WatchdogConfig(recover_n=0)



# ---- the controller's fault flag and the state guard (issue 12 items 1-2) -----------------------

def fault_raws(k: int) -> dict[str, int]:
    """Sample k with the platform pitch in the pass-through's fault band: IN_FAULT raised."""
    lo, hi = PASSTHROUGH_FAULT_DEG
    return dict(sensor_raws(k), PLATFORM_PITCH=round_half_up((lo + hi) / 2, codec.scale_bits(codec.SENSORS_B,
                                                                                            "PLATFORM_PITCH")))


@pytest.mark.parametrize("cfg", [WatchdogConfig(), WatchdogConfig(hold_ms=120, rate_dps=50.0, recover_n=4)],
                         ids=["documented", "short"])
def test_in_fault_holds_ramps_to_safe_and_recovers(programs: dict[str, Path], cfg: WatchdogConfig) -> None:
    """Samples keep arriving, but the controller reports IN_FAULT: the ECU answers as after a
    timeout (HOLD the last good command for hold_ms, ramp at rate_dps, SAFE), the status frames
    say FAULT_OUT_OF_RANGE with IN_FAULT in CTRL_FLAGS; valid samples bring it back after
    recover_n. C == Python frame for frame."""
    p = cfg.period_ms
    n_good = 40
    s = lockstep(n_good, p)
    t = n_good * p
    k_bp = codec.scale_bits(codec.SENSORS_B, "BLADE_PITCH")
    held_raw = round_half_up(sensor_raws(n_good - 1)["BLADE_PITCH"] / (1 << k_bp), CMD.frac)
    n_ramp = math.ceil(abs(CMD.safe_raw - held_raw) / cfg.ramp_step_raw)
    n_fault = (cfg.hold_ms + (n_ramp + 5) * p) // p
    for _ in range(n_fault):
        t += p
        s.sample(t, fault_raws(s.k))
    t_back = t + p
    for _ in range(cfg.recover_n + 3):
        t += p
        s.sample(t)
    run = both(programs, "passthrough", s, cfg)
    t_fault = (n_good + 1) * p
    cmds = run.commands()
    assert [c.mode for tt, c in cmds if tt < t_fault] == [Mode.NORMAL] * n_good
    t_hold, t_ramp, t_safe = run.first(Mode.HOLD), run.first(Mode.RAMP_TO_SAFE), run.first(Mode.SAFE)
    assert t_hold == t_fault  # the first sample in fault is answered with HOLD
    held = [c for tt, c in cmds if c.mode is Mode.HOLD]
    assert {round_half_up(c.pitch_cmd_deg, CMD.frac) for c in held} == {held_raw}  # the last good command
    assert t_hold + cfg.hold_ms <= t_ramp < t_hold + cfg.hold_ms + p
    # bounded rate: the command moves by at most one ramp step per tick, and lands on SAFE in time
    traj = [(tt, round_half_up(c.pitch_cmd_deg, CMD.frac)) for tt, c in cmds if t_hold <= tt <= t_safe]
    for (ta, a), (tb, b) in zip(traj, traj[1:]):
        assert abs(b - a) <= cfg.ramp_step_raw * max(1, (tb - ta) // p), (ta, tb, a, b)
    assert traj[-1][1] == CMD.safe_raw
    assert t_safe == t_ramp + (n_ramp - 1) * p
    assert (t_safe - t_hold) / 1000 <= cfg.safe_bound_s(held[0].pitch_cmd_deg) - cfg.timeout_ms / 1000
    faulted = [st for tt, st in run.statuses() if t_fault <= tt < t_back and st.faults & Fault.OUT_OF_RANGE]
    assert faulted and all(st.ctrl_flags & in_fault_flag() for st in faulted)
    # valid samples: recover_n - 1 answered with the fallback (SAFE), then NORMAL
    back = [c for tt, c in run.answers() if tt >= t_back]
    assert [c.mode for c in back[:cfg.recover_n - 1]] == [Mode.SAFE] * (cfg.recover_n - 1)
    assert back[cfg.recover_n - 1].mode is Mode.NORMAL and back[-1].mode is Mode.NORMAL
    assert run.summary["bad"] == n_fault and run.summary["mode"] == int(Mode.NORMAL)


class RawEntry:
    """GeneratedStep driven through step_raw (the raw bus integers the SIL's ECU node passes)
    with __call__'s signature."""

    def __init__(self, step: GeneratedStep) -> None:
        self.step, self.law = step, step.law
        self.rows = bus_map(shipped(DEFAULT_FOWT_SPEC)).inputs

    def __call__(self, s: Sensors) -> tuple[int | None, int]:
        return self.step.step_raw({i.signal: round_half_up(getattr(s, i.measurement), i.frac) for i in self.rows})


@pytest.mark.parametrize("entry", ["call", "step_raw"])
@pytest.mark.parametrize("fmt", ["f64", "f32", "q"])
@pytest.mark.parametrize("impl", ["c", "python"])
def test_generated_step_resets_a_corrupted_state(fmt: str, impl: str, entry: str) -> None:
    """GeneratedStep (the binding's twin): a state check_state refuses (a member NaN / at the
    type's maximum, as corrupted RAM) gives no command, counts a reset and starts afresh: the
    next commands equal a fresh controller's; through both entries."""
    step, fresh = GeneratedStep(fmt, impl), GeneratedStep(fmt, impl)
    law = RawEntry(step) if entry == "step_raw" else step
    samples = [Sensors(k, 12.1 + 0.25 * k, 1.0, 0.5, 8.0) for k in range(6)]
    for s_ in samples[:4]:
        assert law(s_)[0] is not None
    name = "beta_ref"
    bad = 2**31 - 1 if fmt == "q" else float("nan")
    if impl == "c":
        setattr(step.law.c_state, name, bad)
    else:
        step.law.state[name][0] = bad
    assert step.law.check_state() != 0 and step.law.state_name(step.law.check_state()) == name
    assert law(samples[4]) == (None, 0) and step.state_resets == 1
    assert step.law.check_state() == 0
    assert law(samples[5]) == fresh(samples[5])


GUARD_DRIVER = r"""
#include <stdio.h>
#include <string.h>
#include "ecu_ctrl.h"
#include "fowt_hosmc.h"

/* the binding's context as ecu_ctrl_fowt_<t>.c lays it out: params, state, outputs */
typedef struct { fowt_hosmc_params_%(f)s_t p; fowt_hosmc_state_%(f)s_t s; fowt_hosmc_output_%(f)s_t out; } mirror_t;

int main(void)
{
    const ecu_controller_t *c = &ECU_CONTROLLER;
    mirror_t *m = (mirror_t *)c->ctx;
    fowt_hosmc_state_%(f)s_t fresh;
    sensors_t s;
    int32_t raw = 0;
    uint32_t fl = 0u;
    int k;
    if (c->init(c->ctx) != 0) { return 3; }
    fresh = m->s;
    memset(&s, 0, sizeof s);
    s.rotor_speed_raw = 12u << 16; s.blade_pitch_raw = 8 << 12; s.platform_pitch_rate_raw = 1 << 13;
    s.rotor_speed_rpm = 12.0f; s.blade_pitch_deg = 8.0f; s.platform_pitch_rate_deg_s = 0.5f;
    for (k = 0; k < 4; k++) { printf("%%d\n", c->step_raw(c->ctx, &s, &raw, &fl)); }
    printf("%%d\n", memcmp(&m->s, &fresh, sizeof fresh) != 0); /* the state moved */
    m->s.beta_ref = %(bad)s;
    printf("%%d\n", c->step_raw(c->ctx, &s, &raw, &fl)); /* refused: no command */
    printf("%%d\n", memcmp(&m->s, &fresh, sizeof fresh) == 0); /* and reset */
    printf("%%d\n", c->step_raw(c->ctx, &s, &raw, &fl));
    return 0;
}
"""


@pytest.mark.parametrize("fmt", ["f64", "f32", "q"])
def test_c_binding_guards_the_controller_state(fmt: str, tmp_path: Path) -> None:
    """ecu_ctrl_fowt_<t>.c itself: a corrupted pitch reference (q: INT32_MAX, float: NaN) gives
    no command (-1) and the controller state is back at init's; the next step runs again."""
    from codegen.controller import DEFAULT_FOWT_SPEC
    from codegen.toolchain import compile_c

    gen = Path(__file__).resolve().parents[1] / "generated_c"
    law = gen / Path(DEFAULT_FOWT_SPEC).stem
    bad = {"q": "INT32_MAX", "f64": "(0.0 / 0.0)", "f32": "(0.0f / 0.0f)"}[fmt]
    src = tmp_path / "guard.c"
    src.write_text(GUARD_DRIVER % {"f": fmt, "bad": bad})
    exe = compile_c([src, gen / "ecu" / f"ecu_ctrl_fowt_{fmt}.c", law / f"fowt_hosmc_{fmt}.c"], tmp_path / "guard",
                    include=[gen / "ecu", law])
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["0", "0", "0", "0", "1", "-1", "1", "0"], out
