"""Bounds of the raw integers of the fixed-point program: which narrowings can saturate.

`codegen.ranges` bounds the real values of the op list and chooses each value's Q format;
this module then bounds the integers the fixed-point code actually computes, op by op, with
the exact semantics of `runtime/hosmc_q.h` (alignment shifts, add-half-and-shift rounding,
kernel results), by interval arithmetic on Python ints. Where the interval of a value
before its narrowing to int32 lies inside int32, the narrowing cannot saturate and the
emitter prints it without a range check; elsewhere the check (and its Q_SAT flag) stays.
It also says where 32-bit arithmetic is exact (every intermediate inside int32).

What the bounds assume, and why each assumption holds:
* inputs lie in their declared ranges: the fixed-point step clamps each input to its
  declared raw range first (flag Q_SAT when it had to);
* parameters lie in their validated ranges: `init` rejects others;
* states lie in their declared bounds or in what the updates can write into them (a
  fixpoint over the updates; a state whose bound does not settle is widened to its type).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable

from . import kernels

I32 = (-(2**31), 2**31 - 1)
I64 = (-(2**63), 2**63 - 1)
IV = tuple[int, int]


def fits32(lo: int, hi: int) -> bool:
    return I32[0] <= lo and hi <= I32[1]


def shift(iv: IV, s: int) -> IV:
    """Interval of hosmc_q_shift64(v, s) (monotone in v)."""
    lo, hi = iv
    if s > 0:
        h = 1 << (s - 1)
        return (lo + h) >> s, (hi + h) >> s
    if s < 0:
        return lo << -s, hi << -s
    return iv


@dataclass(frozen=True)
class Narrow:
    """A narrowing of an int64 value v (interval `v`) by `sh` to int32: result, saturation."""

    v: IV
    sh: int
    out: IV
    sat: bool


def rescale(v: IV, sh: int) -> Narrow:
    """Interval of hosmc_q_rescale(v, sh) and whether its range check can fire."""
    lo, hi = v
    if sh < 0:
        if 31 + sh <= 0:
            sat = lo != 0 or hi != 0
            return Narrow(v, sh, (I32[0] if lo < 0 else 0, I32[1] if hi > 0 else 0), sat)
        lim = 1 << (31 + sh)
        sat = lo < -lim or hi >= lim
        j = shift((max(lo, -lim), min(hi, lim - 1)), sh)
        return Narrow(v, sh, (max(j[0], I32[0]), min(j[1], I32[1])), sat)
    j = shift(v, sh)
    sat = j[0] < I32[0] or j[1] > I32[1]
    return Narrow(v, sh, (max(j[0], I32[0]), min(j[1], I32[1])), sat)


def _mul(a: IV, b: IV, square: bool) -> IV:
    if square:
        m = max(abs(a[0]), abs(a[1]))
        lo = 0 if a[0] <= 0 <= a[1] else min(a[0] * a[0], a[1] * a[1])
        return lo, m * m
    c = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return min(c), max(c)


def _union(a: IV, b: IV) -> IV:
    return min(a[0], b[0]), max(a[1], b[1])


def _raw(value: float, frac: int, lo_side: bool) -> int:
    x = value * 2.0**frac
    return math.floor(x) if lo_side else math.ceil(x)


def state_raw_range(v: Any, frac: int) -> IV:
    """The raw interval of a state's declared range in its Q format, rounded outward (where the
    analysis starts; check_state accepts exactly this), within the member's C type."""
    t = I64 if v.wide else I32
    return max(t[0], _raw(v.lo, frac, True)), min(t[1], _raw(v.hi, frac, False))


def _root_raw(a: int, n: int, s: int) -> int:
    """hosmc_q_sqrt/_root of a raw a >= 0 (exact integers)."""
    if a <= 0:
        return 0
    x = a << (s + n) if s + n >= 0 else a >> -(s + n)
    return (kernels._iroot_scalar(x & ((1 << 64) - 1), n) + 1) >> 1


def _cbrt_raw(a: int, s: int) -> int:
    m = abs(a)
    x = m << (s + 3) if s + 3 >= 0 else m >> -(s + 3)
    r = (kernels._iroot_scalar(x & ((1 << 64) - 1), 3) + 1) >> 1
    return -r if a < 0 else r


def analyse(p: Any, plan: Any, ops: list[dict[str, int]], acc_frac: dict[str, int],
            q_literal: Callable[[Any, int], int], update_shift: dict[str, int] | None = None) -> list[dict[str, Any]]:
    """Per op: 'iv' (raw interval of the result) and the narrowings with their saturation.
    ``q_literal``: the layout's rounding of an exact value to a raw literal."""
    var = {v.name: v for v in p.inputs + p.params + p.states}
    st: dict[str, IV] = {}
    for v in p.states:
        f = plan.var_frac[v.name]
        st[v.name] = state_raw_range(v, f)
    for _ in range(8):
        res = _pass(p, plan, ops, var, st, q_literal)
        grown = False
        for name, i in p.updates:
            sh = (update_shift or {}).get(name, 0)
            new = _union(st[name], rescale(res[i]["iv"], sh).out if sh else res[i]["iv"])
            if new != st[name]:
                st[name], grown = new, True
        if not grown:
            return res
    for name in st:  # did not settle: the type's whole range
        st[name] = I64 if var[name].wide else I32
    return _pass(p, plan, ops, var, st, q_literal)


def _pass(p: Any, plan: Any, ops: list[dict[str, int]], var: dict[str, Any], st: dict[str, IV],
          q_literal: Any) -> list[dict[str, Any]]:
    f = plan.op_frac
    out: list[dict[str, Any]] = []
    for o, d in zip(p.ops, ops):
        A = [out[i]["iv"] for i in o.args]
        k = o.kind
        r: dict[str, Any] = {}
        if k == "input":
            v, fr = var[o.attr[0]], plan.var_frac[o.attr[0]]
            r["iv"] = (q_literal(v.lo, fr), q_literal(v.hi, fr))
        elif k == "param":
            v, fr = var[o.attr[0]], plan.var_frac[o.attr[0]]
            r["iv"] = (q_literal(v.lo, fr), q_literal(v.hi, fr))
        elif k == "state":
            r["iv"] = st[o.attr[0]]
        elif k == "const":
            r["iv"] = (d["raw"], d["raw"])
        elif k in ("add", "sub"):
            a, b = shift(A[0], d["sa"]), shift(A[1], d["sb"])
            r["a"], r["b"] = a, b
            v = (a[0] + b[0], a[1] + b[1]) if k == "add" else (a[0] - b[1], a[1] - b[0])
            n = rescale(v, d["sh"])
            r["n"], r["iv"] = n, n.out
        elif k == "mul":
            n = rescale(_mul(A[0], A[1], o.args[0] == o.args[1]), d["sh"])
            r["n"], r["iv"] = n, n.out
        elif k == "neg":
            n = rescale((-A[0][1], -A[0][0]), d["sh"])
            r["n"], r["iv"] = n, n.out
        elif k == "abs":
            lo = 0 if A[0][0] <= 0 <= A[0][1] else min(abs(A[0][0]), abs(A[0][1]))
            n = rescale((lo, max(abs(A[0][0]), abs(A[0][1]))), d["sh"])
            r["n"], r["iv"] = n, n.out
        elif k == "sgn":
            r["iv"] = (-d["one"] if A[0][0] < 0 else 0, d["one"] if A[0][1] > 0 else 0)
        elif k == "sqrt":
            r["iv"] = (_root_raw(A[0][0], 2, d["s"]), _root_raw(A[0][1], 2, d["s"]))
        elif k == "root":
            n_ = o.attr[0]
            r["iv"] = (_root_raw(A[0][0], n_, d["s"]), _root_raw(A[0][1], n_, d["s"]))
        elif k == "cbrt":
            r["iv"] = (_cbrt_raw(A[0][0], d["s"]), _cbrt_raw(A[0][1], d["s"]))
        elif k == "exp":
            x = A[0]
            if d["pre"]:
                n = rescale(x, d["pre"])
                r["n"], x = n, n.out
            r["x"] = x
            r["iv"] = (kernels.exp_q(x[0], d["fx"], f[o.id]), kernels.exp_q(x[1], d["fx"], f[o.id]))
        elif k == "clamp":
            L, H = rescale(A[1], d["slo"]), rescale(A[2], d["shi"])
            r["L"], r["H"] = L, H
            a = A[0]
            r["iv"] = (min(L.out[0], H.out[0], max(a[0], L.out[0])), max(L.out[1], H.out[1], min(a[1], H.out[1])))
        elif k == "mulclamp":
            pr = _mul(A[0], A[1], False)
            Lm, Hm = shift(A[2], d["slo"]), shift(A[3], d["shi"])
            lo_, hi_ = max(pr[0], Lm[0]), min(pr[1], Hm[1])
            if lo_ > hi_:
                lo_, hi_ = Lm[0], Hm[1]
            r["P"], r["L"], r["H"] = pr, Lm, Hm
            n = rescale((min(lo_, Lm[0]), max(hi_, Hm[1])), d["sh"])
            r["n"], r["iv"] = n, n.out
        elif k == "div":
            s_ = d["s"]
            num = shift(A[0], -s_) if s_ >= 0 else A[0]
            den = A[1] if s_ >= 0 else shift(A[1], s_)
            if den[0] <= 0 <= den[1]:
                raise ValueError(f"op {o.id} (div): the divisor's raw interval {den} contains zero")
            qs = [Fraction(x, y) for x in num for y in den]
            lo_, hi_ = math.floor(min(qs) + Fraction(1, 2)), math.floor(max(qs) + Fraction(1, 2))
            r["sat"] = lo_ < I32[0] or hi_ > I32[1]
            r["iv"] = (max(lo_, I32[0]), min(hi_, I32[1]))
        elif k == "ratio":
            r["iv"] = (0, 1 << 30)
        elif k == "interp":
            r["iv"] = (min(t[0] for t in A[1:]), max(t[1] for t in A[1:]))
        elif k in ("inrange", "setflag"):
            r["iv"] = (0, 1)
        elif k in ("gt", "or", "and", "not"):
            if k == "gt":
                r["a"], r["b"] = shift(A[0], d["sa"]), shift(A[1], d["sb"])
            r["iv"] = (0, 1)
        elif k == "select":
            na, nb = rescale(A[1], d["sa"]), rescale(A[2], d["sb"])
            r["na"], r["nb"] = na, nb
            r["iv"] = _union(na.out, nb.out)
        elif k == "acc_read":
            n = rescale(st[o.attr[0]], d["sh"])
            r["n"], r["iv"] = n, n.out
        elif k == "acc_add":
            acc = st[o.attr[0]]
            inc = shift(_mul(A[0], A[1], False), d["sh"])
            lim = shift(A[2], d["slim"])
            v = (acc[0] + inc[0], acc[1] + inc[1])
            r["v"], r["lim"] = v, lim
            if lim[0] < 0:
                raise ValueError(f"op {o.id}: accumulator limit can be negative")
            r["iv"] = (max(-lim[1], min(v[0], lim[0])), min(lim[1], max(v[1], -lim[0])))
        else:
            raise ValueError(f"no raw bound rule for {k}")
        lo, hi = r["iv"]
        if lo < I64[0] // 2 or hi > I64[1] // 2:
            raise ValueError(f"op {o.id} ({k}): raw values can exceed int64 ({lo}, {hi})")
        out.append(r)
    return out


def saturation_sites(p: Any, bounds: list[dict[str, Any]]) -> dict[str, int]:
    """The range checks the fixed-point step keeps, against the narrowings it performs."""
    narrow = checked = silent = 0
    for o, b in zip(p.ops, bounds):
        for key in ("n", "na", "nb"):
            if key in b:
                narrow += 1
                checked += b[key].sat
        if o.kind == "clamp":
            narrow += 2
            silent += b["L"].sat + b["H"].sat
    return {"input_guards": len(p.inputs), "narrowings": narrow, "checked_narrowings": checked,
            "checked_clamp_bounds": silent, "total": len(p.inputs) + checked + silent}
