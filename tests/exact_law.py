"""The exact law: the op list evaluated in mpmath (113-bit floats, exact kernels), the oracle
of the error bounds of codegen.qerror.

Parameters take their exact (60-digit) values, not the rounded literals a format uses;
sqrt, cbrt, n-th roots and exp are mpmath's. Vectorised over numpy object arrays of mpf, one
op at a time for all points at once. Also: points every format represents exactly (so the
law and the three formats read the same numbers), random or near the switching manifold.
"""

from __future__ import annotations

from typing import Any

import mpmath
import numpy as np

from codegen.ir import Program

PREC = 113
_one = np.frompyfunc(lambda x: mpmath.mpf(x), 1, 1)
_sqrt = np.frompyfunc(lambda x: mpmath.sqrt(x) if x > 0 else mpmath.mpf(0), 1, 1)
_cbrt = np.frompyfunc(lambda x: mpmath.cbrt(x) if x >= 0 else -mpmath.cbrt(-x), 1, 1)
_exp = np.frompyfunc(mpmath.exp, 1, 1)
_sgn = np.frompyfunc(lambda x: mpmath.mpf((x > 0) - (x < 0)), 1, 1)
_floor = np.frompyfunc(lambda x: int(mpmath.floor(x)), 1, 1)


def _b(x: Any) -> np.ndarray:
    return np.asarray(x).astype(bool)


def evaluate(p: Program, inputs: dict[str, np.ndarray], states: dict[str, np.ndarray]
             ) -> tuple[list[Any], dict[int, np.ndarray]]:
    """Values of every op (object arrays of mpf; booleans as bool arrays) at the points given
    as exact binary floats (float64 arrays), and the decided quantity's distance from its
    threshold for every decision op (sgn, gt, inrange), as float64."""
    var = {v.name: v for v in p.params}
    n = len(next(iter(inputs.values())))
    margins: dict[int, np.ndarray] = {}
    with mpmath.workprec(PREC):
        val: list[Any] = []
        for o in p.ops:
            a = [val[i] for i in o.args]
            k = o.kind
            if k == "input":
                r = _one(np.asarray(inputs[o.attr[0]], dtype=np.float64))
            elif k in ("state", "acc_read"):
                r = _one(np.asarray(states[o.attr[0]], dtype=np.float64))
            elif k == "param":
                r = np.full(n, +var[o.attr[0]].default, dtype=object)
            elif k == "const":
                r = np.full(n, mpmath.mpf(o.attr[0]), dtype=object)
            elif k == "add":
                r = a[0] + a[1]
            elif k == "sub":
                r = a[0] - a[1]
            elif k == "mul":
                r = a[0] * a[1]
            elif k == "neg":
                r = -a[0]
            elif k == "abs":
                r = np.abs(a[0])
            elif k == "sgn":
                r = _sgn(a[0])
                margins[o.id] = np.abs(a[0]).astype(np.float64)
            elif k == "sqrt":
                r = _sqrt(a[0])
            elif k == "cbrt":
                r = _cbrt(a[0])
            elif k == "root":
                r = np.frompyfunc(lambda x, nn=o.attr[0]: mpmath.root(x, nn) if x > 0 else mpmath.mpf(0), 1, 1)(a[0])
            elif k == "exp":
                r = _exp(a[0])
            elif k == "clamp":
                r = np.where(_b(a[0] < a[1]), a[1], np.where(_b(a[0] > a[2]), a[2], a[0]))
            elif k == "mulclamp":
                t = a[0] * a[1]
                r = np.where(_b(t < a[2]), a[2], np.where(_b(t > a[3]), a[3], t))
            elif k == "div":
                r = a[0] / a[1]
            elif k == "ratio":
                nz = _b(a[1] != 0)
                t = np.where(nz, a[0], 0) / np.where(nz, a[1], 1)
                t = np.where(_b(t > 0), t, mpmath.mpf(0))
                r = np.where(_b(t > 1), mpmath.mpf(1), t)
            elif k == "interp":
                x0, step = mpmath.mpf(o.attr[0]), mpmath.mpf(o.attr[1])
                nt = len(a) - 1
                fr = (a[0] - x0) / step
                fr = np.where(_b(fr > 0), fr, mpmath.mpf(0))
                fr = np.where(_b(fr > nt - 1), mpmath.mpf(nt - 1), fr)
                i = np.minimum(_floor(fr).astype(np.int64), nt - 2)
                tab = np.stack(a[1:])
                lo = tab[i, np.arange(n)]
                hi = tab[i + 1, np.arange(n)]
                r = lo + (fr - i) * (hi - lo)
            elif k == "gt":
                r = _b(a[0] > a[1])
                margins[o.id] = np.abs(a[0] - a[1]).astype(np.float64)
            elif k == "inrange":
                r = _b(a[0] >= a[1]) & _b(a[0] <= a[2])
                margins[o.id] = np.minimum(np.abs(a[0] - a[1]).astype(np.float64),
                                           np.abs(a[0] - a[2]).astype(np.float64))
            elif k == "or":
                r = a[0] | a[1]
            elif k == "and":
                r = a[0] & a[1]
            elif k == "not":
                r = ~a[0]
            elif k == "setflag":
                r = a[0]
            elif k == "select":
                r = np.where(a[0], a[1], a[2])
            elif k == "acc_add":
                w = _one(np.asarray(states[o.attr[0]], dtype=np.float64))
                t = w + a[0] * a[1]
                r = np.where(_b(t > a[2]), a[2], np.where(_b(t < -a[2]), -a[2], t))
            else:
                raise ValueError(f"no exact rule for {k}")
            val.append(r)
    return val, margins


def exact_value(x: np.ndarray, frac: int, bits: int = 24) -> np.ndarray:
    """x rounded to a multiple of 2^-frac with at most `bits` significant bits: a number the
    Q format (frac), float32 and float64 all hold exactly."""
    raw = np.round(np.asarray(x, dtype=np.float64) * 2.0**frac).astype(np.int64)
    mag = np.abs(raw)
    drop = np.maximum(np.floor(np.log2(np.maximum(mag, 1))).astype(np.int64) + 1 - bits, 0)
    raw = np.sign(raw) * ((mag >> drop) << drop)
    return raw.astype(np.float64) * 2.0**-frac
