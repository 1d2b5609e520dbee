"""Exact derivation of Hong's homogeneous HOSMC with the RBFNN adaptation (SymPy).

Hong's recursion (paper eq. 3) with kappa = -1/r and the reading
(beta_i + 1) p_{i+1} = beta_0 + 1 (review 1.1, the only reading that reproduces the printed
r = 2, 3 examples). Signed powers stay one exact operation, :class:`SignedPow`, and |x|^a is
:class:`AbsPow`; their derivatives are defined in closed form so that SymPy never
differentiates through Abs/sign of a fractional power (which yields DiracDelta terms).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import reduce
from typing import Any, Callable, Sequence

import sympy as sp
from sympy import Rational, S


class SignedPow(sp.Function):
    """[x]^a = |x|^a sgn(x), with sgn(0) = 0 and a >= 0 an exact rational."""

    is_real = True

    @classmethod
    def eval(cls, x: sp.Expr, a: sp.Expr) -> sp.Expr | None:
        a = sp.sympify(a)
        if not a.is_Rational or a.is_negative:
            raise ValueError(f"SignedPow exponent must be a rational >= 0, got {a}")
        if a == 0:
            return sp.sign(x)
        if a == 1:
            return x
        if x.is_zero:
            return S.Zero
        if x.is_Number:
            return sp.sign(x) * sp.Abs(x) ** a
        if isinstance(x, SignedPow):  # [[y]^b]^a = [y]^(ab)
            return SignedPow(x.args[0], x.args[1] * a)
        if isinstance(x, sp.sign):  # [sgn y]^a = sgn y
            return x
        if x.is_Mul:  # positive factors leave the bracket as plain powers
            pos, rest, flip = [], [], 1
            for f in x.args:
                if f.is_positive:
                    pos.append(f)
                elif f.is_negative and f.is_Number:
                    pos.append(-f)
                    flip = -flip
                else:
                    rest.append(f)
            if pos:
                return flip * sp.Mul(*[p**a for p in pos]) * SignedPow(sp.Mul(*rest), a)
        return None

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        x, a = self.args
        return a * AbsPow(x, a - 1)


class AbsPow(sp.Function):
    """|x|^a with a an exact rational (a > -1 wherever it is evaluated at 0)."""

    is_real = True
    is_nonnegative = True

    @classmethod
    def eval(cls, x: sp.Expr, a: sp.Expr) -> sp.Expr | None:
        a = sp.sympify(a)
        if not a.is_Rational:
            raise ValueError(f"AbsPow exponent must be rational, got {a}")
        if a == 0:
            return S.One
        if a == 1:
            return sp.Abs(x)
        if x.is_Number:
            return sp.Abs(x) ** a
        if isinstance(x, (SignedPow, AbsPow)):
            return AbsPow(x.args[0], x.args[1] * a)
        if x.is_Mul:
            pos, rest = [], []
            for f in x.args:
                if f.is_positive:
                    pos.append(f)
                elif f.is_negative and f.is_Number:
                    pos.append(-f)
                else:
                    rest.append(f)
            if pos:
                return sp.Mul(*[p**a for p in pos]) * AbsPow(sp.Mul(*rest), a)
        return None

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        x, a = self.args
        return a * SignedPow(x, a - 1) if a != 1 else sp.sign(x)


def sig(x: sp.Expr, a: Any) -> sp.Expr:
    return SignedPow(x, sp.Rational(a))


def to_abs_sign(expr: sp.Expr) -> sp.Expr:
    """Rewrite SignedPow/AbsPow with Abs and sign (the interchange form, sympify-able)."""
    return expr.replace(SignedPow, lambda x, a: sp.Abs(x) ** a * sp.sign(x)).replace(
        AbsPow, lambda x, a: sp.Abs(x) ** a
    )


def symbols(r: int) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
    sigma = tuple(sp.Symbol(f"sigma{i}", real=True) for i in range(1, r + 1))
    gains = tuple(sp.Symbol(f"l{i}", positive=True) for i in range(1, r + 1))
    return sigma, gains


@dataclass(frozen=True)
class Exponents:
    kappa: Rational
    p: tuple[Rational, ...]  # p_1..p_r
    beta: tuple[Rational, ...]  # beta_0..beta_{r-1}
    alpha: tuple[Rational, ...]  # alpha_1..alpha_r


def exponents(r: int) -> Exponents:
    if not 1 <= r <= 8:
        raise ValueError(f"order must be in 1..8 (got {r})")
    kappa = Rational(-1, r)
    p = [1 + (i - 1) * kappa for i in range(1, r + 2)]  # p_1..p_{r+1}, p_{r+1} = 0
    beta0 = p[1]
    beta = [beta0] + [(beta0 + 1) / p[i] - 1 for i in range(1, r)]  # beta_1..beta_{r-1}
    alpha = [p[i] / p[i - 1] for i in range(1, r + 1)]
    return Exponents(kappa, tuple(p[:r]), tuple(beta[:r]), tuple(alpha))


@dataclass(frozen=True)
class Derivation:
    """Everything `hosmc derive` reports, as exact SymPy expressions."""

    order: int
    ex: Exponents
    sigma: tuple[sp.Symbol, ...]
    gains: tuple[sp.Symbol, ...]
    v: tuple[sp.Expr, ...]  # v_1..v_r (v_r = u0)
    psi: tuple[sp.Expr, ...]  # psi_1..psi_r
    u0: sp.Expr
    V0: sp.Expr
    V_terms: tuple[sp.Expr, ...]
    dV0_dsigma_r: sp.Expr
    switching_argument: sp.Expr
    weights: tuple[int, ...]

    @property
    def psi_r(self) -> sp.Expr:
        return self.psi[-1]


def derive(r: int) -> Derivation:
    """Hong's controller of order r, its Lyapunov function V0 and dV0/dsigma_r."""
    ex = exponents(r)
    sigma, l = symbols(r)
    if r == 1:
        # eq. (3) is 0/0 here (beta_0 = 0, exponent alpha_1/beta_0); eq. (4) gives u0 directly.
        psi = (sp.sign(sigma[0]),)
        v = (-l[0] * sp.sign(sigma[0]),)
        sw = sigma[0]
    else:
        vs: list[sp.Expr] = [S.Zero]
        psis: list[sp.Expr] = []
        for i in range(r):  # builds v_{i+1} from v_i
            b = ex.beta[i]
            psi_next = sig(sigma[i], b) - sig(vs[i], b)
            psis.append(psi_next)
            vs.append(-l[i] * SignedPow(psi_next, ex.alpha[i] / b))
        v, psi = tuple(vs[1:]), tuple(psis)
        # degree-1 argument with the sign of psi_r (s -> [s]^beta is increasing)
        sw = sigma[-1] - vs[r - 1]
    V_terms = []
    vprev: sp.Expr = S.Zero
    for i in range(r):
        b = ex.beta[i]
        # closed form of int_{v}^{sigma_i} ([s]^b - [v]^b) ds (a Bregman divergence, >= 0)
        vi = AbsPow(sigma[i], b + 1) / (b + 1) - sig(vprev, b) * sigma[i] + b * AbsPow(vprev, b + 1) / (b + 1)
        V_terms.append(vi)
        vprev = v[i]
    V0 = sp.Add(*V_terms)
    dV = sp.diff(V0, sigma[-1])
    weights = tuple(r - i for i in range(r))  # integer weights r..1 (p_i times r)
    return Derivation(r, ex, sigma, l, v, psi, v[-1], V0, tuple(V_terms), dV, sw, weights)


# ---------------------------------------------------------------- homogeneity

class NotHomogeneous(Exception):
    pass


@dataclass(frozen=True)
class SumDegrees:
    expr: str
    term_degrees: tuple[Rational, ...]

    @property
    def homogeneous(self) -> bool:
        return len(set(self.term_degrees)) <= 1


def weighted_degree(expr: sp.Expr, weights: dict[sp.Symbol, Rational], sums: list[SumDegrees] | None = None) -> Rational | None:
    """Weighted degree of expr (None for the zero expression); records every sum's terms."""
    if expr.is_zero:
        return None
    if isinstance(expr, sp.Symbol):
        return Rational(weights.get(expr, 0))
    if expr.is_Number:
        return Rational(0)
    if isinstance(expr, (SignedPow, AbsPow)):
        d = weighted_degree(expr.args[0], weights, sums)
        return None if d is None else d * expr.args[1]
    if isinstance(expr, (sp.sign,)):
        return Rational(0)
    if isinstance(expr, sp.Abs):
        return weighted_degree(expr.args[0], weights, sums)
    if expr.is_Pow:
        d = weighted_degree(expr.base, weights, sums)
        if not expr.exp.is_Rational:
            raise NotHomogeneous(f"non-rational exponent in {expr}")
        return None if d is None else d * expr.exp
    if expr.is_Mul:
        ds = [weighted_degree(a, weights, sums) for a in expr.args]
        if any(d is None for d in ds):
            return None
        return reduce(lambda a, b: a + b, ds, Rational(0))
    if expr.is_Add:
        ds = [weighted_degree(a, weights, sums) for a in expr.args]
        ds2 = tuple(d for d in ds if d is not None)
        if sums is not None:
            sums.append(SumDegrees(str(to_abs_sign(expr)), ds2))
        return max(ds2) if ds2 else None
    raise NotHomogeneous(f"unsupported node {type(expr).__name__}")


@dataclass(frozen=True)
class Homogeneity:
    weights: tuple[int, ...]
    degree: dict[str, Rational | None]
    sums: tuple[SumDegrees, ...]

    @property
    def homogeneous(self) -> bool:
        return all(s.homogeneous for s in self.sums)


def homogeneity(d: Derivation, extra: dict[str, sp.Expr] | None = None) -> Homogeneity:
    w = {s: Rational(wi) for s, wi in zip(d.sigma, d.weights)}
    sums: list[SumDegrees] = []
    exprs = {"psi_r": d.psi_r, "u0": d.u0, "V0": d.V0, "dV0_dsigma_r": d.dV0_dsigma_r,
             "switching_argument": d.switching_argument}
    exprs.update({f"v{i + 1}": e for i, e in enumerate(d.v)})
    exprs.update(extra or {})
    degree = {k: weighted_degree(e, w, sums) for k, e in exprs.items()}
    return Homogeneity(d.weights, degree, tuple(sums))


# ---------------------------------------------------------------- RBF network

def rbf_basis(sigma: Sequence[sp.Expr], centers: Sequence[Sequence[Any]], widths: Sequence[Any]) -> tuple[sp.Expr, ...]:
    """h_j = exp(-|sigma - c_j|^2 / (2 r_j^2)) / (sqrt(2 pi) r_j), paper eq. (6)."""
    h = []
    for c, rj in zip(centers, widths):
        rj = sp.nsimplify(rj)
        d2 = sp.Add(*[(s - sp.nsimplify(ci)) ** 2 for s, ci in zip(sigma, c)])
        h.append(sp.exp(-d2 / (2 * rj**2)) / (sp.sqrt(2 * sp.pi) * rj))
    return tuple(h)


@dataclass(frozen=True)
class AdaptiveLaw:
    """u = u0 - w^T h(sigma),  w' = eta * dV0/dsigma_r * h(sigma)  (paper eqs. 8-10)."""

    h: tuple[sp.Expr, ...]
    w: tuple[sp.Symbol, ...]
    eta: sp.Symbol
    u: sp.Expr
    u_nn: sp.Expr
    w_dot: tuple[sp.Expr, ...]


def adaptive_law(d: Derivation, centers: Sequence[Sequence[Any]], widths: Sequence[Any], dv_form: str = "psi") -> AdaptiveLaw:
    h = rbf_basis(d.sigma, centers, widths)
    w = tuple(sp.Symbol(f"w{j + 1}", real=True) for j in range(len(h)))
    eta = sp.Symbol("eta", nonnegative=True)
    dv = d.psi_r if dv_form == "psi" else d.dV0_dsigma_r
    u_nn = sp.Add(*[wj * hj for wj, hj in zip(w, h)])
    return AdaptiveLaw(h, w, eta, d.u0 - u_nn, u_nn, tuple(eta * dv * hj for hj in h))


# ---------------------------------------------------------------- numeric evaluation

_NUMPY_FUNCS: dict[str, Callable[..., Any]] = {}


def numpy_function(args: Sequence[sp.Symbol], expr: sp.Expr) -> Callable[..., Any]:
    """float64 NumPy evaluation of an expression with SignedPow/AbsPow (for checks, not C)."""
    import numpy as np

    mods = [{"SignedPow": lambda x, a: np.sign(x) * np.abs(x) ** float(a),
             "AbsPow": lambda x, a: np.abs(x) ** float(a),
             "sign": np.sign, "Abs": np.abs}, "numpy"]
    return sp.lambdify(args, expr, modules=mods)


def substitute_gains(d: Derivation, expr: sp.Expr, gains: Sequence[float]) -> sp.Expr:
    # Floats, not nsimplify: random gains would become huge rationals whose powers overflow
    return expr.subs({l: sp.Float(float(g), 17) for l, g in zip(d.gains, gains)})


# ---------------------------------------------------------------- printing

def _sp_str(self: SignedPow, printer: Any) -> str:
    return f"[{printer._print(self.args[0])}]^({printer._print(self.args[1])})"


def _ap_str(self: AbsPow, printer: Any) -> str:
    return f"|{printer._print(self.args[0])}|^({printer._print(self.args[1])})"


def _sp_latex(self: SignedPow, printer: Any) -> str:
    return (r"\left\lfloor " + printer._print(self.args[0]) + r" \right\rceil^{"
            + printer._print(self.args[1]) + "}")


def _ap_latex(self: AbsPow, printer: Any) -> str:
    return r"\left| " + printer._print(self.args[0]) + r" \right|^{" + printer._print(self.args[1]) + "}"


SignedPow._sympystr = _sp_str  # type: ignore[attr-defined]
AbsPow._sympystr = _ap_str  # type: ignore[attr-defined]
SignedPow._latex = _sp_latex  # type: ignore[attr-defined]
AbsPow._latex = _ap_latex  # type: ignore[attr-defined]
