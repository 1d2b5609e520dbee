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
  clamp(lo, hi, flag)      saturation with a flag bit when active (flag "": none, a bound that
                           holds by construction and only absorbs rounding)
  mulclamp(a, b, lo, hi)   a b clamped to [lo, hi] (no flag): fixed point clamps the exact int64
                           product, so the result takes the format of [lo, hi], not of a b
  div(a, b)                a / b; the range analysis requires b's interval to exclude zero
  ratio(a, b)              a / b clamped to [0, 1] (0 where b = 0, a / b <= 0 or NaN): the
                           position of a root in a bracket, b may come arbitrarily close to 0
  interp(x, t_0..t_n-1)    linear interpolation of the table t on the uniform grid x0 + j step
                           (attr: x0, step = 2^k), clamped at both ends: fixed point indexes it
                           with a shift
  gt(a, b), or(a, b), and(a, b), not(a) / select(c,a,b)  comparison and logic (booleans), choice
                           (gt attr ("case",): a case split of codegen.qerror, same arithmetic)
  inrange(x, lo, hi)       lo <= x <= hi (false for NaN): the input check
  setflag(c, flag)         sets the flag bit where c holds (a statement, kept by prune)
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
    effects: list[int] = field(default_factory=list)  # setflag ops (statements every step runs)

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

    def state(self, name: str, init: float, lo: float, hi: float, unit: str, desc: str, wide: bool = False,
              frac: int | None = None) -> int:
        self.p.states.append(Var(name, lo, hi, unit, desc, default=init, wide=wide, frac=frac))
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
        """Three-way sign. sgn(cbrt x) is sgn x, and sgn(x - y) comes from comparing x and y:
        exact in every format, where the rounded difference can be 0 in fixed point (issue 12:
        the differentiator's z0 - e, two Q25 values differenced into Q24)."""
        o = self.p.ops[a]
        if o.kind == "cbrt":
            return self.sgn(o.args[0])
        if o.kind == "sub":
            x, y = o.args
            return self.select(self.gt(x, y), self.const(1), self.select(self.gt(y, x), self.const(-1), self.const(0)))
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

    def mulclamp(self, a: int, b: int, lo: int, hi: int) -> int:
        return self.op("mulclamp", a, b, lo, hi)

    def div(self, a: int, b: int) -> int:
        return self.op("div", a, b)

    def ratio(self, a: int, b: int) -> int:
        return self.op("ratio", a, b)

    def interp(self, x: int, table: list[int], x0: Any, step: Any) -> int:
        """Linear interpolation of the table (parameter ops) on x0 + j step (step = 2^k)."""
        return self.op("interp", x, *table, attr=(mpmath.nstr(mpmath.mpf(x0), 60), mpmath.nstr(mpmath.mpf(step), 60)))

    def gt(self, a: int, b: int, case: bool = False) -> int:
        """a > b; `case`: codegen.qerror bounds the errors downstream once per outcome (a
        decision whose branches differ in magnitude, e.g. the implicit differentiator's dead
        zone; the arithmetic is the same)."""
        return self.op("gt", a, b, attr=("case",) if case else ())

    def or_(self, a: int, b: int) -> int:
        return self.op("or", a, b)

    def inrange(self, x: int, lo: int, hi: int) -> int:
        return self.op("inrange", x, lo, hi)

    def setflag(self, cond: int, flag: str) -> None:
        i = self.op("setflag", cond, attr=(flag,))
        if i not in self.p.effects:
            self.p.effects.append(i)

    def and_(self, a: int, b: int) -> int:
        return self.op("and", a, b)

    def not_(self, a: int) -> int:
        return self.op("not", a)

    def max_(self, a: int, b: int) -> int:
        return self.select(self.gt(a, b), a, b)

    def min_(self, a: int, b: int) -> int:
        return self.select(self.gt(b, a), a, b)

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


def prune(p: Program) -> Program:
    """The program without the ops no output and no state update reaches (e.g. the bracket
    updates after the last unrolled iteration), ids renumbered in order; unchanged when
    every op is live."""
    live = set()
    stack = [i for _, i in p.outputs] + [i for _, i in p.updates] + list(p.effects)
    while stack:
        i = stack.pop()
        if i in live:
            continue
        live.add(i)
        stack.extend(p.ops[i].args)
    if len(live) == len(p.ops):
        return p
    new_id: dict[int, int] = {}
    ops: list[Op] = []
    for o in p.ops:
        if o.id in live:
            new_id[o.id] = len(ops)
            ops.append(Op(len(ops), o.kind, tuple(new_id[a] for a in o.args), o.attr))
    q = Program(p.name, p.inputs, p.params, p.states, [(v, new_id[i]) for v, i in p.outputs],
                [(n, new_id[i]) for n, i in p.updates], ops, p.flags, [new_id[i] for i in p.effects])
    return q


def check_raw_inputs(p: Program) -> None:
    """Every input op is read only by its check (inrange, gt: decisions) and its clamp: the
    analyses bound an input by its declared range, which holds for the clamped value, not for
    the raw sample."""
    for o in p.ops:
        for j, a in enumerate(o.args):
            if p.ops[a].kind == "input" and not (o.kind in ("inrange", "gt") or (o.kind == "clamp" and j == 0)):
                raise ValueError(f"{p.name}: op {o.id} ({o.kind}) reads the raw input "
                                 f"{p.ops[a].attr[0]}: use codegen.lower.checked_inputs")
