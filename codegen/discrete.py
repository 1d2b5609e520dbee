"""Exact constants of the implicit (backward-Euler) discretisation, any order (Fractions).

One place for the rational matrices that the op list (codegen.implicit) and the float64
design twin (sim_python.implicit_hosm) both use; docs/discretization.md derives them.

- :func:`hong_exponents`: beta_0..beta_{r-1} and the exponents e_i of Hong's recursion.
- :func:`backward_euler_map`: t_ij of T_h (T_ij = t_ij h^(j-i)), the coordinate change in
  which the zero-order-hold sampled chain is exactly the backward-Euler chain.
- :func:`newton_output_map`: m_ij, the differentiator's output map (Newton's
  backward-difference formula).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache


@lru_cache(maxsize=None)
def hong_exponents(r: int) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
    """(beta_0..beta_{r-1}, e_1..e_{r-1}) with kappa = -1/r: beta_i = (r+i-1)/(r-i) and
    v_i = -l_i sig(sig(sigma_i, beta_{i-1}) - sig(v_{i-1}, beta_{i-1}), e_i),
    e_i = alpha_i / beta_{i-1}, alpha_i = (r-i)/(r-i+1) (DESIGN.md, review 1.2)."""
    if r < 1:
        raise ValueError("order r must be >= 1")
    beta = tuple(Fraction(r + i - 1, r - i) for i in range(r))
    ex = tuple(Fraction(r - i, r - i + 1) / beta[i - 1] for i in range(1, r))
    return beta, ex


def _solve_exact(m: list[list[Fraction]], rhs: list[list[Fraction]]) -> list[list[Fraction]]:
    """X with m X = rhs (Gauss-Jordan in rationals, small square m)."""
    n = len(m)
    a = [row[:] + r[:] for row, r in zip(m, rhs)]
    for c in range(n):
        p = next(i for i in range(c, n) if a[i][c] != 0)
        a[c], a[p] = a[p], a[c]
        piv = a[c][c]
        a[c] = [v / piv for v in a[c]]
        for i in range(n):
            if i != c and a[i][c] != 0:
                f = a[i][c]
                a[i] = [vi - f * vc for vi, vc in zip(a[i], a[c])]
    return [row[n:] for row in a]


@lru_cache(maxsize=None)
def backward_euler_map(r: int) -> tuple[tuple[Fraction, ...], ...]:
    """t_ij of T_h (T_ij = t_ij h^(j-i)): T Phi_h T^-1 = Psi_h and T Gamma_h = h Psi_h e_r, with
    Phi_h = exp(A h) and Gamma_h the zero-order-hold chain, Psi_h = (I - A h)^-1 the
    backward-Euler chain. Computed at h = 1 from the controllability matrices (the powers of h
    factor out by homogeneity): T = C_Psi C_Phi^-1."""
    fac = math.factorial

    def mat_pow_vec(mat: list[list[Fraction]], v: list[Fraction], k: int) -> list[Fraction]:
        for _ in range(k):
            v = [sum((mat[i][j] * v[j] for j in range(r)), Fraction(0)) for i in range(r)]
        return v

    phi = [[Fraction(1, fac(j - i)) if j >= i else Fraction(0) for j in range(r)] for i in range(r)]
    psi = [[Fraction(1) if j >= i else Fraction(0) for j in range(r)] for i in range(r)]
    gam = [Fraction(1, fac(r - i)) for i in range(r)]
    bet = [Fraction(1)] * r
    c_phi = [mat_pow_vec(phi, gam, k) for k in range(r)]  # columns
    c_psi = [mat_pow_vec(psi, bet, k) for k in range(r)]
    cphi = [[c_phi[k][i] for k in range(r)] for i in range(r)]
    cpsi = [[c_psi[k][i] for k in range(r)] for i in range(r)]
    # T C_phi = C_psi  <=>  C_phi^T T^T = C_psi^T
    tt = _solve_exact([list(x) for x in zip(*cphi)], [list(x) for x in zip(*cpsi)])
    t = [[tt[j][i] for j in range(r)] for i in range(r)]
    return tuple(tuple(row) for row in t)


@lru_cache(maxsize=None)
def newton_output_map(n: int) -> tuple[tuple[Fraction, ...], ...]:
    """m_ij (i, j = 0..n): coefficient of z^j in (-ln(1 - z))^i, truncated at degree n."""
    log_series = [Fraction(0)] + [Fraction(1, k) for k in range(1, n + 1)]
    rows = []
    power = [Fraction(1)] + [Fraction(0)] * n  # (-ln(1-z))^0
    for _i in range(n + 1):
        rows.append(tuple(power))
        nxt = [Fraction(0)] * (n + 1)
        for a, ca in enumerate(power):
            if ca:
                for b in range(1, n + 1 - a):
                    nxt[a + b] += ca * log_series[b]
        power = nxt
    return tuple(rows)
