"""The record layout of a generated controller: C types, state members and replay fields.

One place for the conventions every consumer shares: the C type of each format, how a wide
state (an accumulator) is stored (fixed point: one `int64_t`; float32: the value plus its Kahan
compensation `<name>_c`; float64: the value alone), the order of the replay records (inputs, outputs with `flags`, then
the state), and the raw bit patterns the records carry.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from .formats import QLayout, float_literal
from .ir import Program, Var
from .qbounds import state_raw_range
from .qerror import error_line, error_plan, stated

FORMATS = ("f64", "f32", "q")
C_TYPE = {"f64": "double", "f32": "float", "q": "int32_t"}
HEX_DIGITS = {"double": 16, "float": 8, "int32_t": 8, "int64_t": 16, "uint32_t": 8}
NUMPY_TYPE = {"f64": np.float64, "f32": np.float32, "q": np.int64}  # q raws held in int64


#: the float formats whose wide states (the weights) are Kahan-compensated sums. Measured over
#: 1e6 samples of the bench trajectory (``python -m tools.weight_drift``; increments g h of
#: median 3e-5, weights up to 112): float32 needs it, plain sums end 0.10 from the exact clamped
#: sum (9e-4 of |w|; compensated: 3.8e-6); float64 does not, plain sums stay within 5.7e-12
#: (5e-14 of |w|), 6.7e5 times closer than compensated float32. Plain f64: -38 instructions.
COMPENSATED = frozenset({"f32"})


def compensated(fmt: str, v: Var) -> bool:
    """Whether the state v of format fmt carries a Kahan companion."""
    return v.wide and fmt in COMPENSATED


def companion(name: str) -> str:
    """The Kahan compensation member of a wide float state."""
    return name + "_c"


@dataclass(frozen=True)
class StateMember:
    name: str
    ctype: str
    var: Var  # the state variable it belongs to
    is_companion: bool = False


def state_members(prog: Program, fmt: str) -> list[StateMember]:
    """The state struct's members in header order."""
    out = []
    for v in prog.states:
        if fmt == "q":
            out.append(StateMember(v.name, "int64_t" if v.wide else "int32_t", v))
        else:
            out.append(StateMember(v.name, C_TYPE[fmt], v))
            if compensated(fmt, v):
                out.append(StateMember(companion(v.name), C_TYPE[fmt], v, True))
    return out


#: significand bits of the float formats (the Kahan companions' bound is in ulps)
_PRECISION = {"f64": 53, "f32": 24}


def kahan_bound(lo: float, hi: float, fmt: str) -> float:
    """The largest |c| a Kahan companion can hold after a step, for a weight clamped to
    [lo, hi] (both already in the format): 1.5 U, U the ulp at M = max |bound|. The new sum
    t = w + y is within M unless clamped (then c = 0), so its rounding error is <= U/2; t - w
    is within 2M, so its rounding error is <= U; c = (t - w) - y is their sum, exactly
    representable when it is 1.5 U (U a power of two), and rounding is monotone."""
    m = max(abs(lo), abs(hi))
    if m == 0.0:
        return 0.0
    e = math.frexp(m)[1] - 1  # 2^e <= M < 2^(e+1)
    return 1.5 * math.ldexp(1.0, e - (_PRECISION[fmt] - 1))


def state_bounds(prog: Program, fmt: str, q: QLayout | None) -> list[tuple[StateMember, Any, Any]]:
    """What <p>_check_state_<t> accepts, per state member in header order: (member, lo, hi).

    q: the raw interval of the declared range, rounded outward (codegen.qbounds starts its
    analysis there and proves that every update stays inside, except the invalid-sample
    counter, which its select bounds by io.fault_after). Float: the declared bounds rounded
    to nearest in the format: every float state is written by a clamp or a choice whose bounds
    are literals or validated parameters of at most the declared range, each rounded to
    nearest, and rounding is monotone, so a step can leave a member at most that half ulp
    beyond its exact decimal bound and never farther. A Kahan companion: +-kahan_bound."""
    out: list[tuple[StateMember, Any, Any]] = []
    for m in state_members(prog, fmt):
        v = m.var
        if fmt == "q":
            assert q is not None, "the q bounds need the program's Q layout"
            lo_i, hi_i = state_raw_range(v, q.plan.var_frac[v.name])
            out.append((m, lo_i, hi_i))
            continue
        lo, hi = float_literal(v.lo, fmt), float_literal(v.hi, fmt)
        if m.is_companion:
            c = kahan_bound(lo, hi, fmt)
            out.append((m, -c, c))
        else:
            out.append((m, lo, hi))
    return out


def fields(prog: Program, fmt: str, q: QLayout) -> list[dict[str, Any]]:
    """Every field of the replay records, in record order (inputs, then outputs, then state)."""
    T = C_TYPE[fmt]
    pl = q.plan
    isq = fmt == "q"

    def kind(ctype: str, frac: int) -> dict[str, Any]:
        if ctype in ("double", "float"):
            return {"float_type": "binary64" if ctype == "double" else "binary32"}
        return {"frac_bits": frac}

    out: list[dict[str, Any]] = []
    for v in prog.inputs:
        out.append({"name": v.name, "role": "input", "ctype": T, "unit": v.unit, "range": [v.lo, v.hi],
                    **kind(T, pl.var_frac[v.name] if isq else 0)})
    ep = error_plan(prog, q if isq else None, fmt)
    for v, i in prog.outputs:
        iv = pl.intervals[i] if isq else None
        out.append({"name": v.name, "role": "output", "ctype": T, "unit": v.unit,
                    "range": [iv.lo, iv.hi] if iv is not None else None, **kind(T, pl.op_frac[i] if isq else 0),
                    "error_bound": stated(ep.err[i]), "error": error_line(prog, ep, v.name)})
    out.append({"name": "flags", "role": "output", "ctype": "uint32_t", "unit": "-", "range": None})
    for m in state_members(prog, fmt):
        out.append({"name": m.name, "role": "state", "ctype": m.ctype, "unit": m.var.unit,
                    "range": [m.var.lo, m.var.hi], **kind(m.ctype, pl.var_frac[m.var.name] if isq else 0)})
    return out


def to_raw(x: Any, ctype: str) -> int:
    """The unsigned bit pattern of a value of C type `ctype`."""
    if ctype == "double":
        return int(struct.unpack("<Q", struct.pack("<d", float(x)))[0])
    if ctype == "float":
        return int(np.asarray(x, dtype=np.float32).view(np.uint32))
    if ctype in ("int32_t", "uint32_t"):
        return int(x) & 0xFFFFFFFF
    return int(x) & 0xFFFFFFFFFFFFFFFF


def from_raw(u: int, ctype: str) -> Any:
    """The value of a 32-bit input field's bit pattern (double, float or int32_t)."""
    if ctype == "double":
        return struct.unpack("<d", struct.pack("<Q", u))[0]
    if ctype == "float":
        return np.uint32(u).view(np.float32)
    return u - (1 << 32) if u >= 1 << 31 else u


def hex_field(x: Any, ctype: str) -> str:
    return f"{to_raw(x, ctype):0{HEX_DIGITS[ctype]}x}"
