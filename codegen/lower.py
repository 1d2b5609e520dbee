"""Lowering: the derived SymPy expressions and the spec -> one Program (the op list).

Subexpressions that depend on the gains only (l1^(3/2), l2^4, ...) become parameters whose
values are computed once here at 60 digits; everything that depends on sigma becomes ops.
Signed powers are lowered by their exponent (integer powers by multiplication,
[x]^(3/2) = x sqrt|x|, [x]^(4/3) = x cbrt|x|, [x]^(1/3) = cbrt x, ...).
"""

from __future__ import annotations

import re
from typing import Any, Callable

import mpmath
import sympy as sp

from .derive import AbsPow, Derivation, SignedPow
from .ir import Builder
from .spec import IoSignal, Spec


def _pname(e: sp.Expr) -> str:
    """A C identifier that says what a gain-only coefficient is: l1**(3/2) -> l1_pow_3_2."""
    s = str(e).replace("**", "_pow_").replace("*", "_x_").replace("/", "_")
    s = re.sub(r"[()\s]", "", s).replace("-", "neg_").replace(".", "p")
    return s


class ExprLowering:
    """Lowers SymPy expressions over sigma (inputs) and gains (parameters) into a Builder."""

    def __init__(self, b: Builder, inputs: dict[sp.Symbol, int], gains: dict[sp.Symbol, float],
                 param_range: Callable[[mpmath.mpf], tuple[float, float]]) -> None:
        self.b = b
        self.inputs = inputs
        self.gains = gains
        self.param_range = param_range
        self.memo: dict[sp.Expr, int] = {}

    def _is_param(self, e: sp.Expr) -> bool:
        fs = e.free_symbols
        return bool(fs) and not (fs & set(self.inputs)) and fs <= set(self.gains)

    def param(self, e: sp.Expr) -> int:
        val = mpmath.mpf(sp.N(e.subs({k: sp.Float(v, 60) for k, v in self.gains.items()}), 60))
        lo, hi = self.param_range(val)
        return self.b.param(_pname(e), val, lo, hi, "-", f"{e} (from the spec's gains)")

    def __call__(self, e: sp.Expr) -> int:
        if e in self.memo:
            return self.memo[e]
        out = self._lower(e)
        self.memo[e] = out
        return out

    def _lower(self, e: sp.Expr) -> int:
        b = self.b
        if e in self.inputs:
            return self.inputs[e]
        if self._is_param(e):
            return self.param(e)
        if e.is_Number:
            return b.const(mpmath.mpf(sp.N(e, 60)))
        if isinstance(e, SignedPow):
            a = sp.Rational(e.args[1])
            return b.spow(self(e.args[0]), int(a.p), int(a.q))
        if isinstance(e, AbsPow):
            a = sp.Rational(e.args[1])
            return b.apow(self(e.args[0]), int(a.p), int(a.q))
        if isinstance(e, sp.sign):
            return b.sgn(self(e.args[0]))
        if isinstance(e, sp.Abs):
            return b.abs(self(e.args[0]))
        if isinstance(e, sp.exp):
            return b.exp(self(e.args[0]))
        if e.is_Add:
            acc: int | None = None
            for t in e.args:  # SymPy's canonical order: deterministic for a pinned version
                c, rest = t.as_coeff_Mul()
                negative = c.is_negative
                term = self(-t) if negative else self(t)
                if acc is None:
                    acc = b.neg(term) if negative else term
                else:
                    acc = b.sub(acc, term) if negative else b.add(acc, term)
            assert acc is not None
            return acc
        if e.is_Mul:
            c, rest = e.as_coeff_Mul()
            if c == -1:
                return b.neg(self(rest))
            params = [f for f in sp.Mul.make_args(rest) if self._is_param(f)]
            others = [f for f in sp.Mul.make_args(rest) if not self._is_param(f)]
            coeff = sp.Mul(c, *params)
            acc = None
            for f in others:
                v = self(f)
                acc = v if acc is None else b.mul(acc, v)
            if coeff != 1:
                k = self.param(coeff) if params else b.const(mpmath.mpf(sp.N(coeff, 60)))
                acc = k if acc is None else b.mul(acc, k)
            assert acc is not None
            return acc
        if e.is_Pow:
            base, ex = e.args
            if ex.is_Integer and ex > 0:
                return b.ipow(self(base), int(ex))
            if ex == sp.Rational(1, 2):
                return b.sqrt(self(base))
        raise ValueError(f"cannot lower {type(e).__name__}: {e}")


def spec_param(b: Builder, spec: Spec, name: str, key: str, value: Any = None, index: int | None = None,
               lo: float | None = None, hi: float | None = None) -> int:
    """A parameter that is a spec field (or one entry of it), documented by the spec's own
    unit and description. Range default: [min(0, 2v), max(0, 2v)]."""
    if value is None:
        sec, _, fname = key.partition(".")
        value = getattr(getattr(spec, sec), fname)
        if index is not None:
            value = value[index]
    v = float(mpmath.mpf(value))
    unit, desc = spec.doc(key, index)
    return b.param(name, value, min(0.0, 2 * v) if lo is None else lo, max(0.0, 2 * v) if hi is None else hi,
                   unit, desc)


def io_input(b: Builder, s: IoSignal) -> int:
    """A controller input as the I/O contract declares it (range, unit, Q fraction, doc): the
    raw value as received. Lowerings take :func:`checked_inputs` instead."""
    return b.input(s.name, s.min, s.max, s.unit, s.description, frac=s.frac)


def checked_inputs(b: Builder, spec: Spec) -> list[int]:
    """Every input as the law may use it (issue 12): a sample that is not finite or lies beyond
    [min - margin, max + margin] is invalid (flag IN_BAD) and replaced by the last valid sample
    of that input, held in the state (`<name>_last`; before the first valid sample the row's
    `hold`); a valid sample is clamped to [min, max] (flag IN_CLAMP when it had to). After
    `io.fault_after` consecutive samples with an invalid input the fault flag IN_FAULT is
    raised (and stays while they continue): the hosts act on it. So a bad value never reaches
    a filter, the differentiator or the adaptation, in any format."""
    io = spec.io
    b.flag("IN_BAD", "an input was not finite or beyond its declared range by more than its margin: the last "
           "valid sample was used")
    b.flag("IN_CLAMP", "a valid input outside its declared range (within the margin) was clamped to it")
    b.flag("IN_FAULT", "io.fault_after consecutive samples had an invalid input (the host should hold, then go safe)")
    used, bad = [], None
    for s in io.inputs:
        x = io_input(b, s)
        m = io.margin(s)
        ok = b.inrange(x, b.const(s.min - m), b.const(s.max + m))
        lo, hi = b.const(s.min), b.const(s.max)
        last = b.state(f"{s.name}_last", io.hold(s), s.min, s.max, s.unit,
                       f"last valid sample of {s.name} (the value used when a sample is invalid)")
        xc = b.clamp(x, lo, hi, "")
        # outside [lo, hi] as the clamp's own two comparisons (x < lo, x > hi): the C compiler
        # shares them with the clamp (not inrange: !(x >= lo && x <= hi) differs at NaN)
        b.setflag(b.and_(ok, b.or_(b.gt(lo, x), b.gt(x, hi))), "IN_CLAMP")
        v = b.select(ok, xc, last)
        b.update(f"{s.name}_last", v)
        used.append(v)
        nb = b.not_(ok)
        bad = nb if bad is None else b.or_(bad, nb)
    assert bad is not None
    b.setflag(bad, "IN_BAD")
    n = io.fault_after
    count = b.state("bad_count", 0.0, 0.0, float(n), "samples", "consecutive samples with an invalid input (saturates)")
    cnt1 = b.add(count, b.const(1))
    nxt = b.select(bad, b.select(b.gt(cnt1, b.const(n)), b.const(n), cnt1), b.const(0))
    b.update("bad_count", nxt)
    b.setflag(b.not_(b.gt(b.const(n), nxt)), "IN_FAULT")
    return used


def gain_param_range(val: mpmath.mpf) -> tuple[float, float]:
    """Valid range of a gain-derived coefficient: same sign, up to twice the default."""
    v = float(val)
    return (0.0, 2.0 * v) if v >= 0 else (2.0 * v, 0.0)


def chain_law(b: Builder, d: Derivation, spec: Spec, sigma: list[int], adapt: int | None = None,
              build_updates: bool = True, u0: int | None = None) -> dict[str, Any]:
    """u = u0 - w^T h(sigma), u0 = -l_r sgn(sw), w <- w + Ts eta dV0/dsigma_r h (clamped).

    adapt: a boolean op; where false the weights stay frozen (anti-windup). With
    build_updates False the caller adds the weight updates itself from the returned g, h."""
    c, rb = spec.controller, spec.rbfnn
    gains = dict(zip(d.gains, c.gains))
    low = ExprLowering(b, dict(zip(d.sigma, sigma)), gains, gain_param_range)
    sw = low(d.switching_argument)
    lr = low.param(d.gains[-1])
    if u0 is None:  # the paper's explicit relay (the implicit law comes in from codegen.implicit)
        u0 = b.neg(b.mul(b.sgn(sw), lr))
    # Gaussian basis, paper eq. (6): h_j = exp(-|sigma - c_j|^2 / (2 r_j^2)) / (sqrt(2 pi) r_j),
    # on sigma clipped to +-sigma_clip: beyond it every Gaussian is negligible (spec
    # rbfnn.sigma_clip), and the clip bounds |sigma - c_j|^2, so that its Q format resolves the
    # Gaussians (issue 12: unclipped, the FOWT's squared distance was held in Q6)
    clip = spec_param(b, spec, "sigma_clip", "rbfnn.sigma_clip", lo=0.0, hi=rb.sigma_clip)
    nclip = b.neg(clip)
    sig_nn = [b.clamp(s, nclip, clip, "") for s in sigma]
    # The network's geometry (centres, widths) is the spec's structure, as a hand coder's
    # #defines: literals, not parameters, so that equal values are one op (one -1/(2 r^2) and
    # one 1/(sqrt(2 pi) r) for equal widths), a zero coordinate costs no subtraction (s - 0 is
    # s in every format) and nothing is loaded per Gaussian. Changing it means `make gen`.
    h = []
    for cen, rj in zip(rb.centers, rb.widths):
        d2: int | None = None
        for s, ci in zip(sig_nn, cen):
            diff = s if ci == 0 else b.sub(s, b.const(ci))
            sq = b.mul(diff, diff)
            d2 = sq if d2 is None else b.add(d2, sq)
        assert d2 is not None
        # the exponent's sign is folded into the constant: one op less per neuron
        k = -mpmath.mpf(1) / (2 * mpmath.mpf(rj) ** 2)
        sc = mpmath.mpf(1) / (mpmath.sqrt(2 * mpmath.pi) * rj)
        h.append(b.mul(b.exp(b.mul(d2, b.const(k))), b.const(sc)))
    wl = rb.weight_limit
    ws = [b.state(f"w{j}", 0.0, -wl, wl, "control units", f"RBFNN weight w_{j}", wide=True) for j in range(1, len(h) + 1)]
    unn: int | None = None
    for wj, hj in zip(ws, h):
        t = b.mul(wj, hj)
        unn = t if unn is None else b.add(unn, t)
    assert unn is not None
    u = b.sub(u0, unn)
    # dV0/dsigma_r = psi_r: "psi" (eq. 39) and "v0" (the derivative of Hong's V0) are the same
    # expression (test_derive proves it), lowered in its definition form
    # [sigma_r]^beta - [v_(r-1)]^beta, beta = 2r - 2: integer powers of two degree-1 terms
    # that the switching argument already computed, so no root is evaluated twice. The
    # adaptation clamps both terms to +-sigma_clip: beyond, every Gaussian is negligible, and
    # the clamp bounds psi_r's range so that its Q format resolves it. The clip is silent: it
    # is where the network is inert, not a limit the loop runs into (the FOWT's sigma_3 leaves
    # +-sigma_clip in about half the samples of the paper scenario).
    r = spec.order
    if r == 1:
        dv = b.sgn(sigma[0])
    else:
        beta = int(d.ex.beta[r - 1])
        v_prev = low(d.v[r - 2])
        dv = b.sub(b.spow(sig_nn[-1], beta, 1), b.spow(b.clamp(v_prev, nclip, clip, ""), beta, 1))
    pl = spec_param(b, spec, "psi_limit", "rbfnn.psi_limit", lo=0.0, hi=2.0 * rb.psi_limit)
    b.flag("PSI_SAT", "dV0/dsigma_r clamped to +-psi_limit in the adaptation")
    b.flag("W_SAT", "an RBFNN weight hit +-weight_limit")
    dvc = b.clamp(dv, b.neg(pl), pl, "PSI_SAT")
    psi_out = dvc  # the output a host reads: the psi_r the adaptation uses (its range resolves it)
    eta_ts = b.param("eta_ts", mpmath.mpf(rb.eta) * mpmath.mpf(c.sample_time), 0.0,
                     max(2.0 * rb.eta * c.sample_time, 1e-3 * c.sample_time), "-", "eta * Ts (forward Euler)")
    g = b.mul(eta_ts, dvc)
    if adapt is not None:
        g = b.select(adapt, g, b.const(0))
    wlp = spec_param(b, spec, "weight_limit", "rbfnn.weight_limit", lo=0.0, hi=wl)
    upd = {f"w{j}": b.acc_add(f"w{j}", g, hj, wlp, "W_SAT") for j, hj in enumerate(h, 1)} if build_updates else {}
    return {"u": u, "u0": u0, "unn": unn, "psi": psi_out, "sw": sw, "h": h, "g": g, "weight_limit": wlp,
            **{f"upd_{k}": v for k, v in upd.items()}}


