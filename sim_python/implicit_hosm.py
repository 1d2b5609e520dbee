"""Discrete-time Hong HOSMC and Levant differentiator, explicit and implicit, any order (float64).

The design twin of the op list to come (docs/discretization.md is the derivation). Only
+ - * /, comparisons, selects, |x|^p of rational p and fixed iteration counts are used, so the
same order of operations can be lowered. Notation: sig(x, p) = |x|^p sgn(x), sgn(0) = 0.

Chain law (order r, gains l_1..l_r, step h in the chain's time):

- explicit (the paper's): u = clamp(-l_r sgn(sw(sigma_k)), u_lo, u_hi), sw the degree-1
  switching argument sigma_r - v_{r-1}(sigma_1..sigma_{r-1}) of Hong's recursion.
- implicit: xi = T_h sigma (T_h upper triangular, unit diagonal, T_ij = t_ij h^(j-i) with
  rational t_ij, :func:`backward_euler_map`); in xi the zero-order-hold sampled chain is exactly
  the backward-Euler chain xi_{i,k+1} = xi_{i,k} + h xi_{i+1,k+1}, xi_{r,k+1} = xi_{r,k} + h u_k.
  The next state is affine in u: xi_{k+1}(u) = a + b u, a_i = sum_{j>=i} h^(j-i) xi_j,
  b_i = h^(r-i+1). u solves the backward-Euler inclusion u in -l_r Sgn(sw(xi_{k+1}(u))) on the
  admissible interval [u_lo, u_hi] (within [-l_r, l_r]); g(u) = sw(xi_{k+1}(u)) is continuous and
  strictly increasing (every v_i is non-increasing in each argument), so the solution is unique:
  u_hi if g(u_hi) <= 0, u_lo if g(u_lo) >= 0, else the root of g, found by a fixed number of
  Illinois (modified regula falsi) steps inside a bracket that never widens. r = 1 and r = 2
  have the root in closed form (-xi_1 / h; one square root), projected onto the interval.

Differentiator (order n, Lipschitz constant L of f^(n+1), gains k_i = kappa_i L^((i+1)/(n+1))):

- explicit (Levant 2003, forward Euler): e = z_0 - f_k;
  z_i += h (-k_i sig(e, (n-i)/(n+1)) + z_{i+1}), z_n += -h k_n sgn(e); outputs z.
- implicit (backward Euler of the same inclusion, outputs as a linear map of the state, the
  structure of Seeber's proper implicit discretisation, arXiv:2404.02770): the state zeta is a
  backward-Euler chain; with c = sum_i h^i zeta_i - f_{k+1} the a-posteriori error s solves
  s + sum_{i<n} h^(i+1) k_i sig(s, (n-i)/(n+1)) + h^(n+1) k_n Sgn(s) ∋ c:
  |c| <= h^(n+1) k_n gives s = 0 and multiplier m = c / (h^(n+1) k_n), otherwise m = sgn(c) and
  |s| = x^(n+1) with x the root of x^(n+1) + sum_{i<n} h^(i+1) k_i x^(n-i) = |c| - h^(n+1) k_n
  (convex increasing polynomial: n = 1 in closed form, else Newton from the least upper
  bound, fixed count); then
  zeta_n' = zeta_n - h k_n m, zeta_i' = zeta_i + h zeta_{i+1}' - h k_i sig(s, (n-i)/(n+1)).
  Outputs: x_i = sum_{j>=i} m_ij h^(j-i) zeta_j, m_ij the coefficient of z^j in
  (-ln(1 - z))^i (Newton's backward-difference formula): exact for polynomials of degree n.
"""

from __future__ import annotations

import math

from codegen.discrete import backward_euler_map, hong_exponents, newton_output_map

__all__ = ["SCHEMES", "ChainLaw", "Differentiator", "backward_euler_map", "hong_exponents", "illinois",
           "newton_output_map", "sig", "sgn", "v_last"]

SCHEMES = ("explicit", "implicit")


def sig(x: float, p: float) -> float:
    """|x|^p sgn(x), sgn(0) = 0 (p >= 0)."""
    if x > 0.0:
        return x ** p if p != 1.0 else x
    if x < 0.0:
        return -((-x) ** p) if p != 1.0 else x
    return 0.0


def sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def v_last(s: list[float] | tuple[float, ...], l: tuple[float, ...], r: int,
           be: tuple[float, ...], ex: tuple[float, ...]) -> float:
    """v_{r-1}(s_1..s_{r-1}) of Hong's recursion (v_0 = 0)."""
    v = 0.0
    for i in range(r - 1):
        psi = sig(s[i], be[i]) - sig(v, be[i])
        v = -l[i] * sig(psi, ex[i])
    return v


class ChainLaw:
    """Hong's HOSMC u(sigma) for sigma^(r) = u, explicit or implicit (module docstring)."""

    def __init__(self, gains: tuple[float, ...], h: float, scheme: str = "implicit",
                 iterations: int = 24) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, not {scheme!r}")
        if not gains or any(not g > 0.0 for g in gains):
            raise ValueError("gains must be > 0")
        if not h > 0.0:
            raise ValueError("h must be > 0")
        if iterations < 1:
            raise ValueError("iterations must be >= 1")
        self.r = r = len(gains)
        self.l = tuple(float(g) for g in gains)
        self.h = h
        self.scheme = scheme
        self.iterations = iterations
        beta, ex = hong_exponents(r)
        self._be = tuple(float(b) for b in beta)
        self._ex = tuple(float(e) for e in ex)
        t = backward_euler_map(r)
        self._t = [[float(t[i][j]) * h ** (j - i) for j in range(r)] for i in range(r)]
        self._hp = [h ** k for k in range(r + 2)]

    def sw(self, s: list[float] | tuple[float, ...]) -> float:
        """Degree-1 switching argument sigma_r - v_{r-1}(sigma_1..sigma_{r-1})."""
        return s[self.r - 1] - v_last(s, self.l, self.r, self._be, self._ex)

    def xi(self, sigma: list[float] | tuple[float, ...]) -> list[float]:
        """xi = T_h sigma."""
        r, t = self.r, self._t
        return [sum(t[i][j] * sigma[j] for j in range(i, r)) for i in range(r)]

    def __call__(self, sigma: list[float] | tuple[float, ...], u_lo: float | None = None,
                 u_hi: float | None = None) -> float:
        """Chain input u in [u_lo, u_hi] intersected with [-l_r, l_r]; when the two are
        disjoint the caller's interval wins (its bound nearest to [-l_r, l_r]): the actuator's
        limits come first."""
        lr = self.l[-1]
        lo = -lr if u_lo is None else max(-lr, u_lo)
        hi = lr if u_hi is None else min(lr, u_hi)
        if lo > hi:
            u = u_hi if u_hi is not None and u_hi < -lr else u_lo
            assert u is not None
            return u
        if self.scheme == "explicit":
            u = -lr * sgn(self.sw(sigma))
            return lo if u < lo else (hi if u > hi else u)
        r, hp = self.r, self._hp
        xi = self.xi(sigma)
        if r == 1:
            u = -xi[0] / self.h
            return lo if u < lo else (hi if u > hi else u)
        if r == 2:
            u = self._root2(xi)
            return lo if u < lo else (hi if u > hi else u)
        a = [sum(hp[j - i] * xi[j] for j in range(i, r)) for i in range(r)]
        b = [hp[r - i] for i in range(r)]
        be, ex, l_ = self._be, self._ex, self.l
        if r == 3:  # the same function, written out: s3 + l2 cbrt(s2 sqrt|s2| + l1^(3/2) s1)
            a0, a1, a2, b0, b1, b2 = a[0], a[1], a[2], b[0], b[1], b[2]
            l2, l1c = l_[1], l_[0] * math.sqrt(l_[0])
            sqrt, cbrt = math.sqrt, math.cbrt

            def g(u: float) -> float:
                s2 = a1 + b1 * u
                return a2 + b2 * u + l2 * cbrt(s2 * sqrt(abs(s2)) + l1c * (a0 + b0 * u))
        else:
            def g(u: float) -> float:
                s = [a[i] + b[i] * u for i in range(r)]
                return s[r - 1] - v_last(s, l_, r, be, ex)

        return illinois(g, lo, hi, self.iterations)

    def _root2(self, xi: list[float]) -> float:
        """r = 2 in closed form: with s = xi_1' = xi_1 + h xi_2', sw(xi') = 0 reads
        s + h l_1 sig(s, 1/2) = xi_1, so |s| = q^2, q = 2 |xi_1| / (h l_1 + sqrt(h^2 l_1^2 +
        4 |xi_1|)) (no cancellation), sgn s = sgn xi_1; xi_2' = (s - xi_1) / h and
        u = (xi_2' - xi_2) / h. The unconstrained root; the caller projects it."""
        h, l1 = self.h, self.l[0]
        x1 = xi[0]
        hl = h * l1
        q = 2.0 * abs(x1) / (hl + math.sqrt(hl * hl + 4.0 * abs(x1)))
        s = q * q if x1 >= 0.0 else -(q * q)
        return ((s - x1) / h - xi[1]) / h


def ratio(a: float, b: float) -> float:
    """a / b clamped to [0, 1]; 0 where b = 0, a / b <= 0 or NaN (the op list's ``ratio``)."""
    if b == 0.0:
        return 0.0
    t = a / b
    if not t > 0.0:
        return 0.0
    return 1.0 if t > 1.0 else t


def illinois(g, lo: float, hi: float, iterations: int) -> float:
    """Root of the non-decreasing g on [lo, hi], projected onto [lo, hi]: a fixed number of
    Illinois steps. Order of operations (the op list's): g_lo = g(lo), g_hi = g(hi);
    g_hi <= 0 -> hi, g_lo >= 0 -> lo; else refine with 0 as first split point when it lies
    strictly inside (g(0) needs no multiplication and is exact at the origin); then
    ``iterations`` times: m = lo + (hi - lo) t, t = g_lo / (g_lo - g_hi) (the regula-falsi
    point, written so that its one division is a ratio in [0, 1]), clamped to [lo, hi],
    g_m = g(m), keep the sign change, halve the kept end's value when the same end is kept
    twice in a row; g_m = 0 collapses the bracket onto m (the op list has no early exit)."""
    g_lo, g_hi = g(lo), g(hi)
    if g_hi <= 0.0:
        return hi
    if g_lo >= 0.0:
        return lo
    if lo < 0.0 < hi:
        g0 = g(0.0)
        if g0 == 0.0:
            return 0.0
        if g0 > 0.0:
            hi, g_hi = 0.0, g0
        else:
            lo, g_lo = 0.0, g0
    side = 0
    m = lo
    for _ in range(iterations):
        t = ratio(g_lo, g_lo - g_hi)
        m = lo + (hi - lo) * t
        m = lo if m < lo else (hi if m > hi else m)
        gm = g(m)
        if gm > 0.0:
            hi, g_hi = m, gm
            if side == 1:
                g_lo *= 0.5
            side = 1
        elif gm < 0.0:
            lo, g_lo = m, gm
            if side == -1:
                g_hi *= 0.5
            side = -1
        else:
            return m
    return m


class Differentiator:
    """Levant's robust exact differentiator of order n, explicit or implicit."""

    def __init__(self, n: int, lipschitz: float, kappa: tuple[float, ...], h: float,
                 scheme: str = "implicit", newton_steps: int = 6,
                 bounds: tuple[float, ...] | None = None) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, not {scheme!r}")
        if n < 1 or len(kappa) != n + 1:
            raise ValueError("order n >= 1 with n + 1 gains kappa_0..kappa_n")
        if not lipschitz > 0.0 or not h > 0.0 or any(not k > 0.0 for k in kappa):
            raise ValueError("lipschitz, h and kappa must be > 0")
        self.n, self.h, self.scheme, self.newton_steps = n, h, scheme, newton_steps
        self.k = [kappa[i] * lipschitz ** ((i + 1) / (n + 1)) for i in range(n + 1)]
        self.p = [(n - i) / (n + 1) for i in range(n + 1)]
        self._hp = [h ** j for j in range(n + 2)]
        mm = newton_output_map(n)
        self._m = [[float(mm[i][j]) * h ** (j - i) if j >= i else 0.0 for j in range(n + 1)]
                   for i in range(n + 1)]
        # implicit: coefficients of the polynomial p(x) = x^(n+1) + sum_i q_i x^(n-i)
        self._q = [self._hp[i + 1] * self.k[i] for i in range(n)]
        self._dead = self._hp[n + 1] * self.k[n]
        if bounds is not None and len(bounds) != n + 1:
            raise ValueError("bounds: one per state (n + 1)")
        self.bounds = bounds
        self.z: list[float] = [0.0] * (n + 1)
        self.started = False
        self.last_multiplier = 0.0

    def reset(self) -> None:
        self.z = [0.0] * (self.n + 1)
        self.started = False

    def outputs(self) -> list[float]:
        """Estimates of (f, f', ..., f^(n)) after the last update."""
        if self.scheme == "explicit":
            return list(self.z)
        n, m, z = self.n, self._m, self.z
        return [sum(m[i][j] * z[j] for j in range(i, n + 1)) for i in range(n + 1)]

    def update(self, f: float) -> list[float]:
        """Process the sample f; returns the estimates."""
        n, h, k = self.n, self.h, self.k
        if not self.started:
            self.started = True
            self.z = [f] + [0.0] * n
            return self.outputs()
        z = self.z
        if self.scheme == "explicit":
            e = z[0] - f
            new = [z[i] + h * (-k[i] * sig(e, self.p[i]) + z[i + 1]) for i in range(n)]
            new.append(z[n] - h * k[n] * sgn(e))
            self.z = self._clip(new)
            return self.outputs()
        hp = self._hp
        c = sum(hp[i] * z[i] for i in range(n + 1)) - f
        ac = abs(c)
        if ac <= self._dead:
            s, m = 0.0, c / self._dead
        else:
            m = sgn(c)
            x = self._root(ac - self._dead)
            s = m * x ** (n + 1)
        self.last_multiplier = m
        new = [0.0] * (n + 1)
        new[n] = z[n] - h * k[n] * m
        for i in range(n - 1, -1, -1):
            new[i] = z[i] + h * new[i + 1] - h * k[i] * sig(s, self.p[i])
        self.z = self._clip(new)
        return self.outputs()

    def _clip(self, z: list[float]) -> list[float]:
        """The op list's state bounds (each state clamped to +-bound, after the whole step)."""
        if self.bounds is None:
            return z
        return [-bd if v < -bd else (bd if v > bd else v) for v, bd in zip(z, self.bounds)]

    def _root(self, rhs: float) -> float:
        """x >= 0 with x^(n+1) + sum_i q_i x^(n-i) = rhs > 0: Newton from the least of the
        term-wise upper bounds (each term alone reaching rhs), which lies above the root and
        within a factor n + 1 of it; Newton then decreases monotonically (convex increasing)."""
        n, q = self.n, self._q
        if n == 1:  # x^2 + q_0 x = rhs in closed form, without cancellation
            return 2.0 * rhs / (q[0] + math.sqrt(q[0] * q[0] + 4.0 * rhs))
        x = rhs ** (1.0 / (n + 1))
        for i in range(n):
            bound = (rhs / q[i]) ** (1.0 / (n - i))
            if bound < x:
                x = bound
        for _ in range(self.newton_steps):
            p = x ** (n + 1)
            dp = (n + 1) * x ** n
            for i in range(n):
                p += q[i] * x ** (n - i)
                dp += (n - i) * q[i] * x ** (n - i - 1)
            xn = x - (p - rhs) / dp
            x = 0.0 if xn < 0.0 else (x if xn > x else xn)  # monotone from above: only rounding binds
        return x
