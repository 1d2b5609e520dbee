"""SymPy expressions of the derivation -> CasADi SX: the independent numeric check and the
peer that `bench/` compares the generated C against (CasADi's own C generator)."""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca
import sympy as sp

from .derive import AbsPow, SignedPow


def to_casadi(expr: sp.Expr, env: dict[sp.Symbol, Any], cache: dict[sp.Expr, Any] | None = None) -> Any:
    """Translate expr with symbols mapped by env; signed powers become sign(x)*fabs(x)^a.
    Pass one cache to several calls so their common subexpressions are built once."""
    cache = {} if cache is None else cache

    def tr(e: sp.Expr) -> Any:
        if e in cache:
            return cache[e]
        if isinstance(e, sp.Symbol):
            out = env[e]
        elif e.is_Number or e is sp.pi or e.is_NumberSymbol:
            out = float(e)
        elif isinstance(e, SignedPow):
            x = tr(e.args[0])
            out = ca.sign(x) * ca.power(ca.fabs(x), float(e.args[1]))
        elif isinstance(e, AbsPow):
            out = ca.power(ca.fabs(tr(e.args[0])), float(e.args[1]))
        elif isinstance(e, sp.sign):
            out = ca.sign(tr(e.args[0]))
        elif isinstance(e, sp.Abs):
            out = ca.fabs(tr(e.args[0]))
        elif isinstance(e, sp.exp):
            out = ca.exp(tr(e.args[0]))
        elif e.is_Add:
            out = tr(e.args[0])
            for a in e.args[1:]:
                out = out + tr(a)
        elif e.is_Mul:
            out = tr(e.args[0])
            for a in e.args[1:]:
                out = out * tr(a)
        elif e.is_Pow:
            b, x = e.args
            if x == sp.Rational(1, 2):
                out = ca.sqrt(tr(b))
            elif x.is_Integer:
                out = ca.constpow(tr(b), int(x))
            else:
                out = ca.power(tr(b), float(x))
        else:
            raise TypeError(f"cannot translate {type(e).__name__}: {e}")
        cache[e] = out
        return out

    return tr(expr)


def casadi_function(name: str, args: Sequence[sp.Symbol], outs: dict[str, sp.Expr]) -> ca.Function:
    """A CasADi Function of one vector input x = args, one scalar output per entry of outs."""
    x = ca.SX.sym("x", len(args))
    env = {s: x[i] for i, s in enumerate(args)}
    cache: dict[sp.Expr, Any] = {}
    return ca.Function(name, [x], [to_casadi(e, env, cache) for e in outs.values()], ["x"], list(outs))
