"""Numeric formats and the per-op constants both the C emitter and the Python reference use.

One function computes, for the fixed-point format, every shift amount and every literal of
every op (`q_layout`); the emitter prints them and the reference executes them, so the two
cannot disagree about scaling.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np

from .ir import Program
from .qbounds import analyse
from .ranges import QPlan, plan
from .rounding import round_half_up_sat32



def float_literal(value: Any, fmt: str) -> float:
    """Correctly rounded value of an exact literal in double or float."""
    v = mpmath.mpf(value)
    if fmt == "f64":
        with mpmath.workprec(53):
            return float(+v)
    with mpmath.workprec(24):
        return float(np.float32(float(+v)))


def c_float(x: float, fmt: str) -> str:
    """Exact C literal: C99 hex float (with the f suffix for float)."""
    if x == 0:
        s = "-0x0p+0" if np.signbit(x) else "0x0p+0"
    else:
        s = float(x).hex()
    return s + ("f" if fmt == "f32" else "")


def q_literal(value: Any, frac: int) -> int:
    """round(value * 2^frac), half up, saturated to int32."""
    return round_half_up_sat32(mpmath.mpf(value), frac)


@dataclass(frozen=True)
class QLayout:
    """Everything fixed-point about a program: plan plus per-op integer constants."""

    plan: QPlan
    op: list[dict[str, int]]  # per op: shift amounts / literals by name
    acc_frac: dict[str, int]
    param_raw: dict[str, int]
    bounds: list[dict[str, Any]] = field(default_factory=list)  # codegen.qbounds, per op
    input_raw: dict[str, tuple[int, int]] = field(default_factory=dict)  # declared raw input ranges
    update_shift: dict[str, int] = field(default_factory=dict)  # state <- op: op format - state format


def _align(fa: int, fb: int) -> tuple[int, int, int]:
    """Common format of two operands: F, and each operand's shift (v * 2^-s, s <= 0 is left)."""
    F = min(max(fa, fb), min(fa, fb) + 31)
    return F, fa - F, fb - F


def q_layout(p: Program) -> QLayout:
    pl = plan(p)
    f = pl.op_frac
    var = {v.name: v for v in p.inputs + p.params + p.states}
    acc_frac = {v.name: pl.var_frac[v.name] for v in p.states if v.wide}
    param_raw = {v.name: q_literal(v.default, pl.var_frac[v.name]) for v in p.params}
    ops: list[dict[str, int]] = []
    for o in p.ops:
        a = [f[i] for i in o.args]
        fy = f[o.id]
        d: dict[str, int] = {}
        k = o.kind
        if k == "const":
            d["raw"] = q_literal(mpmath.mpf(o.attr[0]), fy)
        elif k in ("add", "sub"):
            F, d["sa"], d["sb"] = _align(a[0], a[1])
            d["sh"] = F - fy
        elif k == "mul":
            d["sh"] = a[0] + a[1] - fy
        elif k in ("neg", "abs"):
            d["sh"] = a[0] - fy
        elif k == "sgn":
            d["one"] = 1 << fy
        elif k == "sqrt":
            d["s"] = 2 * fy - a[0]
        elif k == "cbrt":
            d["s"] = 3 * fy - a[0]
        elif k == "root":
            d["s"] = o.attr[0] * fy - a[0]
        elif k == "exp":
            d["pre"] = max(a[0] - 30, 0)  # exp_q takes at most 30 input fraction bits
            d["fx"] = a[0] - d["pre"]
            if d["fx"] < 0:
                raise ValueError("exp argument range too wide for the Q exp kernel")
        elif k == "clamp":
            d["slo"] = a[1] - fy
            d["shi"] = a[2] - fy
        elif k == "gt":
            _, d["sa"], d["sb"] = _align(a[0], a[1])
        elif k == "inrange":
            _, d["sa"], d["sl"] = _align(a[0], a[1])
            _, d["sa2"], d["sh"] = _align(a[0], a[2])
        elif k == "select":
            d["sa"] = a[1] - fy
            d["sb"] = a[2] - fy
        elif k == "acc_read":
            d["sh"] = acc_frac[o.attr[0]] - fy
        elif k == "acc_add":
            fa = acc_frac[o.attr[0]]
            d["sh"] = a[0] + a[1] - fa  # g * h straight into the accumulator's format
            d["slim"] = a[2] - fa
        elif k == "mulclamp":  # the bounds aligned to the product's format a0 + a1, then one rounding
            fp = a[0] + a[1]
            d["slo"], d["shi"] = a[2] - fp, a[3] - fp
            d["sh"] = fp - fy
            if d["slo"] < -31 or d["shi"] < -31:
                raise ValueError(f"op {o.id} (mulclamp): bound formats too far from the product's")
        elif k == "div":
            d["s"] = fy - a[0] + a[1]  # y = round(a 2^s / b), s in [-DIV_SHIFT, DIV_SHIFT]
        elif k == "ratio":  # |a| and |b| aligned to one format (left shifts), then divided
            F = min(max(a[0], a[1]), min(a[0], a[1]) + 31)
            d["sa"], d["sb"] = F - a[0], F - a[1]
            if d["sa"] < 0 or d["sb"] < 0:
                raise ValueError(f"op {o.id} (ratio): operand formats too far apart")
        elif k == "interp":
            x0, step = mpmath.mpf(o.attr[0]), mpmath.mpf(o.attr[1])
            e = int(mpmath.floor(mpmath.log(step, 2) + mpmath.mpf("0.5")))
            if mpmath.mpf(2) ** e != step:
                raise ValueError(f"op {o.id} (interp): the grid step {o.attr[1]} is not a power of two")
            x0r = x0 * mpmath.mpf(2) ** a[0]
            if x0r != mpmath.floor(x0r):
                raise ValueError(f"op {o.id} (interp): the grid origin is not a multiple of the input's LSB")
            d["x0"] = int(x0r)
            d["k"] = e + a[0]  # raw grid step = 2^k
            if d["k"] < 1:
                raise ValueError(f"op {o.id} (interp): the grid step is below two LSB of the input")
            d["kk"] = min(d["k"], 30)  # the fraction t is used with kk bits
            d["n"] = len(o.args) - 1
        elif k in ("input", "param", "state", "or", "and", "not", "setflag"):
            pass
        else:
            raise ValueError(f"no Q layout for {k}")
        ops.append(d)
    del var
    input_raw = {v.name: (q_literal(v.lo, pl.var_frac[v.name]), q_literal(v.hi, pl.var_frac[v.name]))
                 for v in p.inputs}
    wide = {v.name for v in p.states if v.wide}
    upd = {n: f[i] - pl.var_frac[n] for n, i in p.updates if n not in wide}
    return QLayout(pl, ops, acc_frac, param_raw, analyse(p, pl, ops, acc_frac, q_literal, upd), input_raw, upd)
