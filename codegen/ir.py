"""The op list: one ordered list of typed scalar operations, the contract between backends.

Every C emitter prints this list and the Python reference executes it, op for op, in the
same order with the same arithmetic. Ops are hash-consed by the builder, so common
subexpressions are shared across all outputs (CSE by value numbering) and the order is the
order of first use: deterministic for a given spec.

Primitive kinds (args are op ids; attributes in `attr`):
  input/param/state/const  loads (name) or a literal (exact value)
  add sub mul neg abs      arithmetic
  sgn                      three-way sign, sgn(0) = 0
  sqrt                     x >= 0;  cbrt: signed cube root;  root(n): x >= 0
  exp                      exponential (Gaussian basis: x <= 0)
  clamp(lo, hi, flag)      saturation with a flag bit when active
  gt(a, b), or(a, b) / select(c,a,b)  comparison and logic (booleans) and choice
  acc_read(state)          read a wide accumulator (Q: int64; float: Kahan pair)
  acc_add(state, g, h, lim, flag)  the accumulator's next value state + g h, clamped to +-lim
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mpmath

mpmath.mp.prec = 200  # exact enough for every literal we round to double/float/Q


@dataclass(frozen=True)
class Op:
    id: int
    kind: str
    args: tuple[int, ...]
    attr: tuple[Any, ...] = ()


@dataclass(frozen=True)
class Var:
    """An input, parameter, state or output: name, unit, declared range, description."""

    name: str
    lo: float
    hi: float
    unit: str
    description: str
    default: Any = None  # params: exact value (mpf); states: initial value
    wide: bool = False  # states: accumulator (Q int64 / Kahan pair)
    frac: int | None = None  # inputs: fixed Q fraction bits (e.g. the CAN signal's scaling)


@dataclass
class Program:
    name: str
    inputs: list[Var] = field(default_factory=list)
    params: list[Var] = field(default_factory=list)
    states: list[Var] = field(default_factory=list)
    outputs: list[tuple[Var, int]] = field(default_factory=list)
    updates: list[tuple[str, int]] = field(default_factory=list)  # state <- op (acc_add for wide)
    ops: list[Op] = field(default_factory=list)
    flags: list[tuple[str, str]] = field(default_factory=list)  # (NAME, description) bit i

    def flag_bit(self, name: str) -> int:
        return [f[0] for f in self.flags].index(name)


class Builder:
    """Builds a Program; identical (kind, args, attr) return the same op (shared subexpression)."""

    def __init__(self, name: str) -> None:
        self.p = Program(name)
        self._memo: dict[tuple[Any, ...], int] = {}

    def op(self, kind: str, *args: int, attr: tuple[Any, ...] = ()) -> int:
        key = (kind, args, attr)
        if key in self._memo:
            return self._memo[key]
        o = Op(len(self.p.ops), kind, tuple(args), attr)
        self.p.ops.append(o)
        self._memo[key] = o.id
        return o.id

    # loads -------------------------------------------------------------
    def input(self, name: str, lo: float, hi: float, unit: str, desc: str, frac: int | None = None) -> int:
        self.p.inputs.append(Var(name, lo, hi, unit, desc, frac=frac))
        return self.op("input", attr=(name,))

    def param(self, name: str, value: Any, lo: float, hi: float, unit: str, desc: str) -> int:
        if not any(v.name == name for v in self.p.params):
            self.p.params.append(Var(name, lo, hi, unit, desc, default=mpmath.mpf(value)))
        return self.op("param", attr=(name,))

    def state(self, name: str, init: float, lo: float, hi: float, unit: str, desc: str, wide: bool = False) -> int:
        self.p.states.append(Var(name, lo, hi, unit, desc, default=init, wide=wide))
        return self.op("acc_read" if wide else "state", attr=(name,))

    def const(self, value: Any) -> int:
        v = mpmath.mpf(value)
        return self.op("const", attr=(mpmath.nstr(v, 60),))

    def flag(self, name: str, desc: str) -> str:
        if name not in [f[0] for f in self.p.flags]:
            self.p.flags.append((name, desc))
        return name

    # arithmetic --------------------------------------------------------
    def add(self, a: int, b: int) -> int:
        return self.op("add", a, b)

    def sub(self, a: int, b: int) -> int:
        return self.op("sub", a, b)

    def mul(self, a: int, b: int) -> int:
        return self.op("mul", a, b)

    def neg(self, a: int) -> int:
        return self.op("neg", a)

    def abs(self, a: int) -> int:
        return self.op("abs", a)

    def sgn(self, a: int) -> int:
        return self.op("sgn", a)

    def sqrt(self, a: int) -> int:
        return self.op("sqrt", a)

    def cbrt(self, a: int) -> int:
        return self.op("cbrt", a)

    def root(self, a: int, n: int) -> int:
        return self.sqrt(a) if n == 2 else self.op("root", a, attr=(n,))

    def exp(self, a: int) -> int:
        return self.op("exp", a)

    def clamp(self, a: int, lo: int, hi: int, flag: str) -> int:
        return self.op("clamp", a, lo, hi, attr=(flag,))

    def gt(self, a: int, b: int) -> int:
        return self.op("gt", a, b)

    def or_(self, a: int, b: int) -> int:
        return self.op("or", a, b)

    def select(self, c: int, a: int, b: int) -> int:
        return self.op("select", c, a, b)

    def acc_add(self, state: str, g: int, h: int, limit: int, flag: str) -> int:
        """Next value of a wide accumulator: state + g*h (the product formed in the wide type)."""
        return self.op("acc_add", g, h, limit, attr=(state, flag))

    def ipow(self, a: int, n: int) -> int:
        """a^n, n >= 1, by multiplication (square and multiply)."""
        if n == 1:
            return a
        half = self.ipow(a, n // 2)
        sq = self.mul(half, half)
        return self.mul(sq, a) if n % 2 else sq

    def spow(self, x: int, p: int, q: int) -> int:
        """[x]^(p/q) = |x|^(p/q) sgn(x) from the primitives, specialised by the exponent."""
        from math import gcd

        g = gcd(p, q)
        p, q = p // g, q // g
        if p == 0:
            return self.sgn(x)
        if q == 1:
            if p == 1:
                return x
            # x^p for odd p keeps the sign; even p needs one |x| factor: x |x|^(p-1)
            return self.ipow(x, p) if p % 2 else self.mul(self.ipow(x, p - 1), self.abs(x))
        n, f = divmod(p, q)  # |x|^(n + f/q) sgn x
        if n == 0:  # sign from sgn (or from the signed cube root)
            if q == 3:
                c = self.cbrt(x)
                return c if f == 1 else self.mul(c, self.abs(c))  # [x]^(1/3), [x]^(2/3)
            return self.mul(self.sgn(x), self.ipow(self.root(self.abs(x), q), f))
        # n >= 1: the sign comes from x itself, e.g. [x]^(3/2) = x sqrt|x|, [x]^(4/3) = x cbrt|x|
        ax = self.abs(x)
        signed = x if n == 1 else self.mul(x, self.ipow(ax, n - 1))
        r = self.cbrt(ax) if q == 3 else self.root(ax, q)
        return self.mul(signed, self.ipow(r, f))

    def apow(self, x: int, p: int, q: int) -> int:
        """|x|^(p/q)."""
        from math import gcd

        g = gcd(p, q)
        p, q = p // g, q // g
        ax = self.abs(x)
        if q == 1:
            return self.ipow(ax, p)
        n, f = divmod(p, q)
        r = self.cbrt(ax) if q == 3 else self.root(ax, q)
        frac = self.ipow(r, f)
        return frac if n == 0 else self.mul(frac, self.ipow(ax, n))

    def output(self, name: str, a: int, unit: str, desc: str, lo: float = 0.0, hi: float = 0.0) -> None:
        self.p.outputs.append((Var(name, lo, hi, unit, desc), a))

    def update(self, state: str, a: int) -> None:
        self.p.updates.append((state, a))
