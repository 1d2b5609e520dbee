"""Input sequences for the input property test (issue 12 item 1): hypothesis strategies, their raw
records per format, and the input check's rule restated from the spec.

A sequence is a clean operating-region trajectory (drawn from a seed: a slow and a fast sinusoid
plus noise per input, around the operating point) with bursts of bad samples written over it:
each burst covers a run of samples and a set of inputs and cycles through one to three kinds of
bad value. The kinds, per format:

* floats: NaN (quiet, and with a drawn payload and sign), +-Inf, +-the type's largest value,
  +-(10^6 x the span) beyond the range, just beyond range + margin, exactly at range + margin,
  halfway into the margin, a negative subnormal (within the margin of a range that starts at 0);
* q (the step takes the raw integers of the input's Q format, the CAN signal's scaling): INT32_MIN,
  INT32_MAX, INT32_MIN + 1, a drawn raw value anywhere in int32, +-(10^6 x the span) saturated,
  one LSB beyond range + margin, exactly at it, halfway into the margin, one LSB outside the range.

Bursts lie in the first BURST_ZONE samples, so every sequence has a clean tail in which the
re-join is measured. Everything about the check (ranges, margins, the held value before the
first valid sample, fault_after) comes from the controller's spec, never from copies.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st

from codegen.controller import Controller
from codegen.spec import IoSignal

LENGTH = 400  #: samples per sequence (4 s at the FOWT laws' 10 ms)
BURST_ZONE = 200  #: bursts start before this sample
MAX_BURST = 60  #: longest burst (> fault_after = 10 of the shipped specs, so IN_FAULT is reached and held)
MAX_BURSTS = 4  #: bursts per sequence (they may overlap: a later one overwrites)
I32_MIN, I32_MAX = -(2**31), 2**31 - 1

FLOAT_KINDS = ("nan", "nan_payload", "inf", "-inf", "type_max", "-type_max", "huge", "-huge", "beyond", "-beyond",
               "at_margin", "-at_margin", "in_margin", "-in_margin", "neg_subnormal")
Q_KINDS = ("i32_min", "i32_max", "i32_min1", "raw_any", "huge", "-huge", "beyond", "-beyond", "at_margin",
           "-at_margin", "in_margin", "-in_margin", "lsb_out", "-lsb_out")


@dataclass(frozen=True)
class Burst:
    start: int
    length: int
    inputs: int  #: bit i: input i is bad in this burst
    kinds: tuple[str, ...]  #: cycled over the burst's samples
    payload: int  #: NaN payload / raw value for the kinds that take one


@dataclass(frozen=True)
class Sequence:
    seed: int  #: the clean trajectory's sinusoids and noise
    amplitude: float  #: 0..1 of the operating region's excursion
    bursts: tuple[Burst, ...]


def kinds(fmt: str) -> tuple[str, ...]:
    return Q_KINDS if fmt == "q" else FLOAT_KINDS


def sequences(n_inputs: int, fmt: str) -> st.SearchStrategy[Sequence]:
    """One sequence, every field drawn by hypothesis (it shrinks a failure to its simplest burst)."""
    burst = st.builds(Burst, st.integers(0, BURST_ZONE - 1), st.integers(1, MAX_BURST),
                      st.integers(1, 2**n_inputs - 1), st.lists(st.sampled_from(kinds(fmt)), min_size=1, max_size=3).map(tuple),
                      st.integers(0, 2**32 - 1))
    return st.builds(Sequence, st.integers(0, 2**32 - 1), st.floats(0.0, 1.0),
                     st.lists(burst, min_size=0, max_size=MAX_BURSTS).map(tuple))


def random_sequences(rng: np.random.Generator, n: int, n_inputs: int, fmt: str) -> list[Sequence]:
    """n sequences from the same space as :func:`sequences`, drawn by numpy (hypothesis costs about
    2 ms a sequence on this machine: a batch is a few drawn by hypothesis, the rest from its seed)."""
    ks = kinds(fmt)
    out = []
    for _ in range(n):
        bursts = tuple(Burst(int(rng.integers(0, BURST_ZONE)), int(rng.integers(1, MAX_BURST + 1)),
                             int(rng.integers(1, 2**n_inputs)), tuple(str(k) for k in rng.choice(ks, int(rng.integers(1, 4)))),
                             int(rng.integers(0, 2**32))) for _ in range(int(rng.integers(0, MAX_BURSTS + 1))))
        out.append(Sequence(int(rng.integers(0, 2**32)), float(rng.uniform()), bursts))
    return out


class Batch(list):  # type: ignore[type-arg]
    """A batch of sequences whose repr is what regenerates it (hypothesis prints a failing example)."""

    def __init__(self, drawn: list[Sequence], seed: int, size: int, n_inputs: int, fmt: str) -> None:
        super().__init__(drawn + random_sequences(np.random.default_rng(seed), size - len(drawn), n_inputs, fmt))
        self.drawn, self.seed = drawn, seed

    def __repr__(self) -> str:
        return f"Batch(drawn={self.drawn!r}, seed={self.seed}, size={len(self)})"


def batches(n_inputs: int, fmt: str, size: int) -> st.SearchStrategy[Batch]:
    """`size` sequences: one to four drawn by hypothesis, the rest by numpy from a seed hypothesis draws."""
    return st.builds(Batch, st.lists(sequences(n_inputs, fmt), min_size=1, max_size=4), st.integers(0, 2**32 - 1),
                     st.just(size), st.just(n_inputs), st.just(fmt))


def operating_region(ctrl: Controller) -> list[tuple[float, float]]:
    """(centre, largest excursion) per input of a clean trajectory: the FOWT laws near rated speed
    (speed +-10 % of rated, platform pitch rate +-2 deg/s, the measured pitch constant, drawn in the
    lower part of the pitch range: region 3's low winds); any other input around the middle of its
    range, +-20 % of its half span."""
    spec = ctrl.spec
    law = spec.region3 if spec.region3 is not None else spec.fowt
    out = []
    for s in spec.io.inputs:
        if law is not None and s.measurement == "rotor_speed_rpm":
            out.append((law.rated_rotor_speed, 0.1 * law.rated_rotor_speed))
        elif law is not None and s.measurement == "platform_pitch_rate_deg_s":
            out.append((0.0, 2.0))
        elif law is not None and s.measurement == "blade_pitch_deg":
            out.append((law.pitch_min + 12.5, 12.5))
        else:
            out.append((0.5 * (s.min + s.max), 0.1 * (s.max - s.min)))
    return out


def clean_values(ctrl: Controller, seqs: list[Sequence]) -> np.ndarray:
    """(n_seq, LENGTH, n_inputs) physical values of the clean trajectories, inside the declared ranges:
    per input a slow (0.02..0.5 Hz) and a fast (0.5..5 Hz) sinusoid and uniform noise, weights
    0.6, 0.3, 0.1, scaled by the sequence's amplitude; the measured pitch a constant."""
    region = operating_region(ctrl)
    n_in = len(region)
    t = np.arange(LENGTH) * ctrl.sample_time
    prm = np.empty((len(seqs), n_in, 5))
    noise = np.empty((len(seqs), n_in, LENGTH))
    for n, sq in enumerate(seqs):
        rng = np.random.default_rng(sq.seed)
        prm[n] = np.column_stack([rng.uniform(0.02, 0.5, n_in), rng.uniform(0.5, 5.0, n_in),
                                  rng.uniform(0.0, 2 * np.pi, (n_in, 2)), rng.uniform(-1.0, 1.0, n_in)])
        noise[n] = rng.uniform(-1.0, 1.0, (n_in, LENGTH))
    amp = np.array([sq.amplitude for sq in seqs])[:, None]
    out = np.empty((len(seqs), LENGTH, n_in))
    for i, (c, a) in enumerate(region):
        if ctrl.inputs[i].measurement == "blade_pitch_deg":  # the measured pitch is read at the first sample only
            x = np.repeat(prm[:, i, 4:5], LENGTH, axis=1)
        else:
            w1, w2, p1, p2 = (prm[:, i, j:j + 1] for j in range(4))
            x = 0.6 * np.sin(2 * np.pi * w1 * t + p1) + 0.3 * np.sin(2 * np.pi * w2 * t + p2) + 0.1 * noise[:, i]
        out[:, :, i] = c + a * amp * x
    return out


# ------------------------------------------------------------------------- per format
def q_frac(ctrl: Controller, s: IoSignal) -> int:
    """The Q fraction bits of a q input's raw integer (the I/O row's frac where it states one)."""
    return int(ctrl.q.plan.var_frac[s.name])


def to_format(ctrl: Controller, fmt: str, values: np.ndarray) -> np.ndarray:
    """Physical values -> the raw input values of `fmt` (q: round half up to the input's Q
    format, saturated; these are in-range values, so the float arithmetic is exact)."""
    if fmt == "f64":
        return values.astype(np.float64)
    if fmt == "f32":
        return values.astype(np.float32)
    out = np.empty(values.shape, np.int64)
    for i, s in enumerate(ctrl.inputs):
        out[..., i] = np.clip(np.floor(np.ldexp(values[..., i], q_frac(ctrl, s)) + 0.5), I32_MIN, I32_MAX)
    return out


def bad_value(ctrl: Controller, fmt: str, i: int, kind: str, payload: int) -> float | int:
    """One bad raw value of input i (a float of the format, or a q raw integer)."""
    return _bad_value(ctrl, fmt, i, kind, payload if kind in ("nan_payload", "raw_any") else 0)


@functools.lru_cache(maxsize=None)
def _bad_value(ctrl: Controller, fmt: str, i: int, kind: str, payload: int) -> float | int:
    s = ctrl.inputs[i]
    m = ctrl.spec.io.margin(s)
    span = s.max - s.min
    if fmt == "q":
        f = q_frac(ctrl, s)
        lo_m, hi_m = s.min - m, s.max + m
        raw = {
            "i32_min": I32_MIN, "i32_max": I32_MAX, "i32_min1": I32_MIN + 1, "raw_any": payload - 2**31,
            "huge": int(np.ldexp(s.max + 1e6 * span, f)), "-huge": int(np.ldexp(s.min - 1e6 * span, f)),
            "beyond": int(np.floor(np.ldexp(hi_m, f))) + 1, "-beyond": int(np.ceil(np.ldexp(lo_m, f))) - 1,
            "at_margin": int(np.floor(np.ldexp(hi_m, f))), "-at_margin": int(np.ceil(np.ldexp(lo_m, f))),
            "in_margin": int(np.floor(np.ldexp(s.max + m / 2, f))), "-in_margin": int(np.ceil(np.ldexp(s.min - m / 2, f))),
            "lsb_out": int(np.ldexp(s.max, f)) + 1, "-lsb_out": int(np.ldexp(s.min, f)) - 1,
        }[kind]
        return max(I32_MIN, min(I32_MAX, raw))
    T: Any = np.float64 if fmt == "f64" else np.float32
    u = np.uint64 if fmt == "f64" else np.uint32
    fi = np.finfo(T)
    if kind == "nan_payload":  # any NaN: sign and payload drawn (exponent all ones, mantissa != 0)
        bits = fi.bits
        man = payload % ((1 << fi.nmant) - 1) + 1
        sign = (payload >> 31) & 1
        return np.array([(sign << (bits - 1)) | (((1 << fi.nexp) - 1) << fi.nmant) | man], u).view(T)[0]
    hi_m, lo_m = T(s.max + m), T(s.min - m)  # the thresholds as the step's literals hold them
    return {
        "nan": T(np.nan), "inf": T(np.inf), "-inf": T(-np.inf), "type_max": fi.max, "-type_max": -fi.max,
        "huge": T(s.max + 1e6 * span), "-huge": T(s.min - 1e6 * span),
        "beyond": np.nextafter(hi_m, T(np.inf)), "-beyond": np.nextafter(lo_m, T(-np.inf)),
        "at_margin": hi_m, "-at_margin": lo_m, "in_margin": T(s.max + m / 2), "-in_margin": T(s.min - m / 2),
        "neg_subnormal": -fi.smallest_subnormal,
    }[kind]


def raw_inputs(ctrl: Controller, fmt: str, seqs: list[Sequence]) -> tuple[np.ndarray, np.ndarray]:
    """(bad, clean): (n_seq, LENGTH, n_inputs) raw input values with and without the bursts."""
    clean = to_format(ctrl, fmt, clean_values(ctrl, seqs))
    bad = clean.copy()
    for n, sq in enumerate(seqs):
        for b in sq.bursts:
            k = np.arange(b.start, min(b.start + b.length, LENGTH))
            for i in range(len(ctrl.inputs)):
                if b.inputs >> i & 1:
                    vals = np.array([bad_value(ctrl, fmt, i, kd, b.payload) for kd in b.kinds], dtype=bad.dtype)
                    bad[n, k, i] = vals[(k - b.start) % len(b.kinds)]
    return bad, clean


# ------------------------------------------------------------------------- the rule, restated
def classify(ctrl: Controller, fmt: str, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(invalid, clamped): per sample and input, the input check's verdict restated from the
    spec: invalid = not finite or beyond [min - margin, max + margin]; clamped = valid and
    outside [min, max]. Compared in the format's own values (the thresholds as its literals)."""
    invalid = np.zeros(raw.shape, bool)
    clamped = np.zeros(raw.shape, bool)
    for i, s in enumerate(ctrl.inputs):
        m = ctrl.spec.io.margin(s)
        x = raw[..., i]
        if fmt == "q":
            # the raw integer against the thresholds scaled to it (exact: the test requires them dyadic)
            f = q_frac(ctrl, s)
            lo_m, hi_m, lo, hi = (np.ldexp(t, f) for t in (s.min - m, s.max + m, s.min, s.max))
            bad = (x < lo_m) | (x > hi_m)
            out = (x < lo) | (x > hi)
        else:
            T = np.float64 if fmt == "f64" else np.float32
            with np.errstate(invalid="ignore"):
                bad = ~np.isfinite(x) | (x < T(s.min - m)) | (x > T(s.max + m))
                out = (x < T(s.min)) | (x > T(s.max))
        invalid[..., i] = bad
        clamped[..., i] = ~bad & out
    return invalid, clamped


def held(ctrl: Controller, fmt: str, raw: np.ndarray, invalid: np.ndarray) -> np.ndarray:
    """The design's contract as an input sequence: every invalid sample replaced by the last valid
    one of that input (clamped to its range, as the step uses it), or before the first valid
    sample by the row's hold value."""
    out = raw.copy()
    for i, s in enumerate(ctrl.inputs):
        hold = ctrl.spec.io.hold(s)
        lo: Any
        hi: Any
        if fmt == "q":  # exact: the test requires hold, min and max to be multiples of the input's LSB
            f = q_frac(ctrl, s)
            hold_raw, lo, hi = (int(np.ldexp(v, f)) for v in (hold, s.min, s.max))
        else:
            T: Any = np.float64 if fmt == "f64" else np.float32
            hold_raw, lo, hi = T(hold), T(s.min), T(s.max)
        col = out[..., i]
        bad = invalid[..., i]
        last = np.full(col.shape[0], hold_raw, dtype=col.dtype)
        for k in range(col.shape[1]):
            good = ~bad[:, k]
            last = np.where(good, np.clip(col[:, k], lo, hi), last)
            col[:, k] = np.where(good, col[:, k], last)
    return out
