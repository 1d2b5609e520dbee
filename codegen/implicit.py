"""Hong's HOSMC and Levant's differentiator discretised explicitly or implicitly, as ops.

The op-list form of sim_python.implicit_hosm (the float64 twin; docs/discretization.md is the
derivation), for any order: only + - * /, comparisons, selects, roots of the law's exponents
and fixed iteration counts, so time stays bounded and every format computes the same steps.

Chain law (order r, gains l, backward-Euler step h in the chain's time) on the admissible
interval [u_lo, u_hi] (None: [-l_r, l_r]):

- explicit: u = clamp(-l_r sgn(sw(sigma)), lo, hi);
- implicit: xi = T_h sigma; r = 1: u = -xi_1 / h; r = 2: the closed form (one square root,
  one division bounded away from zero); r >= 3: g(u) = sw(a + b u) bracketed on [lo, hi]
  (split at 0), then a fixed number of Illinois steps, each m = lo + (hi - lo) t with the
  ratio t = g_lo / (g_lo - g_hi) in [0, 1]; the result projected onto [lo, hi].

Differentiator (order n, k_i = kappa_i L^((i+1)/(n+1)), step h = Ts): explicit forward Euler,
or the implicit step: c = sum_i h^i zeta_i - f, multiplier m = sgn c outside the dead zone
|c| <= h^(n+1) k_n and c / (h^(n+1) k_n) inside it, x >= 0 the root of
x^(n+1) + sum_{i<n} h^(i+1) k_i x^(n-i) = max(|c| - h^(n+1) k_n, 0) (n = 1: closed form;
else Newton from the least term-wise upper bound, each iterate clamped to [0, previous]),
zeta_n' = zeta_n - h k_n m, zeta_i' = zeta_i + h zeta_{i+1}' - h k_i m x^(n-i); outputs
x_i = sum_j m_ij h^(j-i) zeta_j (Newton's backward-difference map).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import mpmath

from .derive import Derivation
from .discrete import backward_euler_map, newton_output_map
from .ir import Builder
from .lower import ExprLowering, gain_param_range


def _f(x: Any) -> mpmath.mpf:
    return mpmath.mpf(x.numerator) / x.denominator if hasattr(x, "numerator") else mpmath.mpf(x)


class ChainLawOps:
    """Builds Hong's law for one chain (derivation d, gains) into the builder."""

    def __init__(self, b: Builder, d: Derivation, gains: tuple[float, ...], scheme: str, h: Any,
                 iterations: int, prefix: str = "law") -> None:
        self.b, self.d, self.gains = b, d, dict(zip(d.gains, gains))
        self.r = d.order
        self.scheme, self.iterations = scheme, iterations
        self.h = mpmath.mpf(h)
        self.prefix = prefix
        r = self.r
        self.lr = ExprLowering(b, {}, self.gains, gain_param_range).param(d.gains[-1])
        self.ph = {k: self._p(f"{prefix}_h_pow{k}", self.h ** k, f"h^{k}, h = horizon / T (the law's step)")
                   for k in range(1, r + 1)}
        self.inv_h = self._p(f"{prefix}_inv_h", 1 / self.h, "1/h (the law's step)")

    def _p(self, name: str, v: Any, desc: str, unit: str = "-", away: bool = False) -> int:
        """A derived constant; valid range [0, 2v] (away: [v/2, 2v], part of a divisor)."""
        fv = float(v)
        if away:
            return self.b.param(name, v, fv / 2, 2 * fv, unit, desc)
        return self.b.param(name, v, min(0.0, 2 * fv), max(0.0, 2 * fv), unit, desc)

    def sw(self, sigma: list[int]) -> int:
        """Hong's degree-1 switching argument sigma_r - v_(r-1)(sigma) of op values."""
        low = ExprLowering(self.b, dict(zip(self.d.sigma, sigma)), self.gains, gain_param_range)
        return low(self.d.switching_argument)

    def __call__(self, sigma: list[int], u_lo: int | None = None, u_hi: int | None = None) -> int:
        b = self.b
        lr, nlr = self.lr, b.neg(self.lr)
        lo = nlr if u_lo is None else b.max_(nlr, u_lo)
        hi = lr if u_hi is None else b.min_(lr, u_hi)
        u = self._law(sigma, lo, hi)
        if u_lo is None or u_hi is None:
            return u
        # disjoint: the caller's interval wins (its bound nearest to [-l_r, l_r])
        assert u_lo is not None and u_hi is not None
        disjoint = b.gt(lo, hi)
        nearest = b.select(b.gt(nlr, u_hi), u_hi, u_lo)
        return b.select(disjoint, nearest, u)

    # ------------------------------------------------------------------ the law
    def _clamp(self, u: int, lo: int, hi: int) -> int:
        return self.b.clamp(u, lo, hi, "")

    def _law(self, sigma: list[int], lo: int, hi: int) -> int:
        b, r = self.b, self.r
        if self.scheme == "explicit":
            u = b.neg(b.mul(b.sgn(self.sw(sigma)), self.lr))
            return self._clamp(u, lo, hi)
        t = backward_euler_map(r)
        xi = []
        for i in range(r):
            acc = sigma[i]
            for j in range(i + 1, r):
                if t[i][j] != 0:
                    k = self._p(f"{self.prefix}_t{i + 1}{j + 1}", _f(t[i][j]) * self.h ** (j - i),
                                f"T_h[{i + 1}][{j + 1}] = {t[i][j]} h^{j - i}")
                    acc = b.add(acc, b.mul(k, sigma[j]))
            xi.append(acc)
        if r == 1:
            return self._clamp(b.mul(b.neg(xi[0]), self.inv_h), lo, hi)
        if r == 2:
            return self._root2(xi, lo, hi)
        return self._illinois(xi, lo, hi)

    def _root2(self, xi: list[int], lo: int, hi: int) -> int:
        """|s| = q^2, q = 2 |xi_1| / (h l_1 + sqrt(h^2 l_1^2 + 4 |xi_1|)), sgn s = sgn xi_1;
        u = ((s - xi_1) / h - xi_2) / h (sim_python.implicit_hosm.ChainLaw._root2)."""
        b = self.b
        l1 = list(self.gains.values())[0]
        hl = self.h * mpmath.mpf(l1)
        p_hl = self._p(f"{self.prefix}_h_l1", hl, "h l_1", away=True)
        p_hl2 = self._p(f"{self.prefix}_h2_l1_2", hl * hl, "h^2 l_1^2")
        ax = b.abs(xi[0])
        four = b.const(4)
        two = b.const(2)
        q = b.div(b.mul(two, ax), b.add(p_hl, b.sqrt(b.add(p_hl2, b.mul(four, ax)))))
        qq = b.mul(q, q)
        s = b.select(b.gt(b.const(0), xi[0]), b.neg(qq), qq)
        # the last product projected onto [lo, hi] (one op: fixed point keeps the format of [lo, hi])
        return b.mulclamp(b.sub(b.mul(b.sub(s, xi[0]), self.inv_h), xi[1]), self.inv_h, lo, hi)

    def _g(self, a: list[int], bb: list[int], u: int | None) -> int:
        s = a if u is None else [self.b.add(ai, self.b.mul(bi, u)) for ai, bi in zip(a, bb)]
        return self.sw(s)

    def _illinois(self, xi: list[int], lo: int, hi: int) -> int:
        b, r = self.b, self.r
        zero = b.const(0)
        half = b.const(mpmath.mpf(1) / 2)
        # xi_{k+1}(u) = a + b u: a_i = sum_{j>=i} h^(j-i) xi_j, b_i = h^(r-i+1)
        a = []
        for i in range(r):
            acc = xi[i]
            for j in range(i + 1, r):
                acc = b.add(acc, b.mul(self.ph[j - i], xi[j]))
            a.append(acc)
        bv = [self.ph[r - i] for i in range(r)]
        g_lo, g_hi = self._g(a, bv, lo), self._g(a, bv, hi)
        sat_hi = b.not_(b.gt(g_hi, zero))
        sat_lo = b.not_(b.gt(zero, g_lo))
        split = b.and_(b.gt(zero, lo), b.gt(hi, zero))
        g0 = self._g(a, bv, None)
        pos0, neg0 = b.and_(split, b.gt(g0, zero)), b.and_(split, b.gt(zero, g0))
        found0 = b.and_(split, b.not_(b.or_(b.gt(g0, zero), b.gt(zero, g0))))
        l_, h_ = b.select(neg0, zero, lo), b.select(pos0, zero, hi)
        gl, gh = b.select(neg0, g0, g_lo), b.select(pos0, g0, g_hi)
        prev_up = prev_dn = None
        m = l_
        for _ in range(self.iterations):
            t = b.ratio(gl, b.sub(gl, gh))
            m = b.clamp(b.add(l_, b.mul(b.sub(h_, l_), t)), l_, h_, "")
            gm = self._g(a, bv, m)
            up, dn = b.gt(gm, zero), b.gt(zero, gm)
            hit = b.not_(b.or_(up, dn))
            # up: hi = m, g_hi = g_m (halve g_lo when hi moved last time too); dn: mirror;
            # g_m = 0: the bracket collapses onto m
            gl_half = b.mul(gl, half) if prev_up is not None else gl
            gh_half = b.mul(gh, half) if prev_dn is not None else gh
            gl_up = b.select(prev_up, gl_half, gl) if prev_up is not None else gl
            gh_dn = b.select(prev_dn, gh_half, gh) if prev_dn is not None else gh
            n_l = b.select(b.or_(dn, hit), m, l_)
            n_h = b.select(b.or_(up, hit), m, h_)
            n_gl = b.select(up, gl_up, b.select(dn, gm, zero))
            n_gh = b.select(dn, gh_dn, b.select(up, gm, zero))
            l_, h_, gl, gh = n_l, n_h, n_gl, n_gh
            prev_up, prev_dn = up, dn
        return b.select(sat_hi, hi, b.select(sat_lo, lo, b.select(found0, zero, m)))


@dataclass
class DiffOps:
    """The differentiator's ops: next state (clamped) and outputs."""

    state_next: list[int]
    outputs: list[int]


def differentiator(b: Builder, f: int, z: list[int], scheme: str, lipschitz: float, kappa: tuple[float, ...],
                   h: float, newton_steps: int, zmax: list[int], pname: Callable[[str], str] = lambda s: s,
                   flag: str = "EST_SAT") -> DiffOps:
    """One step of Levant's differentiator of order n = len(z) - 1 on the sample f (ops),
    state z (ops); zmax: the state bounds (param ops). Returns the clamped next state and the
    outputs x_0..x_n (the estimates of f, f', ..)."""
    n = len(z) - 1
    hm = mpmath.mpf(h)
    L = mpmath.mpf(lipschitz)
    k = [mpmath.mpf(kappa[i]) * L ** (mpmath.mpf(i + 1) / (n + 1)) for i in range(n + 1)]

    def prm(name: str, v: Any, desc: str, unit: str = "-", away: bool = False) -> int:
        fv = float(v)
        if away:  # part of a divisor: bounded away from zero
            return b.param(pname(name), v, fv / 2, 2 * fv, unit, desc)
        return b.param(pname(name), v, min(0.0, 2 * fv), max(0.0, 2 * fv), unit, desc)

    zero = b.const(0)
    hk = [prm(f"diff_hk{i}", hm * k[i], f"h k_{i}, k_{i} = kappa_{i} L^({i + 1}/{n + 1})") for i in range(n + 1)]
    nxt: list[int] = [0] * (n + 1)
    if scheme == "explicit":
        e = b.sub(z[0], f)
        p_h = prm("diff_h", hm, "h = Ts (the differentiator's step)", "s")
        for i in range(n):
            # z_i + h (-k_i [e]^((n-i)/(n+1)) + z_{i+1})
            ki = prm(f"diff_k{i}", k[i], f"k_{i} = kappa_{i} L^({i + 1}/{n + 1})")
            term = b.add(b.neg(b.mul(ki, b.spow(e, n - i, n + 1))), z[i + 1])
            nxt[i] = b.add(z[i], b.mul(p_h, term))
        nxt[n] = b.sub(z[n], b.mul(hk[n], b.sgn(e)))
        nxt = [b.clamp(v, b.neg(zm), zm, flag) for v, zm in zip(nxt, zmax)]
        return DiffOps(nxt, list(nxt))
    hp = [prm(f"diff_h_pow{j}", hm ** j, f"h^{j}", "s") for j in range(1, n + 2)]  # hp[j-1] = h^j
    c = z[0]
    for i in range(1, n + 1):
        c = b.add(c, b.mul(hp[i - 1], z[i]))
    c = b.sub(c, f)
    dead = hm ** (n + 1) * k[n]
    D = prm("diff_dead", dead, f"h^{n + 1} k_{n}: the dead zone of the implicit step")
    invD = prm("diff_inv_dead", 1 / dead, f"1 / (h^{n + 1} k_{n})")
    ac = b.abs(c)
    outside = b.gt(ac, D, case=True)  # qerror: the multiplier's error meets x only outside
    m = b.select(outside, b.sgn(c), b.mul(b.clamp(c, b.neg(D), D, ""), invD))
    R = b.select(outside, b.sub(ac, D), zero)
    q = [hm ** (i + 1) * k[i] for i in range(n)]  # x^(n+1) + sum_i q_i x^(n-i) = R
    if n == 1:
        q0 = prm("diff_q0", q[0], "h k_0", away=True)
        q02 = prm("diff_q0_2", q[0] ** 2, "(h k_0)^2")
        x = b.div(b.mul(b.const(2), R), b.add(q0, b.sqrt(b.add(q02, b.mul(b.const(4), R)))))
    else:
        qp = [prm(f"diff_q{i}", q[i], f"h^{i + 1} k_{i}", away=True) for i in range(n)]
        x = b.root(R, n + 1) if n + 1 != 3 else b.cbrt(R)
        for i in range(n):
            kk = n - i
            ratio_ = b.mul(R, prm(f"diff_inv_q{i}", 1 / q[i], f"1 / (h^{i + 1} k_{i})"))
            bound = ratio_ if kk == 1 else b.cbrt(ratio_) if kk == 3 else b.root(ratio_, kk)
            x = b.select(b.gt(x, bound), bound, x)
        coef = {j: b.const(j) for j in range(1, n + 2)}
        for _ in range(newton_steps):
            pw = {1: x}
            for j in range(2, n + 2):
                pw[j] = b.mul(pw[j - 1], x)
            p = pw[n + 1]
            dp = b.mul(coef[n + 1], pw[n])
            for i in range(n):
                kk = n - i
                p = b.add(p, b.mul(qp[i], pw[kk]))
                dterm = qp[i] if kk == 1 else b.mul(b.mul(coef[kk], qp[i]), pw[kk - 1])
                dp = b.add(dp, dterm)
            xn = b.sub(x, b.div(b.sub(p, R), dp))
            x = b.clamp(xn, zero, x, "")
    pw = {1: x}  # x^1 .. x^n (n - i >= 1 below)
    for j in range(2, n + 1):
        pw[j] = b.mul(pw[j - 1], x)
    nxt[n] = b.sub(z[n], b.mul(hk[n], m))
    for i in range(n - 1, -1, -1):
        v = b.add(z[i], b.mul(hp[0], nxt[i + 1]))
        v = b.sub(v, b.mul(hk[i], b.mul(m, pw[n - i])))
        nxt[i] = v
    nxt = [b.clamp(v, b.neg(zm), zm, flag) for v, zm in zip(nxt, zmax)]
    return DiffOps(nxt, output_map(b, nxt, h, pname))


def output_map(b: Builder, zeta: list[int], h: float, pname: Callable[[str], str] = lambda s: s) -> list[int]:
    """x_i = sum_{j>=i} m_ij h^(j-i) zeta_j (the identity for n = 1)."""
    n = len(zeta) - 1
    mm = newton_output_map(n)
    hm = mpmath.mpf(h)
    out = []
    for i in range(n + 1):
        acc = zeta[i]
        for j in range(i + 1, n + 1):
            if mm[i][j] != 0:
                v = _f(mm[i][j]) * hm ** (j - i)
                fv = float(v)
                k = b.param(pname(f"diff_m{i}{j}"), v, min(0.0, 2 * fv), max(0.0, 2 * fv), "-",
                            f"output map m_{i}{j} h^{j - i} = {mm[i][j]} h^{j - i}")
                acc = b.add(acc, b.mul(k, zeta[j]))
        out.append(acc)
    return out
