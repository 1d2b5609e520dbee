"""Bit-exact Python twins of the C runtime kernels in ``codegen/runtime/hosmc_rt.h``.

Every float function performs the same IEEE operations in the same order as its C twin, so
the results are the same bits (C compiled with FLT_EVAL_METHOD == 0, -ffp-contract=off, no
flush-to-zero). Float twins accept scalars or numpy arrays and work elementwise; float32
twins keep every intermediate in float32 (all constants are ``np.float32``; NumPy 2 never
promotes float32 arrays with float32 scalars). Branches of the C code become ``np.where``
selections; lanes that C would not compute are evaluated on a harmless placeholder input.

Integer twins (``isqrt_u64``, ``icbrt_u64``, ``iroot_u64``, ``exp_q``) are exact functions:
Python ints in, Python int out; numpy integer arrays in, ``np.int64`` arrays out.

Return type: a numpy scalar (``np.float32``/``np.float64``) for scalar input, else an array
of the input's shape.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "HOSMC_RT_ABI",
    "sqrt_f32",
    "sqrt_f64",
    "cbrt_f32",
    "cbrt_f64",
    "exp_f32",
    "exp_f64",
    "root_f32",
    "root_f64",
    "isqrt_u64",
    "icbrt_u64",
    "iroot_u64",
    "exp_q",
    "exp_le0_f32",
    "exp_le0_f64",
    "exp_q_m31",
    "exp_q_round",
]

HOSMC_RT_ABI = 3

F32 = np.float32
F64 = np.float64
U32 = np.uint32
U64 = np.uint64


def _f32(v: float | str) -> np.float32:
    """float32 constant from a hex string or float (exact when representable)."""
    return F32(float.fromhex(v) if isinstance(v, str) else v)


def _f64(v: float | str) -> np.float64:
    return F64(float.fromhex(v) if isinstance(v, str) else v)


def _in(x: Any, dt: type) -> tuple[npt.NDArray[Any], tuple[int, ...]]:
    a: Any = np.asarray(x, dtype=dt)
    return np.atleast_1d(a).astype(dt, copy=True).ravel(), a.shape


def _out(a: npt.NDArray[Any], shape: tuple[int, ...]) -> Any:
    if shape == ():
        return a[0]
    return a.reshape(shape)


# ---- sqrt --------------------------------------------------------------------------------

def _sqrt_core_f32(x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    # correctly rounded, like VSQRT.F32 / SQRTSS / the C's portable integer path
    return np.sqrt(x).astype(F32)


def sqrt_f32(x: Any) -> Any:
    """Twin of ``hosmc_rt_sqrt_f32``: 0 for x <= 0 and NaN, +inf for +inf."""
    a, shape = _in(x, F32)
    with np.errstate(all="ignore"):
        ix = a.view(U32)
        pos = a > F32(0)
        inf = ix == U32(0x7F800000)
        sub = pos & (ix < U32(0x00800000))
        xs = np.where(pos & ~inf, a, F32(1))
        xs = np.where(sub, xs * _f32("0x1p24"), xs)
        s = _sqrt_core_f32(xs)
        s = np.where(sub, s * _f32("0x1p-12"), s)
        s = np.where(pos, s, F32(0))
        s = np.where(inf, a, s)
    return _out(s.astype(F32), shape)


def _sqrt_core_f64(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    # correctly rounded, like SQRTSD / VSQRT.F64 / the C's portable Heron + integer test
    return np.sqrt(x)


def _sqrt_f64_scalar(x: float) -> float:
    """sqrt_f64 on one Python float: for the host-side callers that take one value per sample
    (the ECU's |w|), where numpy's per-call cost would dominate (math.sqrt is correctly
    rounded); tests/test_kernels.py holds it equal to the array twin bit for bit."""
    if not x > 0.0:
        return 0.0
    return math.sqrt(x)


def sqrt_f64(x: Any) -> Any:
    """Twin of ``hosmc_rt_sqrt_f64``: 0 for x <= 0 and NaN, +inf for +inf."""
    if type(x) is float:
        return _sqrt_f64_scalar(x)
    a, shape = _in(x, F64)
    with np.errstate(all="ignore"):
        ix = a.view(U64)
        pos = a > F64(0)
        inf = ix == U64(0x7FF0000000000000)
        sub = pos & (ix < U64(0x0010000000000000))
        xs = np.where(pos & ~inf, a, F64(1))
        xs = np.where(sub, xs * _f64("0x1p54"), xs)
        s = _sqrt_core_f64(xs)
        s = np.where(sub, s * _f64("0x1p-27"), s)
        s = np.where(pos, s, F64(0))
        s = np.where(inf, a, s)
    return _out(s.astype(F64), shape)


# ---- cbrt --------------------------------------------------------------------------------

_THIRD_F32 = _f32("0x1.555556p-2")
_THIRD_F64 = _f64("0x1.5555555555555p-2")


def _cbrt_core_f32(x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    ix = x.view(U32)
    t = (ix // U32(3) + U32(709958130)).view(F32)
    t = t + (x / (t * t) - t) * _THIRD_F32
    r = x / (t * t)
    r = (r - t) / ((t + t) + r)
    return t + t * r


def cbrt_f32(x: Any) -> Any:
    """Twin of ``hosmc_rt_cbrt_f32``: signed cube root; +-0, +-inf, NaN unchanged."""
    a, shape = _in(x, F32)
    with np.errstate(all="ignore"):
        ix = a.view(U32)
        sign = ix & U32(0x80000000)
        ax = ix ^ sign
        keep = (ax == U32(0)) | (ax >= U32(0x7F800000))
        sub = ~keep & (ax < U32(0x00800000))
        y = np.where(keep, F32(1), ax.view(F32))
        y = np.where(sub, y * _f32("0x1p24"), y)
        y = _cbrt_core_f32(y)
        y = np.where(sub, y * _f32("0x1p-8"), y)
        y = (y.view(U32) | sign).view(F32)
        y = np.where(keep, a, y)
    return _out(y.astype(F32), shape)


def _cbrt_core_f64(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    ix = x.view(U64)
    hi = (ix >> U64(32)).astype(U32)
    t = ((hi // U32(3) + U32(715094163)).astype(U64) << U64(32)).view(F64)
    t = t + (x / (t * t) - t) * _THIRD_F64
    t = t + (x / (t * t) - t) * _THIRD_F64
    t = ((t.view(U64) + U64(0x20000000)) & U64(0xFFFFFFFFC0000000)).view(F64)
    r = x / (t * t)
    r = (r - t) / ((t + t) + r)
    return t + t * r


def cbrt_f64(x: Any) -> Any:
    """Twin of ``hosmc_rt_cbrt_f64``: signed cube root; +-0, +-inf, NaN unchanged."""
    a, shape = _in(x, F64)
    with np.errstate(all="ignore"):
        ix = a.view(U64)
        sign = ix & U64(0x8000000000000000)
        ax = ix ^ sign
        keep = (ax == U64(0)) | (ax >= U64(0x7FF0000000000000))
        sub = ~keep & (ax < U64(0x0010000000000000))
        y = np.where(keep, F64(1), ax.view(F64))
        y = np.where(sub, y * _f64("0x1p54"), y)
        y = _cbrt_core_f64(y)
        y = np.where(sub, y * _f64("0x1p-18"), y)
        y = (y.view(U64) | sign).view(F64)
        y = np.where(keep, a, y)
    return _out(y.astype(F64), shape)


# ---- exp ---------------------------------------------------------------------------------

EXP_F32_LO = _f32("-0x1.5d589ep+6")  # below: exactly 0 (ln FLT_MIN)
EXP_F32_HI = _f32("0x1.62e42ep+6")  # above: FLT_MAX (ln FLT_MAX)
EXP_F64_LO = _f64("-0x1.6232bdd7abcd2p+9")
EXP_F64_HI = _f64("0x1.62e42fefa39efp+9")

_EXP_Q_F32 = [_f32(c) for c in ("0x1.555556p-3", "0x1.5554e8p-5", "0x1.1110e0p-7",
                                "0x1.6d43d2p-10", "0x1.a1258cp-13")]
_EXP_Q_F64 = [_f64(c) for c in (
    "0x1.5555555555557p-3", "0x1.5555555555556p-5", "0x1.11111111100b6p-7",
    "0x1.6c16c16c162bfp-10", "0x1.a01a01abfc8ddp-13", "0x1.a01a01a6e448ep-16",
    "0x1.71de01f07539bp-19", "0x1.27e4db3f36203p-22", "0x1.af4e70dd7207dp-26",
    "0x1.1f7350a074034p-29")]


def exp_f32(x: Any) -> Any:
    """Twin of ``hosmc_rt_exp_f32``: 0 below ln FLT_MIN (and NaN), FLT_MAX above ln FLT_MAX."""
    a, shape = _in(x, F32)
    with np.errstate(all="ignore"):
        lo = ~(a >= EXP_F32_LO)
        hi = a > EXP_F32_HI
        xs = np.where(lo | hi, F32(0), a)
        sh = _f32("0x1.8p23")
        kf = (xs * _f32("0x1.715476p+0") + sh) - sh
        r = (xs - kf * _f32("0x1.62e4p-1")) - kf * _f32("0x1.7f7d1cp-20")
        c = _EXP_Q_F32
        q = c[0] + r * (c[1] + r * (c[2] + r * (c[3] + r * c[4])))
        p = F32(1) + (r + (r * r) * (F32(0.5) + r * q))
        k = kf.astype(np.int32)
        big = xs > F32(88)
        y = np.where(big, (p + p) * ((k + 126).astype(U32) << U32(23)).view(F32),
                     p * ((k + 127).astype(U32) << U32(23)).view(F32))
        y = np.where(lo, F32(0), y)
        y = np.where(hi, _f32("0x1.fffffep+127"), y)
    return _out(y.astype(F32), shape)


def exp_f64(x: Any) -> Any:
    """Twin of ``hosmc_rt_exp_f64``: 0 below ln DBL_MIN (and NaN), DBL_MAX above ln DBL_MAX."""
    a, shape = _in(x, F64)
    with np.errstate(all="ignore"):
        lo = ~(a >= EXP_F64_LO)
        hi = a > EXP_F64_HI
        xs = np.where(lo | hi, F64(0), a)
        sh = _f64("0x1.8p52")
        kf = (xs * _f64("0x1.71547652b82fep+0") + sh) - sh
        r = (xs - kf * _f64("0x1.62e42feep-1")) - kf * _f64("0x1.a39ef35793c76p-33")
        c = _EXP_Q_F64
        q: Any = c[9]
        for ci in c[8::-1]:
            q = ci + r * q
        p = F64(1) + (r + (r * r) * (F64(0.5) + r * q))
        k = kf.astype(np.int32)
        big = xs > F64(709)
        y = np.where(big, (p + p) * ((k + 1022).astype(U64) << U64(52)).view(F64),
                     p * ((k + 1023).astype(U64) << U64(52)).view(F64))
        y = np.where(lo, F64(0), y)
        y = np.where(hi, _f64("0x1.fffffffffffffp+1023"), y)
    return _out(y.astype(F64), shape)


# ---- exact integer roots -----------------------------------------------------------------

_M64 = (1 << 64) - 1


def _u64_in(x: Any) -> tuple[npt.NDArray[np.uint64], tuple[int, ...]]:
    a = np.asarray(x)
    if a.dtype.kind not in "iu":
        raise TypeError(f"integer input expected, got {a.dtype}")
    return np.atleast_1d(a).ravel().astype(U64), a.shape  # int64 < 0 wraps like C


def _iroot_scalar(x: int, n: int) -> int:
    x = int(x) & _M64
    if x < 2:
        return x
    y = int(round(x ** (1.0 / n)))
    while y**n > x:
        y -= 1
    while (y + 1) ** n <= x:
        y += 1
    return y


def _isqrt_vec(x: npt.NDArray[np.uint64]) -> npt.NDArray[np.uint64]:
    x = x.copy()
    r = np.zeros_like(x)
    bit = U64(1 << 62)
    for _ in range(32):
        t = r + bit
        ge = x >= t
        x = np.where(ge, x - t, x)
        r = np.where(ge, (r >> U64(1)) + bit, r >> U64(1))
        bit = bit >> U64(2)
    return r


def _icbrt_vec(x: npt.NDArray[np.uint64]) -> npt.NDArray[np.uint64]:
    x = x.copy()
    y = np.zeros_like(x)
    for s in range(63, -1, -3):
        y = U64(2) * y
        b = U64(3) * y * (y + U64(1)) + U64(1)
        ge = (x >> U64(s)) >= b
        x = np.where(ge, x - (b << U64(s)), x)
        y = np.where(ge, y + U64(1), y)
    return y


def _iroot_vec(x: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.uint64]:
    y = np.zeros_like(x)
    nb = (64 + n - 1) // n
    for b in range(nb - 1, -1, -1):
        c = y | U64(1 << b)
        q = x // c
        q2 = q // c
        p = c.copy()
        fail = np.zeros(x.shape, dtype=bool)
        for _ in range(2, n):
            fail |= p > q2
            p = np.where(fail, p, p * c)
        y = np.where(~fail & (p <= q), c, y)
    return y


def _int_out(r: npt.NDArray[np.uint64], shape: tuple[int, ...]) -> Any:
    if shape == ():
        return int(r[0])
    return r.astype(np.int64).reshape(shape)


def isqrt_u64(x: Any) -> Any:
    """Twin of ``hosmc_rt_isqrt_u64``: floor(sqrt(x)) (x taken modulo 2^64, like C)."""
    if isinstance(x, (int, np.integer)):
        return math.isqrt(int(x) & _M64)
    a, shape = _u64_in(x)
    with np.errstate(all="ignore"):
        return _int_out(_isqrt_vec(a), shape)


def icbrt_u64(x: Any) -> Any:
    """Twin of ``hosmc_rt_icbrt_u64``: floor(cbrt(x)) (x taken modulo 2^64, like C)."""
    if isinstance(x, (int, np.integer)):
        return _iroot_scalar(int(x), 3)
    a, shape = _u64_in(x)
    with np.errstate(all="ignore"):
        return _int_out(_icbrt_vec(a), shape)


def _clamp_n(n: int) -> int:
    return min(max(int(n), 2), 16)


def iroot_u64(x: Any, n: int) -> Any:
    """Twin of ``hosmc_rt_iroot_u64``: floor(x^(1/n)), n clamped to 2..16."""
    n = _clamp_n(n)
    if isinstance(x, (int, np.integer)):
        return _iroot_scalar(int(x), n)
    if n == 2:
        return isqrt_u64(x)
    if n == 3:
        return icbrt_u64(x)
    a, shape = _u64_in(x)
    with np.errstate(all="ignore"):
        return _int_out(_iroot_vec(a, n), shape)


# ---- fixed-point exp ---------------------------------------------------------------------

_EXP_Q_C = (2147483648, -2147483648, 1073741849, -357913944, 89477484, -17895586, 2995690,
            -427540)  # exp(-r) on |r| <= 0.35, Q31, ascending powers
_LOG2E_Q28 = 387270501
_LN2_Q56 = 49946518145322874


def exp_q(x: Any, fx: int, fy: int) -> Any:
    """Twin of ``hosmc_rt_exp_q``: round(exp(x/2^fx) 2^fy) for x <= 0 (x > 0 acts as 0).

    x: Python int (or numpy integer) -> Python int; integer array -> np.int64 array. x is
    taken as int32 (wrapped modulo 2^32, like a C conversion on two's complement targets).
    """
    fx = min(int(fx), 30)
    fy = min(max(int(fy), 1), 30)
    if isinstance(x, (int, np.integer)):
        return _exp_q_scalar(int(x), fx, fy)
    return _exp_q_array(x, fx, fy)


def exp_le0_f32(x: Any) -> Any:
    """Twin of ``hosmc_rt_exp_le0_f32`` on its domain (x <= 88 or NaN): exp_f32's bits there."""
    return exp_f32(x)


def exp_le0_f64(x: Any) -> Any:
    """Twin of ``hosmc_rt_exp_le0_f64`` on its domain (x <= 709 or NaN)."""
    return exp_f64(x)


def exp_q_m31(big_a: int) -> tuple[int, int]:
    """Twin of ``hosmc_rt_exp_q_m31``: (e, k) with exp(-A/2^56) = e 2^-(31+k), 0 <= A <= 22 2^56."""
    k = ((big_a >> 28) * _LOG2E_Q28 + (1 << 55)) >> 56
    r = (big_a - k * _LN2_Q56 + (1 << 23)) >> 24
    e = _EXP_Q_C[7]
    for c in _EXP_Q_C[6::-1]:
        e = c + ((e * r + (1 << 31)) >> 32)
    return e, k


def exp_q_round(e: int, sh: int) -> int:
    """Twin of ``hosmc_rt_exp_q_round``: e 2^-sh rounded half up (sh >= 1)."""
    return (e + (1 << (sh - 1))) >> sh


def _exp_q_scalar(x: int, fx: int, fy: int) -> int:
    xi = ((x + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)
    if xi >= 0:
        return 1 << fy
    a = -xi
    if a > (22 << fx):
        return 0
    big_a = a << (56 - fx)
    k = ((big_a >> 28) * _LOG2E_Q28 + (1 << 55)) >> 56
    r = (big_a - k * _LN2_Q56 + (1 << 23)) >> 24
    e = _EXP_Q_C[7]
    for c in _EXP_Q_C[6::-1]:
        e = c + ((e * r + (1 << 31)) >> 32)
    sh = 31 + k - fy
    return (e + (1 << (sh - 1))) >> sh


def _exp_q_array(x: Any, fx: int, fy: int) -> Any:
    arr: Any = np.asarray(x)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"integer input expected, got {arr.dtype}")
    shape = arr.shape
    xa: Any = np.atleast_1d(arr).ravel().astype(np.int32).astype(np.int64)
    with np.errstate(all="ignore"):
        pos = xa >= 0
        a = np.where(pos, 0, -xa)
        zero = a > (22 << fx)
        a = np.where(zero, 0, a)
        big_a = a << np.int64(56 - fx)
        k = ((big_a >> np.int64(28)) * np.int64(_LOG2E_Q28) + np.int64(1 << 55)) >> np.int64(56)
        r = (big_a - k * np.int64(_LN2_Q56) + np.int64(1 << 23)) >> np.int64(24)
        e = np.full(xa.shape, _EXP_Q_C[7], dtype=np.int64)
        half = np.int64(1 << 31)
        for c in _EXP_Q_C[6::-1]:
            e = np.int64(c) + ((e * r + half) >> np.int64(32))
        sh = np.int64(31 - fy) + k
        y = (e + (np.int64(1) << (sh - 1))) >> sh
        y = np.where(pos, np.int64(1 << fy), y)
        y = np.where(zero, np.int64(0), y)
    if shape == ():
        return int(y[0])
    return y.reshape(shape)


# ---- n-th root ---------------------------------------------------------------------------

def _root_generic(a: npt.NDArray[Any], n: int, dt: type) -> npt.NDArray[Any]:
    f32 = dt is F32
    ut: Any = U32 if f32 else U64
    mbits, bias, steps = (23, 127, 3) if f32 else (52, 1023, 4)
    one = ut(bias << mbits)
    ix: Any = a.view(ut)
    sub = ix < ut(1 << mbits)
    xs = np.where(sub, a * dt(2.0 ** (32 if f32 else 64)), a)
    ix = xs.view(ut)
    e = np.where(sub, np.int64(-bias - (32 if f32 else 64)), np.int64(-bias))
    e = e + (ix >> ut(mbits)).astype(np.int64)
    q = (e + 1140 * n) // n - 1140  # e + 1140 n > 0: floor == C unsigned division
    rem = e - q * n
    y = ((ix & ut((1 << mbits) - 1)) | ((rem + bias).astype(ut) << ut(mbits))).view(dt)
    t = ((y.view(ut) - one) // ut(n) + one).view(dt)
    fn1 = dt(n + 1)
    fm1 = dt(n - 1)
    for _ in range(steps):
        p: Any = np.full(a.shape, dt(1), dtype=dt)
        b = t
        for j in range(5):
            if n & (1 << j):
                p = p * b
            b = b * b
        d = y - p
        t = t + (t * (d + d)) / (fn1 * p + fm1 * y)
    return t * ((q + bias).astype(ut) << ut(mbits)).view(dt)


def _root(x: Any, n: int, dt: type) -> Any:
    n = _clamp_n(n)
    if n == 2:
        return sqrt_f32(x) if dt is F32 else sqrt_f64(x)
    a, shape = _in(x, dt)
    ut = U32 if dt is F32 else U64
    inf_bits = ut(0x7F800000) if dt is F32 else ut(0x7FF0000000000000)
    with np.errstate(all="ignore"):
        pos = a > dt(0)
        inf = a.view(ut) == inf_bits
        xs = np.where(pos & ~inf, a, dt(1))
        y: Any
        if n == 3:
            y = np.asarray(cbrt_f32(xs) if dt is F32 else cbrt_f64(xs), dtype=dt)
        else:
            y = _root_generic(xs, n, dt)
        y = np.where(pos, y, dt(0))
        y = np.where(inf, a, y)
    return _out(y.astype(dt), shape)


def root_f32(x: Any, n: int) -> Any:
    """Twin of ``hosmc_rt_root_f32``: x^(1/n), 0 for x <= 0 and NaN; n scalar, clamped 2..16."""
    return _root(x, n, F32)


def root_f64(x: Any, n: int) -> Any:
    """Twin of ``hosmc_rt_root_f64``: x^(1/n), 0 for x <= 0 and NaN; n scalar, clamped 2..16."""
    return _root(x, n, F64)
