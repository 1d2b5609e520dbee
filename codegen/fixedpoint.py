"""Bit-true Python twin of runtime/hosmc_q.h, vectorised over numpy int64 arrays.

Python's (and numpy's) >> on negative integers floors, exactly like C's arithmetic shift;
round() is never used (it rounds half to even, C's rule here is half up).
"""

from __future__ import annotations

import numpy as np

from . import kernels

I32_MAX, I32_MIN = 2**31 - 1, -(2**31)
FLAG_SAT = 1 << 31
A = np.ndarray


def sat(v: A, flags: A) -> A:
    hi, lo = v > I32_MAX, v < I32_MIN
    flags |= np.where(hi | lo, FLAG_SAT, 0)
    return np.where(hi, I32_MAX, np.where(lo, I32_MIN, v))


def shift64(v: A, sh: int) -> A:
    if sh > 0:
        return (v + (1 << (sh - 1))) >> sh
    if sh < 0:
        return v * (1 << (-sh))
    return v


def rescale(v: A, sh: int, flags: A) -> A:
    if sh < 0:
        if 31 + sh <= 0:
            nz = v != 0
            flags |= np.where(nz, FLAG_SAT, 0)
            return np.where(v > 0, I32_MAX, np.where(v < 0, I32_MIN, 0))
        lim = 1 << (31 + sh)
        hi, lo = v >= lim, v < -lim
        flags |= np.where(hi | lo, FLAG_SAT, 0)
        inner = sat(shift64(np.where(hi | lo, 0, v), sh), flags)
        return np.where(hi, I32_MAX, np.where(lo, I32_MIN, inner))
    return sat(shift64(v, sh), flags)


def add(a: A, sa: int, b: A, sb: int, sh: int, flags: A) -> A:
    return rescale(shift64(a, sa) + shift64(b, sb), sh, flags)


def sub(a: A, sa: int, b: A, sb: int, sh: int, flags: A) -> A:
    return rescale(shift64(a, sa) - shift64(b, sb), sh, flags)


def mul(a: A, b: A, sh: int, flags: A) -> A:
    return rescale(a * b, sh, flags)


def neg(a: A, sh: int, flags: A) -> A:
    return rescale(-a, sh, flags)


def abs_(a: A, sh: int, flags: A) -> A:
    return rescale(np.where(a < 0, -a, a), sh, flags)


def sgn(a: A, one: int) -> A:
    return np.where(a > 0, one, np.where(a < 0, -one, 0)).astype(np.int64)


def _u64(x: A) -> A:
    return np.asarray(x, dtype=np.int64).astype(np.uint64)


def upshift(m: A, sh: int) -> A:
    """hosmc_q_upshift of non-negative m: floor right shift, or a left shift that saturates at
    2^64 - 1 where it would lose bits."""
    if sh < 0:
        return _u64(m >> min(-sh, 63))
    if sh >= 64:
        return np.where(np.asarray(m) != 0, np.uint64(2**64 - 1), np.uint64(0))
    u = _u64(m)
    return np.where(u > np.uint64((2**64 - 1) >> sh), np.uint64(2**64 - 1), u << np.uint64(sh))


def sqrt(a: A, s: int) -> A:
    pos = a > 0
    m = np.where(pos, a, 0)
    r = (np.asarray(kernels.isqrt_u64(upshift(m, s + 2)), dtype=np.int64) + 1) >> 1
    return np.where(pos, np.minimum(r, 2**31 - 1), 0)


def cbrt(a: A, s: int) -> A:
    m = np.where(a < 0, -a, a)
    r = (np.asarray(kernels.icbrt_u64(upshift(m, s + 3)), dtype=np.int64) + 1) >> 1
    return np.where(a < 0, -r, r)


def root(a: A, n: int, s: int) -> A:
    pos = a > 0
    m = np.where(pos, a, 0)
    r = (np.asarray(kernels.iroot_u64(upshift(m, s + n), n), dtype=np.int64) + 1) >> 1
    return np.where(pos, r, 0)


def div(a: A, b: A, s: int, flags: A) -> A:
    """hosmc_q_div(a 2^s, b) for s >= 0, hosmc_q_div(a, b 2^-s) for s < 0: round(num / den) half
    up, saturated to int32 (flagged); den = 0 saturates by the sign of num (0 / 0 = 0)."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    num = a * (1 << s) if s >= 0 else a
    den = b if s >= 0 else b * (1 << -s)
    zero = den == 0
    neg = (num < 0) != (den < 0)
    n = np.abs(num)
    d = np.where(zero, 1, np.abs(den))
    q = n // d
    rem = n - q * d
    up = np.where(neg, rem > d - rem, rem >= d - rem)
    q = q + up
    v = np.where(neg, -q, q)
    v = np.where(zero, np.where(num > 0, I32_MAX + 1, np.where(num < 0, I32_MIN - 1, 0)), v)
    return sat(v, flags)


def ratio(a: A, b: A, sa: int, sb: int) -> A:
    """hosmc_q_ratio: a / b clamped to [0, 1] in Q1.30 (0 where a = 0, b = 0 or the signs
    differ), |a| 2^sa and |b| 2^sb aligned, normalised below 2^32, then (A 2^31 / B + 1) / 2."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    zero = (a == 0) | (b == 0) | ((a < 0) != (b < 0))
    big_a = np.abs(a) << sa
    big_b = np.abs(b) << sb
    one = big_a >= big_b
    for _ in range(31):
        m = big_b >= (1 << 32)
        big_a = np.where(m, big_a >> 1, big_a)
        big_b = np.where(m, big_b >> 1, big_b)
    q = ((np.where(one | zero, 0, big_a) << 31) // np.where(big_b == 0, 1, big_b) + 1) >> 1
    return np.where(zero, 0, np.where(one, 1 << 30, q)).astype(np.int64)


def interp(x: A, table: list[A], x0: int, k: int, kk: int) -> A:
    """Linear interpolation on the raw grid x0 + j 2^k (j < n), clamped at both ends; the
    fraction keeps kk <= 30 bits; the result lies between two table entries (no saturation)."""
    n = len(table)
    d = np.clip(np.asarray(x, dtype=np.int64) - x0, 0, (n - 1) << k)
    i = np.minimum(d >> k, n - 2)
    t = (d - (i << k)) >> (k - kk)
    tab = np.stack([np.broadcast_to(np.asarray(t_, dtype=np.int64), d.shape) for t_ in table])
    lo = np.take_along_axis(tab, i[None, :], axis=0)[0]
    hi = np.take_along_axis(tab, (i + 1)[None, :], axis=0)[0]
    return lo + (((hi - lo) * t + (1 << (kk - 1))) >> kk)


def clamp(a: A, lo: A, hi: A, bit: int, flags: A) -> A:
    below, above = a < lo, a > hi
    flags |= np.where(below | above, bit, 0)
    return np.where(below, lo, np.where(above, hi, a))


def acc_add(acc: A, g: A, h: A, sh: int, lim: A, bit: int, flags: A) -> A:
    v = acc + shift64(g * h, sh)
    hi, lo = v > lim, v < -lim
    flags |= np.where(hi | lo, bit, 0)
    return np.where(hi, lim, np.where(lo, -lim, v))


def to_q(value: float, frac: int) -> int:
    """Round a real to Q(frac), half up, saturated (for literals and test inputs)."""
    import mpmath

    v = mpmath.floor(mpmath.mpf(value) * mpmath.mpf(2) ** frac + mpmath.mpf(0.5))
    return int(max(I32_MIN, min(I32_MAX, int(v))))


def bound(v: A, sh: int) -> A:
    """A clamp bound moved into the clamped value's format: saturated, never flagged (a bound
    beyond the format's range simply never binds)."""
    scratch = np.zeros(np.shape(v), dtype=np.int64)
    return rescale(np.asarray(v, dtype=np.int64), sh, scratch)
