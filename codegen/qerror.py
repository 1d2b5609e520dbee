"""Error bounds of every value of the op list against the exact law, per numeric format.

`codegen.ranges` bounds the exact values (intervals) and chooses the Q formats; this module
bounds, op by op, the absolute difference between what a format computes and the exact law
(real arithmetic, exact parameters, exact kernels) evaluated on the same inputs and state,
by forward error propagation over those intervals:

* loads: inputs and states carry no error (the law is evaluated on the values the step
  reads); parameters and constants carry the rounding of their literal;
* arithmetic: |a'b' - ab| <= |a| e_b + |b| e_a + e_a e_b with |a|, |b| from the intervals;
  sums add their errors; every rounding adds its own bound: half an LSB of the result's Q
  format where a shift rounds (add half, arithmetic shift), half an ulp of the largest value
  (plus half the smallest subnormal) in float;
* kernels: the roots by their Hölder bounds (|sqrt x' - sqrt x| <= sqrt|x' - x|,
  |cbrt x' - cbrt x| <= 2^(2/3) cbrt|x' - x|) or their derivative where the interval keeps
  away from zero, plus the kernel's own error (`KERNEL_ULP`: proved for the integer roots and
  the divisions, measured in docs/kernels.md for exp and the float kernels);
* decisions (sgn, comparisons, the input check) are discontinuous: a value downstream of one
  is bounded *given that the decision is taken as in the exact law*, which holds wherever the
  decided quantity lies farther from its threshold than its own error bound (`margin`). Each
  value lists the decisions it depends on; clamps are 1-Lipschitz and decide nothing, and a
  comparison the intervals decide for the exact and the computed values alike is none;
* the implicit laws' blocks as functions (codegen.ranges.quadratic_root, root_step): the root
  of x^2 + P x = a by its Lipschitz constant and its own rounding, s - xi = -sgn(xi) P x as
  1-Lipschitz; a comparison marked as a case split (Builder.gt(case=True), the dead zone) is
  propagated once per outcome (error_plan);
* clamps: at most the width of the hull of their bounds' exact and computed ranges (the range
  of every computed value is tracked alongside its error).

What the bounds assume: no narrowing saturates (the internal saturation flag Q_SAT is clear;
codegen.qbounds proves it for every narrowing it does not check) and the exact values lie in
the intervals of codegen.ranges (inputs in their declared ranges, states in their bounds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from decimal import ROUND_CEILING, Decimal
from typing import Any

import mpmath

from .formats import QLayout, float_literal, q_literal
from .ir import Program
from .ranges import analyse, quadratic_root, quadratic_root_value, root_step

#: unit roundoff (half an ulp, relative) and half the smallest subnormal, per float format
UNIT = {"f64": (2.0**-53, 2.0**-1075), "f32": (2.0**-24, 2.0**-150)}
#: kernel accuracy in ulp of the result (docs/kernels.md: sqrt f32 correctly rounded, sqrt f64,
#: cbrt and exp <= 0.94 ulp, n-th root <= 1.02 ulp), rounded up
KERNEL_ULP = {"f32": {"sqrt": 0.5, "cbrt": 1.0, "exp": 1.0, "root": 1.1},
              "f64": {"sqrt": 1.0, "cbrt": 1.0, "exp": 1.0, "root": 1.1}}
#: Q exp kernel: <= 0.94 LSB measured (fy = 30), stated as 1 LSB; below -22 it returns 0
Q_EXP_LSB = 1.0
Q_EXP_CUTOFF = math.exp(-22.0)
DECISIONS = ("sgn", "gt", "inrange")


@dataclass(frozen=True)
class ErrorPlan:
    """Per op: `err` (bound on |computed - exact|, given every decision in `deps` is taken as
    in the exact law), `deps` (the decision ops it depends on) and, for a decision op,
    `margin` (it is taken as in the exact law where the decided quantity lies farther than
    this from its threshold)."""

    fmt: str
    err: list[float]
    deps: list[frozenset[int]]
    margin: dict[int, float]

    def output(self, p: Program, name: str) -> tuple[float, frozenset[int]]:
        i = dict((v.name, j) for v, j in p.outputs)[name]
        return self.err[i], self.deps[i]


def _at_defaults(p: Program) -> Program:
    """The program with every parameter's range collapsed to its default value."""
    params = [replace(v, lo=float(v.default), hi=float(v.default)) for v in p.params]
    return Program(p.name, p.inputs, params, p.states, p.outputs, p.updates, p.ops, p.flags, p.effects)


def _hull(*r: tuple[float, float]) -> tuple[float, float]:
    return min(x[0] for x in r), max(x[1] for x in r)


def _widen(r: tuple[float, float], w: float) -> tuple[float, float]:
    """A computed range after a rounding of at most w: 0 is on every grid and rounding is
    monotone, so an end at 0 stays."""
    return (r[0] - w if r[0] != 0 else 0.0, r[1] + w if r[1] != 0 else 0.0)


def _cap(iv: list[Any], cr: list[tuple[float, float]], lo: int, hi: int, wlo: float, whi: float) -> float:
    """Width of an interval holding a clamp's exact and computed result alike: each is one of
    its bounds or lies between them (exact bounds in the intervals iv, computed ones in their
    computed ranges cr, widened by wlo, whi for their rounding into the result's format)."""
    a, b = _hull((iv[lo].lo, iv[lo].hi), (iv[hi].lo, iv[hi].hi), _widen(cr[lo], wlo), _widen(cr[hi], whi))
    return b - a


def _lsb(f: int) -> float:
    return 2.0 ** -f


def _half(sh: int, f: int) -> float:
    """Rounding of hosmc_q_shift64 by sh into format f: half an LSB where it shifts right."""
    return 0.5 * _lsb(f) if sh > 0 else 0.0


def _sqrt_prop(lo: float, e: float) -> float:
    if e <= 0:
        return 0.0
    h = math.sqrt(e)
    if lo > e:
        h = min(h, e / (math.sqrt(lo) + math.sqrt(lo - e)))
    return h


def _root_prop(lo: float, e: float, n: int) -> float:
    if e <= 0:
        return 0.0
    h = e ** (1.0 / n)
    if lo > e:
        h = min(h, e / (n * (lo - e) ** ((n - 1) / n)))
    return h


def _cbrt_prop(iv_lo: float, iv_hi: float, e: float) -> float:
    if e <= 0:
        return 0.0
    h = 2.0 ** (2.0 / 3.0) * e ** (1.0 / 3.0)
    m = iv_lo if iv_lo > 0 else -iv_hi if iv_hi < 0 else 0.0  # min |x| over the interval
    if m > e:
        h = min(h, e / (3.0 * (m - e) ** (2.0 / 3.0)))
    return h


def case_decisions(p: Program) -> list[int]:
    """The comparisons the builder marks as a case split (Builder.gt(case=True): the implicit
    differentiator's dead zone decides its multiplier and its root's argument): error_plan
    bounds every value once for each outcome, so that a branch's error meets only that
    branch's magnitudes (the multiplier's dead-zone error, a root that is 0 there)."""
    return [o.id for o in p.ops if o.kind == "gt" and o.attr == ("case",)]


def error_plan(p: Program, q: QLayout | None, fmt: str) -> ErrorPlan:
    """Forward error propagation through the op list in format `fmt` (f64, f32 or q), at the
    default parameters (the magnitudes come from the range analysis with every parameter at
    its default; the formats from the one with the validated parameter ranges).

    Case split: for each of the case_decisions d, the propagation runs once with d true and
    once with d false (selects on d take one branch, magnitudes from codegen.ranges with d
    forced); where d goes as in the law (it is among the value's decisions, and the cases
    assume no decision the value does not list) the larger of the two bounds holds, so every
    value's bound is the least of the unsplit one and those."""
    pd = _at_defaults(p)
    base = _propagate(p, q, fmt, analyse(pd, refine=True), {})
    err, margin = list(base.err), dict(base.margin)
    for d in case_decisions(p):
        cases = [_propagate(p, q, fmt, analyse(pd, {d: v}, refine=True), {d: v}) for v in (True, False)]
        # where the value assumes d, and every decision the cases assume
        holds = [d in dep and all(c.deps[i] <= dep for c in cases) for i, dep in enumerate(base.deps)]
        for i in range(len(err)):
            if holds[i]:
                err[i] = min(err[i], max(c.err[i] for c in cases))
        for k in margin:
            if holds[k]:
                margin[k] = min(margin[k], max(c.margin[k] for c in cases))
    return ErrorPlan(fmt, err, base.deps, margin)


def _propagate(p: Program, q: QLayout | None, fmt: str, iv: list[Any], forced: dict[int, bool]) -> ErrorPlan:
    """error_plan's propagation on the intervals iv, the decisions in `forced` taken as given."""
    isq = fmt == "q"
    if isq and q is None:
        raise ValueError("the q format's error plan needs its Q layout")
    f = q.plan.op_frac if isq and q is not None else [0] * len(p.ops)
    qops = q.op if isq and q is not None else [{}] * len(p.ops)
    var = {v.name: v for v in p.inputs + p.params + p.states}
    u, tiny = UNIT.get(fmt, (0.0, 0.0))
    err: list[float] = []
    deps: list[frozenset[int]] = []
    margin: dict[int, float] = {}
    kern: dict[int, float] = {}  # root ops: the kernel's own rounding
    arg_err: dict[int, float] = {}  # root ops: the error of the argument the kernel reads
    absr: dict[int, float] = {}  # abs ops: their own rounding
    cr: list[tuple[float, float]] = []  # range of each computed value
    fixed: dict[int, bool] = {}  # comparisons forced, or decided by the ranges
    own_x: dict[int, tuple[float, float, float]] = {}  # quadratic roots: own rounding, Lipschitz constant, max

    def frnd(mag: float) -> float:  # one float rounding of a value of magnitude <= mag
        return u * mag + tiny

    def moved(i: int, s: int, fto: int) -> float:
        """Error of op i after hosmc_q_shift64 by s into format fto: a literal (constant or
        parameter) by its actual rounded value, anything else its error plus the rounding."""
        o = p.ops[i]
        if o.kind in ("const", "param"):
            value = mpmath.mpf(o.attr[0]) if o.kind == "const" else mpmath.mpf(var[o.attr[0]].default)
            assert q is not None
            fo = f[i] if o.kind == "const" else q.plan.var_frac[o.attr[0]]
            raw = q_literal(value, fo)
            raw = (raw + (1 << (s - 1))) >> s if s > 0 else raw << -s
            return float(abs(mpmath.mpf(raw) / mpmath.mpf(2) ** fto - value))
        return err[i] + _half(s, fto)

    def literal_err(value: mpmath.mpf, frac: int) -> float:
        if isq:
            return float(abs(mpmath.mpf(q_literal(value, frac)) / mpmath.mpf(2) ** frac - value))
        return float(abs(mpmath.mpf(float_literal(value, fmt)) - value))

    def quad_root_err(o: Any, a: int, P: int, P2: int) -> float:
        """x = 2 a / (P + sqrt(P2 + 4 a)), the root of x^2 + P x = a, as one function: the
        exact root's Lipschitz constant 1 / sqrt(P^2 + 4 a_min) times a's error, plus the
        formula's own rounding at the computed a' (>= a - e_a): relative in float (positive
        terms, no cancellation), absolute in fixed point over a denominator >= P +
        sqrt(P^2 + 4 a_min)."""
        ea = err[a]
        pv, p2v = iv[P].hi, iv[P2].hi  # the defaults (exact values)
        s_lo = p2v + 4 * (max(iv[a].lo, 0.0) - ea)
        if s_lo <= 0:
            return math.inf
        xmax = quadratic_root_value(iv[a].hi + ea, pv, p2v)
        den_min = pv + math.sqrt(s_lo)
        num, den = o.args
        sq = next(i for i in p.ops[den].args if p.ops[i].kind == "sqrt")
        inner = p.ops[sq].args[0]
        m4 = next(i for i in p.ops[inner].args if i != P2)
        if isq:
            c2, c4 = (next(i for i in p.ops[m].args if i != a) for m in (num, m4))
            own_num = iv[a].mag * err[c2] + _half(qops[num]["sh"], f[num])
            own_m4 = iv[a].mag * err[c4] + _half(qops[m4]["sh"], f[m4])

            def own_sum(s: int, lit: int, own_other: float) -> float:  # literal + value with own error
                ds, x = qops[s], p.ops[s].args[0]
                F = f[x] - ds["sa"]
                sl, so = (ds["sa"], ds["sb"]) if x == lit else (ds["sb"], ds["sa"])
                return moved(lit, sl, F) + own_other + _half(so, F) + _half(ds["sh"], f[s])

            own_in = own_sum(inner, P2, own_m4)
            if qops[sq]["s"] + 2 < 0:
                own_in += _lsb(2 * f[sq] + 2)
            own_sq = _sqrt_prop(s_lo, own_in) + 0.5 * _lsb(f[sq])
            own_den = own_sum(den, P, own_sq)
            if own_den >= den_min:
                return math.inf
            own = (own_num + xmax * own_den) / (den_min - own_den) + 0.5 * _lsb(f[o.id])
        else:
            r_p, r_p2 = err[P] / pv, err[P2] / p2v
            r_in = max(r_p2, u) * (1 + u) + u  # P2 + 4 a': two positive terms, one rounding
            r_sq = r_in / (1 + math.sqrt(max(1 - r_in, 0.0)))  # |sqrt(1 + r) - 1|
            k_sq = KERNEL_ULP[fmt]["sqrt"] * 2 * u
            r_sq = r_sq + k_sq + r_sq * k_sq
            r_den = max(r_p, r_sq) * (1 + u) + u
            if r_den >= 1:
                return math.inf
            r_x = (u + r_den) / (1 - r_den)
            r_x = r_x + u + r_x * u
            own = r_x * xmax + tiny * (1 + 2 / den_min)  # a subnormal 2 a' or x
        own_x[o.id] = own, 1 / math.sqrt(s_lo), xmax
        return ea / math.sqrt(s_lo) + own

    def root_step_err(o: Any, d_o: dict[str, int], xi: int, x: int, P: int) -> float:
        """s - xi = -sgn(xi) P x(|xi|) (codegen.ranges.root_step) as one function: 1-Lipschitz
        in xi, plus the computed s' = sgn x'^2 at the computed xi': |x'^2 - x^2| <= 2 x_max dx
        + dx^2 with dx x's own rounding (and in fixed point |xi'|'s), then the roundings of
        the square, its sign and the difference (its exact value within P x_max)."""
        own, lip, xmax = own_x[x]
        s_op = o.args[0]
        ng, sq = p.ops[s_op].args[1:]
        qr = quadratic_root(p, p.ops[x])
        assert qr is not None
        ab = qr[0]  # |xi|
        dx = own + (lip * absr[ab] if isq else 0.0)
        e_s = 2 * xmax * dx + dx * dx
        if isq:
            ds = qops[s_op]
            e_s += _half(qops[sq]["sh"], f[sq]) + absr[ng] + max(_half(ds["sa"], f[s_op]), _half(ds["sb"], f[s_op]))
            F = f[s_op] - d_o["sa"]
            return e_s + _half(d_o["sa"], F) + err[xi] + _half(d_o["sb"], F) + _half(d_o["sh"], f[o.id])
        e_s += frnd(xmax * xmax + e_s)
        e = err[xi] + e_s
        return e + frnd(iv[P].hi * xmax + e)

    for o, d in zip(p.ops, qops):
        k = o.kind
        A = [err[i] for i in o.args]
        M = [iv[i].mag for i in o.args]
        dep: frozenset[int] = frozenset().union(*(deps[i] for i in o.args)) if o.args else frozenset()
        fy = f[o.id]
        mag = iv[o.id].mag
        e = 0.0
        comp: tuple[float, float] | None = None  # clamp, select: the hull of the computed choices
        if k in ("input", "state"):
            e = 0.0
        elif k == "param":
            v = var[o.attr[0]]
            e = literal_err(mpmath.mpf(v.default), q.plan.var_frac[v.name] if q is not None and isq else 0)
        elif k == "const":
            e = literal_err(mpmath.mpf(o.attr[0]), fy)
        elif k == "sub" and (rs := root_step(p, o)) is not None:
            e = root_step_err(o, d, *rs)
        elif k in ("add", "sub"):
            if isq:
                F = f[o.args[0]] - d["sa"]
                e = moved(o.args[0], d["sa"], F) + moved(o.args[1], d["sb"], F) + _half(d["sh"], fy)
            else:
                e = A[0] + A[1]
                e += frnd(mag + e)
        elif k == "mul" and o.attr and o.attr[0] == "rbf":  # a factorised Gaussian (codegen.rbf)
            e = _rbf_err(p, o, err, iv, fmt)
        elif k == "mul" and _power(p, o.args) is not None:
            e = _power_err(p, o.args, err, kern, arg_err, iv)
            e += _half(d["sh"], fy) if isq else frnd(mag + e)
        elif k in ("mul", "mulclamp"):
            if o.args[0] == o.args[1] and k == "mul":
                e = 2 * M[0] * A[0] + A[0] ** 2
            else:
                e = M[0] * A[1] + M[1] * A[0] + A[0] * A[1]
            if k == "mulclamp":  # the bounds aligned to the product's format, then one rounding
                fp = f[o.args[0]] + f[o.args[1]]
                if isq:
                    h = _half(d["sh"], fy)
                    elo, ehi = moved(o.args[2], d["slo"], fp) + h, moved(o.args[3], d["shi"], fp) + h
                    e = max(e + h, elo, ehi)
                else:
                    elo, ehi = A[2], A[3]
                    e = max(e + frnd(max(M[0] * M[1], mag) + e), elo, ehi)
                w = (_half(d["slo"], fp) + h, _half(d["shi"], fp) + h) if isq else (0.0, 0.0)
                e = min(e, _cap(iv, cr, o.args[2], o.args[3], *w))
                comp = _hull(_widen(cr[o.args[2]], w[0]), _widen(cr[o.args[3]], w[1]))
            else:
                e += _half(d["sh"], fy) if isq else frnd(mag + e)
        elif k in ("neg", "abs"):
            absr[o.id] = _half(d["sh"], fy) if isq else 0.0
            e = A[0] + absr[o.id]
        elif k == "sgn":
            margin[o.id] = A[0]
            dep = dep | {o.id}
            e = 0.0
        elif k in ("sqrt", "cbrt", "root"):
            n = {"sqrt": 2, "cbrt": 3}.get(k) or o.attr[0]
            ea = A[0]
            if isq and d["s"] + n < 0:  # the pre-shifted argument is truncated
                ea += _lsb(n * fy + n)
            lo = iv[o.args[0]].lo
            if k == "sqrt":
                e = _sqrt_prop(max(lo, 0.0), ea)
            elif k == "cbrt":
                e = _cbrt_prop(iv[o.args[0]].lo, iv[o.args[0]].hi, ea)
            else:
                e = _root_prop(max(lo, 0.0), ea, n)
            arg_err[o.id] = ea
            kern[o.id] = 0.5 * _lsb(fy) if isq else KERNEL_ULP[fmt][k] * 2 * frnd(mag + e)
            e += kern[o.id]
        elif k == "exp":
            ea = A[0]
            if isq and d["pre"]:
                ea += 0.5 * _lsb(d["fx"])
            top = math.exp(min(iv[o.args[0]].hi + ea, 700.0))
            e = top * ea
            g = _gaussian(p, o.args[0], var)
            if g is not None:  # exp(-k sum x_i^2): by its gradient, not by the argument's worst error
                kv, xs = g
                lin = kv * sum(2 * iv[x].mag * err[x] + err[x] ** 2 for x in xs)
                rho = max(err[o.args[0]] - lin, 0.0)  # the roundings of the argument itself
                gmax = 1.0 / math.sqrt(2.0 * math.e * kv)  # max of t exp(-k t^2)
                e = min(e, 2 * kv * gmax * sum(err[x] for x in xs) + math.exp(min(rho, 700.0)) * rho)
            e += Q_EXP_LSB * _lsb(fy) + Q_EXP_CUTOFF if isq else KERNEL_ULP[fmt]["exp"] * 2 * frnd(mag + e)
        elif k == "clamp":  # 1-Lipschitz in each argument; the bounds rounded into the format
            if isq:
                elo, ehi = moved(o.args[1], d["slo"], fy), moved(o.args[2], d["shi"], fy)
            else:
                elo, ehi = A[1], A[2]
            w = (_half(d["slo"], fy), _half(d["shi"], fy)) if isq else (0.0, 0.0)
            e = min(max(A[0], elo, ehi), _cap(iv, cr, o.args[1], o.args[2], *w))
            comp = _hull(_widen(cr[o.args[1]], w[0]), _widen(cr[o.args[2]], w[1]))
        elif k == "div" and (qr := quadratic_root(p, o)) is not None:
            e = quad_root_err(o, *qr)
        elif k == "div":
            b = iv[o.args[1]]
            bmin = min(abs(b.lo), abs(b.hi))
            if bmin <= A[1]:
                e = math.inf
            else:
                e = (A[0] + mag * A[1]) / (bmin - A[1])
            e += 0.5 * _lsb(fy) if isq else frnd(mag + e)
        elif k == "ratio":
            b = iv[o.args[1]]
            bmin = 0.0 if b.lo <= 0 <= b.hi else min(abs(b.lo), abs(b.hi))
            e = 1.0 if bmin <= A[1] else min(1.0, (A[0] + A[1]) / (bmin - A[1]))
            e += 3 * 2.0**-31 if isq else 2 * frnd(1.0)
        elif k == "interp":
            x0, step = mpmath.mpf(o.attr[0]), mpmath.mpf(o.attr[1])
            tab = [mpmath.mpf(var[p.ops[i].attr[0]].default) for i in o.args[1:]]
            slope = float(max(abs(tab[j + 1] - tab[j]) for j in range(len(tab) - 1)) / step)
            et = max(A[1:])
            ex = A[0]
            if isq:
                ex += _lsb(f[o.args[0]] - (d["k"] - d["kk"])) if d["kk"] < d["k"] else 0.0
                e = slope * ex + et + 0.5 * _lsb(fy)
            else:
                nt = len(tab)
                e = slope * (ex + float(step) * (nt - 1) * 4 * u) + et + 3 * frnd(mag + et)
            del x0
        elif k == "gt":
            m = A[0] + A[1]
            wa = wb = 0.0
            if isq:
                F = f[o.args[0]] - d["sa"]
                m = moved(o.args[0], d["sa"], F) + moved(o.args[1], d["sb"], F)
                wa, wb = _half(d["sa"], F), _half(d["sb"], F)
            margin[o.id] = m
            (alo, ahi), (blo, bhi) = _widen(cr[o.args[0]], wa), _widen(cr[o.args[1]], wb)
            if o.id in forced:
                fixed[o.id] = forced[o.id]
                dep = dep | {o.id}
            elif iv[o.id].lo == iv[o.id].hi and (ahi <= blo if iv[o.id].lo == 0 else alo > bhi):
                fixed[o.id] = bool(iv[o.id].lo)  # the ranges decide it, exact and computed alike
            else:
                dep = dep | {o.id}
        elif k == "inrange":
            m = A[0] + max(A[1], A[2])
            if isq:
                m += 2 * _lsb(min(f[o.args[0]], f[o.args[1]], f[o.args[2]]))
            margin[o.id] = m
            dep = dep | {o.id}
        elif k in ("or", "and", "not", "setflag"):
            e = 0.0
        elif k == "select" and o.args[0] in fixed:
            j = 1 if fixed[o.args[0]] else 2
            dep = deps[o.args[0]] | deps[o.args[j]]
            e = moved(o.args[j], d["sa" if j == 1 else "sb"], fy) if isq else A[j]
            w = _half(d["sa" if j == 1 else "sb"], fy) if isq else 0.0
            comp = _widen(cr[o.args[j]], w)
        elif k == "select":
            if isq:
                e = max(moved(o.args[1], d["sa"], fy), moved(o.args[2], d["sb"], fy))
            else:
                e = max(A[1], A[2])
            w = (_half(d["sa"], fy), _half(d["sb"], fy)) if isq else (0.0, 0.0)
            comp = _hull(_widen(cr[o.args[1]], w[0]), _widen(cr[o.args[2]], w[1]))
        elif k == "acc_read":
            e = _half(d["sh"], fy) if isq else 0.0
        elif k == "acc_add":
            st = var[o.attr[0]]
            e = M[0] * A[1] + M[1] * A[0] + A[0] * A[1]
            if isq and q is not None:
                e += _half(d["sh"], q.acc_frac[o.attr[0]])
            else:
                e += 2 * frnd(max(abs(st.lo), abs(st.hi)) + M[0] * M[1])
            e = max(e, A[2])
        else:
            raise ValueError(f"no error rule for op kind {k}")
        err.append(e)
        deps.append(dep)
        # the computed value's range: the exact one widened by the error, within the bounds
        # a clamp or a select holds it to (so that a clamp's cap does not grow with its bounds')
        lo_c, hi_c = iv[o.id].lo - e, iv[o.id].hi + e
        if comp is not None:
            lo_c, hi_c = max(lo_c, comp[0]), min(hi_c, comp[1])
        cr.append((lo_c, hi_c))
    return ErrorPlan(fmt, err, deps, margin)


#: ln of the smallest normal: exp_le0_* return 0 below it (docs/kernels.md)
LN_MIN_NORMAL = {"f64": math.log(2.0**-1022), "f32": math.log(2.0**-126)}


def _own(p: Program, i: int, iv: list[Any], fmt: str, leaves: set[int]) -> float:
    """The error of op i from its own roundings only: the rules of error_plan for const, add,
    sub and mul, the `leaves` (the Gaussians' inputs) taken as exact."""
    u, tiny = UNIT[fmt]
    o = p.ops[i]
    if i in leaves:
        return 0.0
    if o.kind == "const":
        v = mpmath.mpf(o.attr[0])
        return float(abs(mpmath.mpf(float_literal(v, fmt)) - v))
    if o.kind in ("add", "sub"):
        e = _own(p, o.args[0], iv, fmt, leaves) + _own(p, o.args[1], iv, fmt, leaves)
    elif o.kind == "mul":
        a, b = o.args
        ea, eb = _own(p, a, iv, fmt, leaves), _own(p, b, iv, fmt, leaves)
        e = iv[a].mag * eb + iv[b].mag * ea + ea * eb
    else:
        return math.inf  # not an op codegen.rbf builds over the Gaussians' inputs
    return e + u * (iv[i].mag + e) + tiny


def _rel(p: Program, i: int, iv: list[Any], fmt: str, leaves: set[int]) -> float:
    """Bound on the relative error of a product of exponentials and constants (the factors
    codegen.rbf builds) from their own roundings, where no factor flushes to 0: exp by the
    error of its argument (expm1 of it) and its kernel error; 1/x, x y one rounding each."""
    u = UNIT[fmt][0]
    o = p.ops[i]
    if o.kind == "const":
        v = mpmath.mpf(o.attr[0])
        return float(abs(mpmath.mpf(float_literal(v, fmt)) - v) / abs(v))
    if o.kind == "exp":
        ea = _own(p, o.args[0], iv, fmt, leaves)
        if iv[o.args[0]].hi + ea > 88.0:
            return math.inf  # could overflow in f32 (not a range the pass is meant for)
        ra, rk = math.expm1(ea), KERNEL_ULP[fmt]["exp"] * 2 * u
        return ra + rk + ra * rk
    if o.kind == "div" and p.ops[o.args[0]].kind == "const" and mpmath.mpf(p.ops[o.args[0]].attr[0]) == 1:
        r = _rel(p, o.args[1], iv, fmt, leaves)
        return math.inf if r >= 1 else r / (1 - r) + u
    if o.kind == "mul":
        ra, rb = _rel(p, o.args[0], iv, fmt, leaves), _rel(p, o.args[1], iv, fmt, leaves)
        return ra + rb + ra * rb + u
    return math.inf


def _rbf_err(p: Program, o: Any, err: list[float], iv: list[Any], fmt: str) -> float:
    """A factorised Gaussian h = (e_0 C) E^n = s exp(-k |x - c|^2) (codegen.rbf), exact value
    in [0, hi], computed from inputs x' with errors err(x_i): |h'(x') - h(x)| <=
    |h'(x') - h(x')| + |h(x') - h(x)|. The second term by the Gaussian's gradient (at most
    hi 2 k max t exp(-k t^2) per coordinate, as for the unfactorised exp); the first by the
    relative errors of the factors from their own roundings where e_0 is a normal number
    (subnormal intermediates: half the smallest subnormal each, amplified by E^n), and where
    e_0 flushes to 0 (its computed argument below ln of the smallest normal) by h(x') itself,
    at most hi exp(-k (r - dist)^2) at the distance r from c_0 where that happens."""
    if fmt not in UNIT:
        return math.inf
    u, tiny = UNIT[fmt]
    hi, dist = float(o.attr[1]), float(o.attr[2])
    a, pw = o.args
    e0 = p.ops[a].args[0]
    g = _gaussian(p, p.ops[e0].args[0], {})
    if g is None:
        return math.inf
    kv, xs = g
    leaves = set()
    for x in xs:  # the inputs x_i of the squares (x_i - c_0i)^2
        b = p.ops[x]
        leaves.add(b.args[0] if b.kind == "sub" and p.ops[b.args[1]].kind == "const" else x)
    rel = (1 + _rel(p, a, iv, fmt, leaves)) * (1 + _rel(p, pw, iv, fmt, leaves)) * (1 + u) - 1
    e = hi * rel + tiny * (1 + iv[pw].mag)
    t = LN_MIN_NORMAL[fmt] + _own(p, p.ops[e0].args[0], iv, fmt, leaves)  # flushed where h's argument < t
    if t < 0:
        e = max(e, hi * math.exp(-kv * max(math.sqrt(-t / kv) - dist, 0.0) ** 2))
    else:
        e = max(e, hi)
    gmax = 1.0 / math.sqrt(2.0 * math.e * kv)  # max of t exp(-k t^2)
    return e + hi * 2 * kv * gmax * sum(err[x] for x in leaves)


def _squares(p: Program, i: int) -> list[int] | None:
    """The x_j of a sum of squares sum x_j x_j (as the lowering builds |sigma - c_j|^2)."""
    o = p.ops[i]
    if o.kind == "mul" and o.args[0] == o.args[1]:
        return [o.args[0]]
    if o.kind == "add":
        a, b = _squares(p, o.args[0]), _squares(p, o.args[1])
        return a + b if a is not None and b is not None else None
    return None


def _gaussian(p: Program, i: int, var: dict[str, Any]) -> tuple[float, list[int]] | None:
    """(k, x) where op i is -k sum x_j^2 (k > 0, a parameter or constant), else None."""
    o = p.ops[i]
    if o.kind != "mul":
        return None
    for a, b in ((o.args[0], o.args[1]), (o.args[1], o.args[0])):
        kb = p.ops[b]
        if kb.kind in ("param", "const"):
            k = float(mpmath.mpf(kb.attr[0]) if kb.kind == "const" else var[kb.attr[0]].default)
            xs = _squares(p, a)
            if xs is not None and k < 0:
                return -k, xs
    return None


def _power(p: Program, args: tuple[int, ...]) -> str | None:
    """The signed powers the lowering builds as a product of an operand and a root of it
    (codegen.ir.Builder.spow): [x]^(2/3) = c |c| (c = cbrt x), [x]^(3/2) = x sqrt|x|,
    [x]^(4/3) = x cbrt|x|. Bounded as one function (its Hölder or Lipschitz constant), not as
    the product of two errors taken at their worst independently."""
    a, b = (p.ops[i] for i in args)
    for u, v in ((a, b), (b, a)):
        if u.kind == "cbrt" and v.kind == "abs" and v.args[0] == u.id:
            return "2/3"
        if v.kind in ("sqrt", "cbrt") and p.ops[v.args[0]].kind == "abs" and p.ops[v.args[0]].args[0] == u.id:
            return "3/2" if v.kind == "sqrt" else "4/3"
    return None


def _power_err(p: Program, args: tuple[int, ...], err: list[float], kern: dict[int, float],
               arg_err: dict[int, float], iv: list[Any]) -> float:
    kind = _power(p, args)
    a, b = (p.ops[i] for i in args)
    if kind == "2/3":
        c = a if a.kind == "cbrt" else b
        x = c.args[0]
        ex, r = arg_err[c.id], kern[c.id] + (err[(b if c is a else a).id] - err[c.id])  # + the abs rounding
        m = iv[x].mag
        lo = iv[x].lo if iv[x].lo > 0 else -iv[x].hi if iv[x].hi < 0 else 0.0
        hold = 2.0 ** (1.0 / 3.0) * ex ** (2.0 / 3.0) if ex > 0 else 0.0
        if lo > ex > 0:
            hold = min(hold, 2.0 / 3.0 * ex / (lo - ex) ** (1.0 / 3.0))
        mc = (m + ex) ** (1.0 / 3.0)
        return hold + 2 * (mc + r) * r
    u, v = (a, b) if b.kind in ("sqrt", "cbrt") else (b, a)
    ex = err[u.id]
    m = iv[u.id].mag + ex
    rho = arg_err[v.id] - err[v.args[0]] + (err[v.args[0]] - ex)  # truncation and abs rounding
    if kind == "3/2":
        return 1.5 * math.sqrt(m) * ex + m * (kern[v.id] + (math.sqrt(rho) if rho > 0 else 0.0))
    return 4.0 / 3.0 * m ** (1.0 / 3.0) * ex + m * (kern[v.id] + (2.0 ** (2.0 / 3.0) * rho ** (1.0 / 3.0) if rho > 0 else 0.0))


def stated(e: float) -> float:
    """A bound as the header and `--describe` state it: rounded up to 3 significant digits (so
    the text does not depend on the last bits of a platform's libm)."""
    if e == 0 or not math.isfinite(e):
        return e
    d = Decimal(e)
    step = Decimal(10) ** (d.adjusted() - 2)
    return float((d / step).to_integral_value(rounding=ROUND_CEILING) * step)


def error_line(p: Program, ep: ErrorPlan, name: str) -> str:
    """The bound of an output as one line (the header and `--describe` print it)."""
    e, dep = ep.output(p, name)
    line = f"|error| vs the exact law <= {stated(e):.3g} at the default parameters"
    if dep:
        sw = [ep.margin[i] for i in dep if p.ops[i].kind == "sgn"]
        line += (f", where its {len(dep)} decisions go as in the law (each where its argument is farther "
                 f"from the threshold than its own bound{f'; sgn: |argument| > {stated(max(sw)):.3g}' if sw else ''})")
    return line

