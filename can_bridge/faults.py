"""Fault injection on the transmit path of a python-can bus, seeded and accounted for.

SPEC is a comma-separated list of ``KEY=VALUE``::

    loss=0.1,delay=0.02,dup=0.05,reorder=0.05,bitflip=0.01,silence=100-130,babble=0.5,seed=7

========  =====================================================================================
key       effect on each frame sent through the wrapper
========  =====================================================================================
loss      probability that the frame is dropped
delay     seconds the frame is held before it reaches the bus (released by later send/recv)
dup       probability that the frame is sent twice
reorder   probability that the frame is held back and sent right after the next frame
bitflip   probability that one random data bit is flipped (the CRC then no longer matches)
silence   ``A-B``: frames number A..B-1 (0-based, counted at the wrapper) are dropped;
          ``A s-B s`` with an ``s`` suffix (``1.0s-1.3s``): seconds on the injector clock
silence_every  ``P`` (frames) or ``Ps`` (seconds, the unit of ``silence``): the silence repeats,
          windows [A + nP, B + nP) for n = 0, 1, ...; P must exceed B - A (the data returns)
babble    probability that a babbling node follows the frame with ``babble_burst`` junk frames
          at ``babble_id`` (default 0x000, the highest priority)
babble_burst  frames per babble burst (default 8);  babble_id  their 11-bit ID
seed      RNG seed (default 0): the same spec and traffic give the same faults
========  =====================================================================================

Faults are applied in this order: silence, loss, bitflip, reorder, delay, dup, babble. Every
decision is recorded in :attr:`FaultInjector.events` and counted in :attr:`FaultInjector.counts`,
so a test can account for every frame (none silently lost).
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import can

KNOWN = ("loss", "delay", "dup", "reorder", "bitflip", "silence", "silence_every", "babble",
         "babble_burst", "babble_id", "seed")


class FaultSpecError(ValueError):
    """A fault spec that cannot be parsed; the message names the key."""


@dataclass(frozen=True)
class FaultSpec:
    """Parsed fault configuration (all faults off by default)."""

    loss: float = 0.0
    delay: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    bitflip: float = 0.0
    silence: tuple[float, float] | None = None
    silence_in_seconds: bool = False
    silence_every: float | None = None  #: period of the silence windows (silence's unit)
    babble: float = 0.0
    babble_burst: int = 8
    babble_id: int = 0x000
    seed: int = 0

    @property
    def active(self) -> bool:
        return self != replace(FaultSpec(), seed=self.seed)


def _prob(key: str, text: str) -> float:
    try:
        p = float(text)
    except ValueError:
        p = -1.0
    if not 0.0 <= p <= 1.0:
        raise FaultSpecError(f"fault spec: {key}={text!r} is not a probability in [0, 1]")
    return p


def parse_fault_spec(spec: str) -> FaultSpec:
    """Parse SPEC (see module doc); an empty string means no faults."""
    values: dict[str, Any] = {}
    for item in filter(None, (p.strip() for p in spec.split(","))):
        key, eq, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if key not in KNOWN:
            raise FaultSpecError(f"fault spec: unknown key {key!r} (known: {', '.join(KNOWN)})")
        if not eq or not text:
            raise FaultSpecError(f"fault spec: {key} needs a value ({key}=...)")
        if key in values:
            raise FaultSpecError(f"fault spec: {key} given twice")
        if key in ("loss", "dup", "reorder", "bitflip", "babble"):
            values[key] = _prob(key, text)
        elif key == "delay":
            try:
                values[key] = float(text)
            except ValueError:
                values[key] = -1.0
            if not 0.0 <= values[key] <= 60.0:
                raise FaultSpecError(f"fault spec: delay={text!r} is not seconds in [0, 60]")
        elif key == "silence":
            lo, dash, hi = text.partition("-")
            secs = lo.endswith("s") and hi.endswith("s")
            try:
                a, b = float(lo.rstrip("s")), float(hi.rstrip("s"))
            except ValueError:
                a = b = -1.0
            if not dash or a < 0 or b <= a or (lo.endswith("s") != hi.endswith("s")):
                raise FaultSpecError(
                    f"fault spec: silence={text!r} is not START-END (frames) or STARTs-ENDs"
                )
            values["silence"] = (a, b)
            values["silence_in_seconds"] = secs
        elif key == "silence_every":
            values[key] = text  # checked below, against silence
        else:  # integers
            try:
                n = int(text, 0)
            except ValueError:
                n = -1
            limit = {"babble_burst": 10_000, "babble_id": 0x7FF, "seed": 2**63}[key]
            if not 0 <= n <= limit or (key == "babble_burst" and n == 0):
                raise FaultSpecError(f"fault spec: {key}={text!r} is not an integer in range")
            values[key] = n
    if "silence_every" in values:
        text = values["silence_every"]
        secs = text.endswith("s")
        try:
            period = float(text.rstrip("s"))
        except ValueError:
            period = -1.0
        win = values.get("silence")
        if win is None or secs != values["silence_in_seconds"] or not period > win[1] - win[0] \
                or not math.isfinite(period):
            raise FaultSpecError(f"fault spec: silence_every={text!r} needs silence=A-B in the same unit "
                                 "and a period longer than the window")
        values["silence_every"] = period
    return FaultSpec(**values)


def format_fault_spec(spec: FaultSpec) -> str:
    """Inverse of :func:`parse_fault_spec` (only the non-default keys)."""
    default = FaultSpec()
    parts = []
    for f in fields(spec):
        v = getattr(spec, f.name)
        if f.name == "silence_in_seconds" or v == getattr(default, f.name):
            continue
        if f.name == "silence":
            u = "s" if spec.silence_in_seconds else ""
            parts.append(f"silence={v[0]:g}{u}-{v[1]:g}{u}")
        elif f.name == "silence_every":
            parts.append(f"silence_every={v:g}{'s' if spec.silence_in_seconds else ''}")
        else:
            parts.append(f"{f.name}={v}")
    return ",".join(parts)


@dataclass(frozen=True)
class FaultEvent:
    """One decision: frame number at the wrapper, what happened, and the frame's ID."""

    index: int
    kind: str  # sent, lost, silenced, flipped, reordered, delayed, duplicated, babble
    arbitration_id: int


def _copy(msg: can.Message, data: bytes | None = None) -> can.Message:
    return can.Message(
        arbitration_id=msg.arbitration_id,
        data=bytes(msg.data) if data is None else data,
        is_extended_id=msg.is_extended_id,
        is_fd=msg.is_fd,
        is_remote_frame=msg.is_remote_frame,
        dlc=msg.dlc,
    )


class FaultInjector:
    """Decides the fate of each frame; pure (no bus), so it can be tested on its own."""

    def __init__(self, spec: FaultSpec | str, clock: Callable[[], float] = time.monotonic):
        self.spec = parse_fault_spec(spec) if isinstance(spec, str) else spec
        self.clock = clock
        self.rng = random.Random(self.spec.seed)
        self.events: list[FaultEvent] = []
        self.counts: Counter[str] = Counter()
        self._index = 0
        self._held: can.Message | None = None  # reorder
        self._delayed: list[tuple[float, int, can.Message]] = []  # (due, tie, msg)
        self._tie = itertools.count()
        self._t0 = clock()

    def _note(self, index: int, kind: str, ident: int) -> None:
        self.events.append(FaultEvent(index, kind, ident))
        self.counts[kind] += 1

    def _silenced(self, index: int, now: float) -> bool:
        if self.spec.silence is None:
            return False
        a, b = self.spec.silence
        x = now - self._t0 if self.spec.silence_in_seconds else index
        if self.spec.silence_every is not None and x >= a:
            x = a + (x - a) % self.spec.silence_every
        return a <= x < b

    def silence_windows(self, until: float) -> list[tuple[float, float]]:
        """The silence windows [start, end) that begin before ``until`` (the silence's unit;
        seconds from the injector's start, or frame numbers)."""
        if self.spec.silence is None:
            return []
        a, b = self.spec.silence
        p = self.spec.silence_every
        out = []
        while a < until:
            out.append((a, b))
            if p is None:
                break
            a, b = a + p, b + p
        return out

    def process(self, msg: can.Message) -> list[can.Message]:
        """Frames to put on the bus now for one frame sent (delayed ones come from :meth:`due`)."""
        s, rng, now = self.spec, self.rng, self.clock()
        index, self._index = self._index, self._index + 1
        ident = msg.arbitration_id
        # Draw every random number every time, so one fault's rate doesn't shift the others.
        r_loss, r_flip, r_reorder, r_dup, r_babble = (rng.random() for _ in range(5))
        bit = rng.randrange(max(1, 8 * len(msg.data)))
        if self._silenced(index, now):
            self._note(index, "silenced", ident)
            return self._release_held([])
        if r_loss < s.loss:
            self._note(index, "lost", ident)
            return self._release_held([])
        out = _copy(msg)
        if r_flip < s.bitflip and len(msg.data):
            data = bytearray(msg.data)
            data[bit // 8] ^= 1 << (bit % 8)
            out = _copy(msg, bytes(data))
            self._note(index, "flipped", ident)
        if r_reorder < s.reorder and self._held is None:
            self._held = out
            self._note(index, "reordered", ident)
            return []
        frames = [out, _copy(out)] if r_dup < s.dup else [out]
        if len(frames) == 2:
            self._note(index, "duplicated", ident)
        frames = self._release_held(frames)
        if r_babble < s.babble:
            for _ in range(s.babble_burst):
                junk = bytes(rng.randrange(256) for _ in range(8))
                frames.append(can.Message(arbitration_id=s.babble_id, data=junk,
                                          is_extended_id=False))
                self._note(index, "babble", s.babble_id)
        if s.delay > 0:
            for f in frames:
                heapq.heappush(self._delayed, (now + s.delay, next(self._tie), f))
                self._note(index, "delayed", f.arbitration_id)
            return []
        for f in frames:
            self._note(index, "sent", f.arbitration_id)
        return frames

    def _release_held(self, frames: list[can.Message]) -> list[can.Message]:
        # a held (reordered) frame goes out right after the next frame that gets through
        if self._held is not None and frames:
            frames = [*frames, self._held]
            self._held = None
        return frames

    def due(self) -> list[can.Message]:
        """Delayed frames whose time has come."""
        now, out = self.clock(), []
        while self._delayed and self._delayed[0][0] <= now:
            _, _, f = heapq.heappop(self._delayed)
            self._note(-1, "sent", f.arbitration_id)
            out.append(f)
        return out

    def next_due(self) -> float | None:
        """Clock time of the next delayed frame, or None."""
        return self._delayed[0][0] if self._delayed else None

    def pending(self) -> int:
        """Frames still held (delayed or waiting to be reordered)."""
        return len(self._delayed) + (self._held is not None)

    def pending_frames(self) -> list[can.Message]:
        """The frames still held (delayed, then the one waiting to be reordered), for accounting."""
        held = [] if self._held is None else [self._held]
        return [f for _, _, f in sorted(self._delayed)] + held

    def count(self, kind: str, arbitration_id: int) -> int:
        """How many events of ``kind`` concerned frames with ``arbitration_id``."""
        return sum(1 for e in self.events if e.kind == kind and e.arbitration_id == arbitration_id)


class FaultyBus(can.BusABC):
    """A bus wrapper that applies :class:`FaultInjector` to everything sent through it.

    Receiving is unchanged, except that ``recv`` also releases delayed frames when due. The
    wrapper does not own the inner bus: ``shutdown()`` leaves it open.
    """

    def __init__(self, inner: can.BusABC, spec: FaultSpec | str,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.inner = inner
        self.injector = FaultInjector(spec, clock)
        self.channel_info = f"faulty({inner.channel_info})"
        super().__init__(channel=self.channel_info)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        for f in self.injector.due() + self.injector.process(msg):
            self.inner.send(f, timeout)

    def flush_due(self) -> None:
        """Send the delayed frames that are due now."""
        for f in self.injector.due():
            self.inner.send(f)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        clock = self.injector.clock
        deadline = None if timeout is None else clock() + timeout
        while True:
            self.flush_due()
            wait = None if deadline is None else max(0.0, deadline - clock())
            nd = self.injector.next_due()
            if nd is not None:
                gap = max(0.0, nd - clock())
                wait = gap if wait is None else min(wait, gap)
            msg = self.inner.recv(timeout=wait)
            if msg is not None:
                return msg, False
            if deadline is not None and clock() >= deadline:
                return None, False

    def shutdown(self) -> None:
        super().shutdown()
