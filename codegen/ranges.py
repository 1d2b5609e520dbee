"""Interval range analysis of the op list and the Q format of every value.

Inputs take their declared ranges, parameters their validated ranges (init rejects values
outside them, so the analysis stays valid), states their declared bounds. Each op's interval
is computed from its arguments' (a square x*x is [0, max^2], not [-max^2, max^2]). The Q
format of a value is the largest number of fraction bits f with max|value| * 2^f < 2^31,
capped so that the kernels' integer arguments fit in 64 bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath

from .ir import Op, Program

F_MIN, F_MAX = -8, 46  # fraction-bit limits for int32 values
ACC_BITS = 62  # int64 accumulators keep one bit of headroom below 2^63
DIV_SHIFT = 30  # a division's pre-shift |f_y - f_a + f_b| is at most this (operands < 2^61)


@dataclass(frozen=True)
class Interval:
    lo: float
    hi: float

    @property
    def mag(self) -> float:
        return max(abs(self.lo), abs(self.hi))


def frac_for(mag: float, total: int = 31) -> int:
    """Fraction bits so that mag * 2^f < 2^total (one sign bit)."""
    if mag <= 0 or not math.isfinite(mag):
        return F_MAX if mag <= 0 else F_MIN
    f = total - 1 - math.floor(math.log2(mag))
    if mag * 2.0**f >= 2.0 ** (total - 1) * 2:  # guard float log2 at exact powers of two
        f -= 1
    return f


def _mul(a: Interval, b: Interval) -> Interval:
    c = [a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi]
    return Interval(min(c), max(c))


def _cbrt(x: float) -> float:
    return math.copysign(abs(x) ** (1 / 3), x)


def quadratic_root(p: Program, o: Op) -> tuple[int, int, int] | None:
    """(a, P, P2) where op o is 2 a / (P + sqrt(P2 + 4 a)), P and P2 = P^2 parameters: the
    positive root x of x^2 + P x = a written without cancellation (codegen.implicit builds it
    for the differentiator's n = 1 step and the r = 2 law), else None."""
    if o.kind != "div":
        return None
    num, den = (p.ops[i] for i in o.args)

    def times(m: Op, c: int) -> int | None:  # the other factor of m = const c * x
        if m.kind != "mul":
            return None
        for x, y in (m.args, m.args[::-1]):
            if p.ops[x].kind == "const" and mpmath.mpf(p.ops[x].attr[0]) == c:
                return y
        return None

    a = times(num, 2)
    if a is None or den.kind != "add":
        return None
    for P, s in (den.args, den.args[::-1]):
        sq = p.ops[s]
        if p.ops[P].kind != "param" or sq.kind != "sqrt" or p.ops[sq.args[0]].kind != "add":
            continue
        for P2, f4 in (p.ops[sq.args[0]].args, p.ops[sq.args[0]].args[::-1]):
            if p.ops[P2].kind == "param" and times(p.ops[f4], 4) == a:
                var = {v.name: v.default for v in p.params}
                pv, p2v = var[p.ops[P].attr[0]], var[p.ops[P2].attr[0]]
                if abs(p2v - pv * pv) <= mpmath.mpf(10) ** -40 * p2v:
                    return a, P, P2
    return None


def root_step(p: Program, o: Op) -> tuple[int, int, int] | None:
    """(xi, x, P) where op o is s - xi, s = sgn(xi) x^2 (a select on 0 > xi) and x the
    quadratic_root of |xi| with coefficient P: then s - xi = -sgn(xi) P x, 1-Lipschitz in xi
    (the r = 2 law's step, codegen.implicit.ChainLawOps._root2), else None."""
    if o.kind != "sub":
        return None
    s, xi = (p.ops[i] for i in o.args)
    if s.kind != "select" or p.ops[s.args[0]].kind != "gt" or p.ops[s.args[0]].args[1] != xi.id:
        return None
    neg, sq = (p.ops[i] for i in s.args[1:])
    if neg.kind != "neg" or neg.args[0] != sq.id or sq.kind != "mul" or sq.args[0] != sq.args[1]:
        return None
    x = p.ops[sq.args[0]]
    qr = quadratic_root(p, x)
    if qr is None or p.ops[qr[0]].kind != "abs" or p.ops[qr[0]].args[0] != xi.id:
        return None
    zero = p.ops[p.ops[s.args[0]].args[0]]
    if zero.kind != "const" or mpmath.mpf(zero.attr[0]) != 0:
        return None
    return xi.id, x.id, qr[1]


def quadratic_root_value(a: float, P: float, P2: float) -> float:
    """2 a / (P + sqrt(P2 + 4 a)) for a >= 0: increasing in a, decreasing in P and P2."""
    return 2 * a / (P + math.sqrt(P2 + 4 * a))


def analyse(p: Program, forced: dict[int, bool] | None = None, refine: bool = False) -> list[Interval]:
    """Interval of every op (booleans get [0, 1]).

    For the error bounds (codegen.qerror), not the Q formats: `forced` takes the decision ops
    (gt) it lists as given, so the selects they decide take one branch's interval and a - b
    where a > b is forced is >= 0; `refine` bounds a quadratic_root by its monotonicity, not
    by dividing the intervals of its numerator and denominator, and takes a comparison its
    operands' intervals decide as decided."""
    var = {v.name: v for v in p.inputs + p.params + p.states}
    forced = forced or {}
    pos = {p.ops[d].args for d, v in forced.items() if v and p.ops[d].kind == "gt"}  # (a, b) with a > b
    iv: list[Interval] = []
    for o in p.ops:
        A = [iv[i] for i in o.args]
        k = o.kind
        if k in ("input", "param", "state", "acc_read"):
            v = var[o.attr[0]]
            r = Interval(v.lo, v.hi)
        elif k == "const":
            x = float(mpmath.mpf(o.attr[0]))
            r = Interval(x, x)
        elif k == "add":
            r = Interval(A[0].lo + A[1].lo, A[0].hi + A[1].hi)
        elif k == "sub":
            r = Interval(A[0].lo - A[1].hi, A[0].hi - A[1].lo)
            if o.args in pos:
                r = Interval(max(r.lo, 0.0), max(r.hi, 0.0))
            rs = root_step(p, o) if refine else None
            if rs is not None:
                t = iv[rs[2]].hi * max(iv[rs[1]].hi, 0.0)
                r = Interval(-t, t)
        elif k == "mul":
            if o.args[0] == o.args[1]:
                m = A[0].mag
                lo = 0.0 if A[0].lo <= 0 <= A[0].hi else min(A[0].lo ** 2, A[0].hi ** 2)
                r = Interval(lo, m * m)
            else:
                r = _mul(A[0], A[1])
            if o.attr and o.attr[0] == "rbf":  # a factorised Gaussian: the original's bound (codegen.rbf)
                r = Interval(max(r.lo, 0.0), min(r.hi, float(o.attr[1])))
        elif k == "neg":
            r = Interval(-A[0].hi, -A[0].lo)
        elif k == "abs":
            lo = 0.0 if A[0].lo <= 0 <= A[0].hi else min(abs(A[0].lo), abs(A[0].hi))
            r = Interval(lo, A[0].mag)
        elif k == "sgn":
            r = Interval(-1.0 if A[0].lo < 0 else 0.0, 1.0 if A[0].hi > 0 else 0.0)
        elif k == "sqrt":
            r = Interval(math.sqrt(max(A[0].lo, 0.0)), math.sqrt(max(A[0].hi, 0.0)))
        elif k == "cbrt":
            r = Interval(_cbrt(A[0].lo), _cbrt(A[0].hi))  # monotone
        elif k == "root":
            n = o.attr[0]
            r = Interval(max(A[0].lo, 0.0) ** (1 / n), max(A[0].hi, 0.0) ** (1 / n))
        elif k == "exp":
            r = Interval(math.exp(min(A[0].lo, 700.0)), math.exp(min(A[0].hi, 700.0)))
        elif k == "clamp":
            r = Interval(max(A[0].lo, A[1].lo), min(A[0].hi, A[2].hi))
            if r.lo > r.hi:
                r = Interval(A[1].lo, A[2].hi)
        elif k == "mulclamp":
            pr = _mul(A[0], A[1])
            r = Interval(max(pr.lo, A[2].lo), min(pr.hi, A[3].hi))
            if r.lo > r.hi:
                r = Interval(A[2].lo, A[3].hi)
        elif k == "div":
            b = A[1]
            if not (b.lo > 0 or b.hi < 0):
                raise ValueError(f"op {o.id} (div): the divisor's interval [{b.lo:g}, {b.hi:g}] contains zero: "
                                 "a division needs a divisor bounded away from zero")
            c = [A[0].lo / b.lo, A[0].lo / b.hi, A[0].hi / b.lo, A[0].hi / b.hi]
            r = Interval(min(c), max(c))
            qr = quadratic_root(p, o) if refine else None
            if qr is not None:
                x, P, P2 = (iv[i] for i in qr)
                # a < 0 (only an interval's slack): 2 a / (P + s) >= 2 a / P, and x < 0 where a < 0
                lo = quadratic_root_value(x.lo, P.hi, P2.hi) if x.lo >= 0 else 2 * x.lo / P.lo
                r = Interval(lo, quadratic_root_value(x.hi, P.lo, P2.lo) if x.hi >= 0 else 0.0)
        elif k == "ratio":
            r = Interval(0.0, 1.0)
        elif k == "interp":
            r = Interval(min(t.lo for t in A[1:]), max(t.hi for t in A[1:]))
        elif k == "gt" and o.id in forced:
            r = Interval(float(forced[o.id]), float(forced[o.id]))
        elif k == "gt" and refine and (A[0].hi <= A[1].lo or A[0].lo > A[1].hi):  # decided by the ranges
            r = Interval(float(A[0].lo > A[1].hi), float(A[0].lo > A[1].hi))
        elif k in ("gt", "or", "and", "not", "inrange", "setflag"):
            r = Interval(0.0, 1.0)
        elif k == "select" and o.args[0] in forced:
            r = A[1] if forced[o.args[0]] else A[2]
        elif k == "select" and refine and p.ops[o.args[0]].kind == "gt" and A[0].lo == A[0].hi:
            r = A[1] if A[0].lo else A[2]
        elif k == "select":
            r = Interval(min(A[1].lo, A[2].lo), max(A[1].hi, A[2].hi))
        elif k == "acc_add":
            v = var[o.attr[0]]
            r = Interval(v.lo, v.hi)
        else:
            raise ValueError(f"no range rule for op kind {k}")
        iv.append(r)
    return iv


@dataclass(frozen=True)
class QPlan:
    """Fraction bits of every op, parameter, input, state (int32; wide states int64)."""

    op_frac: list[int]
    var_frac: dict[str, int]
    intervals: list[Interval]


def plan(p: Program) -> QPlan:
    iv = analyse(p)
    var_frac: dict[str, int] = {}
    for v in p.inputs + p.params:
        var_frac[v.name] = v.frac if v.frac is not None else frac_for(max(abs(v.lo), abs(v.hi)))
    for v in p.states:
        mag = max(abs(v.lo), abs(v.hi))
        var_frac[v.name] = v.frac if v.frac is not None else frac_for(mag, ACC_BITS) if v.wide else frac_for(mag)
    f: list[int] = []
    for o, r in zip(p.ops, iv):
        if o.kind in ("input", "param", "state"):
            fr = var_frac[o.attr[0]]
        elif o.kind == "acc_read":
            fr = frac_for(r.mag)
        elif o.kind in ("gt", "or", "and", "not", "inrange", "setflag", "acc_add"):
            fr = 0
        elif o.kind == "clamp":
            fr = f[o.args[0]]  # compare and return in the input's format
        elif o.kind == "ratio":
            fr = 30  # [0, 1] in Q1.30
        elif o.kind == "interp":
            fr = f[o.args[1]]  # the table's format (every entry has the same)
            if any(f[i] != fr for i in o.args[1:]):
                raise ValueError(f"op {o.id} (interp): the table entries must share one Q format")
        else:
            fr = max(F_MIN, min(F_MAX, frac_for(r.mag)))
        if o.kind == "sqrt":  # isqrt(x << (2 f_y - f_x + 2)) must fit in 64 bits
            fr = min(fr, (31 + f[o.args[0]]) // 2)
        elif o.kind == "cbrt":
            fr = min(fr, (30 + f[o.args[0]]) // 3)
        elif o.kind == "root":
            n = o.attr[0]
            fr = min(fr, (33 - n + f[o.args[0]]) // n)
        elif o.kind == "exp":
            fr = min(fr, 30)
        elif o.kind == "div":  # the numerator a 2^s (s = f_y - f_a + f_b) stays below 2^61
            fa, fb = f[o.args[0]], f[o.args[1]]
            fr = min(fr, fa - fb + DIV_SHIFT)
            if fr - fa + fb < -DIV_SHIFT:
                raise ValueError(f"op {o.id} (div): result format {fr} too coarse for its operands")
        f.append(fr)
    return QPlan(f, var_frac, iv)


def signs(p: Program) -> list[int]:
    """Sign of every op that holds for every input, finite or not: +1 (>= 0 or NaN), -1 (<= 0
    or NaN), 0 unknown. IEEE arithmetic keeps these rules (a NaN can appear, never a value of
    the wrong sign), so a float kernel may drop a branch that such a value cannot take.
    Parameters take the sign of their validated range; inputs and states are unknown."""
    var = {v.name: v for v in p.params}
    out: list[int] = []
    for o in p.ops:
        S = [out[i] for i in o.args]
        k = o.kind
        s = 0
        if k == "param":
            v = var[o.attr[0]]
            s = 1 if v.lo >= 0 else -1 if v.hi <= 0 else 0
        elif k == "const":
            x = float(mpmath.mpf(o.attr[0]))
            s = 1 if x >= 0 else -1
        elif k == "mul":
            s = 1 if o.args[0] == o.args[1] else S[0] * S[1]
        elif k == "add":
            s = S[0] if S[0] == S[1] else 0
        elif k == "sub":
            s = S[0] if S[0] == -S[1] else 0
        elif k == "neg":
            s = -S[0]
        elif k in ("abs", "sqrt", "root", "exp"):
            s = 1
        elif k in ("cbrt", "sgn"):
            s = S[0]
        elif k == "div":
            s = S[0] * S[1]
        elif k == "ratio":
            s = 1
        elif k == "clamp":
            s = S[1] if S[1] == S[2] else 0
        elif k == "mulclamp":
            s = S[2] if S[2] == S[3] else 0
        elif k == "select":
            s = S[1] if S[1] == S[2] else 0
        out.append(s)
    return out
