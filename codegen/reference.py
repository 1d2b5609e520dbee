"""The bit-true Python reference: executes the op list, op for op, in the target arithmetic.

f64 with numpy float64, f32 with numpy float32 (every intermediate rounded to float, as C
with FLT_EVAL_METHOD 0 and no FMA contraction), q with numpy int64 holding int32/int64 raws
(codegen.fixedpoint mirrors runtime/hosmc_q.h). Values are arrays: one step runs many
independent samples at once; a trajectory runs step after step with the state carried.
"""

from __future__ import annotations

from typing import Any

import mpmath
import numpy as np

from . import fixedpoint as fx
from . import kernels
from .formats import QLayout, float_literal, q_layout
from .ir import Program
from .records import companion, compensated, state_bounds, state_members

OK, ERR_NULL, ERR_STATE_BASE = 0, -1, -2  # the codes of <p>_check_state_<t> (controller.h.jinja)

DT = {"f64": np.float64, "f32": np.float32}


class Reference:
    def __init__(self, prog: Program, fmt: str, layout: QLayout | None = None) -> None:
        if fmt not in ("f64", "f32", "q"):
            raise ValueError(f"format must be f64, f32 or q (got {fmt!r})")
        self.p = prog
        self.fmt = fmt
        self.q: QLayout | None = (layout or q_layout(prog)) if fmt == "q" else None
        self.bits = {n: i for i, (n, _) in enumerate(prog.flags)}
        self.p_state = {v.name: v for v in prog.states}

    # ---------------------------------------------------------------- raw values
    def default_params(self) -> dict[str, Any]:
        if self.q is not None:
            return dict(self.q.param_raw)
        dt: Any = DT[self.fmt]
        return {v.name: dt(float_literal(v.default, self.fmt)) for v in self.p.params}

    def state_fields(self) -> list[tuple[str, str]]:
        """(field, C type) of the state struct in header order."""
        return [(m.name, m.ctype) for m in state_members(self.p, self.fmt)]

    def init_state(self, n: int = 1) -> dict[str, np.ndarray]:
        st: dict[str, np.ndarray] = {}
        for v in self.p.states:
            if self.q is not None:
                frac = self.q.plan.var_frac[v.name]
                st[v.name] = np.full(n, fx.to_q(v.default, frac) if not v.wide else int(v.default * 2**frac), dtype=np.int64)
            else:
                dt: Any = DT[self.fmt]
                st[v.name] = np.full(n, float_literal(v.default, self.fmt), dtype=dt)
                if compensated(self.fmt, v):
                    st[companion(v.name)] = np.zeros(n, dtype=dt)
        return st

    def check_state(self, params: dict[str, Any] | None, state: dict[str, np.ndarray]) -> np.ndarray:
        """<p>_check_state_<t> per lane: 0, or ERR_STATE_BASE - i for the first member i outside
        what records.state_bounds accepts (the same comparisons in the format's type; a NaN
        fails both). ``params`` None stands for the C's NULL pointer."""
        n = len(next(iter(state.values())))
        if params is None:
            return np.full(n, ERR_NULL, dtype=np.int64)
        code = np.zeros(n, dtype=np.int64)
        for i, (m, lo, hi) in enumerate(state_bounds(self.p, self.fmt, self.q)):
            if self.q is not None:  # raws as Python ints: an int64 member compares exactly
                x = [int(v) for v in state[m.name]]
                ok = np.array([lo <= v <= hi for v in x], dtype=bool)
            else:
                dt: Any = DT[self.fmt]
                x_ = np.asarray(state[m.name], dtype=dt)
                ok = (x_ >= dt(lo)) & (x_ <= dt(hi))
            code = np.where((code == 0) & ~ok, ERR_STATE_BASE - i, code)
        return code

    def state_name(self, code: int) -> str | None:
        """<p>_state_name_<t>: the member a check_state code names, else None."""
        names = [m.name for m in state_members(self.p, self.fmt)]
        i = ERR_STATE_BASE - code
        return names[i] if 0 <= i < len(names) else None

    # ---------------------------------------------------------------- one step
    def step(self, params: dict[str, Any], state: dict[str, np.ndarray], inputs: dict[str, np.ndarray]
             ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        n = len(next(iter(inputs.values())))
        flags = np.zeros(n, dtype=np.int64)
        val = self._run_q(params, state, inputs, flags, n) if self.q is not None else \
            self._run_float(params, state, inputs, flags, n)
        out = {name: val[i] for (var, i) in self.p.outputs for name in [var.name]}
        out["flags"] = flags
        new_state = dict(state)
        for name, i in self.p.updates:
            if isinstance(val[i], tuple):
                for k, v in val[i][1].items():
                    new_state[k] = v
            elif self.q is not None and self.q.update_shift.get(name, 0):
                new_state[name] = fx.rescale(val[i], self.q.update_shift[name], flags)
            else:
                new_state[name] = val[i]
        return out, new_state

    def _run_float(self, params: dict[str, Any], state: dict[str, np.ndarray], inputs: dict[str, np.ndarray],
                   flags: np.ndarray, n: int) -> list[Any]:
        dt: Any = DT[self.fmt]
        k32 = self.fmt == "f32"
        sqrt = kernels.sqrt_f32 if k32 else kernels.sqrt_f64
        cbrt = kernels.cbrt_f32 if k32 else kernels.cbrt_f64
        exp = kernels.exp_f32 if k32 else kernels.exp_f64
        root = getattr(kernels, "root_f32" if k32 else "root_f64", None)
        v: list[Any] = []
        for o in self.p.ops:
            a = [v[i] for i in o.args]
            k = o.kind
            r: Any
            if k == "input":
                r = np.asarray(inputs[o.attr[0]], dtype=dt)
            elif k == "param":
                r = np.full(n, params[o.attr[0]], dtype=dt)
            elif k in ("state", "acc_read"):
                r = state[o.attr[0]]
            elif k == "const":
                r = np.full(n, float_literal(o.attr[0], self.fmt), dtype=dt)
            elif k == "add":
                r = a[0] + a[1]
            elif k == "sub":
                r = a[0] - a[1]
            elif k == "mul":
                r = a[0] * a[1]
            elif k == "neg":
                r = -a[0]
            elif k == "abs":  # the sign bit cleared, as the C does (-0.0 -> +0.0)
                r = np.abs(a[0])
            elif k == "sgn":
                r = ((a[0] > 0).astype(dt) - (a[0] < 0).astype(dt)).astype(dt)
            elif k == "sqrt":
                r = np.asarray(sqrt(a[0]), dtype=dt)
            elif k == "cbrt":
                r = np.asarray(cbrt(a[0]), dtype=dt)
            elif k == "root":
                assert root is not None, "kernels.root_* missing"
                r = np.asarray(root(a[0], o.attr[0]), dtype=dt)
            elif k == "exp":
                r = np.asarray(exp(a[0]), dtype=dt)
            elif k == "clamp":
                lo, hi = a[1], a[2]
                below, above = a[0] < lo, a[0] > hi
                if o.attr[0]:
                    flags |= np.where(below | above, 1 << self.bits[o.attr[0]], 0)
                r = np.where(below, lo, np.where(above, hi, a[0]))
            elif k == "mulclamp":
                t = a[0] * a[1]
                r = np.where(t < a[2], a[2], np.where(t > a[3], a[3], t))
            elif k == "div":
                with np.errstate(all="ignore"):
                    r = a[0] / a[1]
            elif k == "ratio":  # b != 0 ? clamp(a / b, 0, 1) : 0, NaN -> 0
                nz = a[1] != 0
                with np.errstate(all="ignore"):
                    t = a[0] / np.where(nz, a[1], dt(1))
                t = np.where(nz & (t > 0), t, dt(0))
                r = np.where(t > 1, dt(1), t)
            elif k == "interp":
                x0 = dt(float_literal(o.attr[0], self.fmt))
                inv = dt(float_literal(1 / mpmath.mpf(o.attr[1]), self.fmt))
                nt = len(a) - 1
                with np.errstate(all="ignore"):
                    fr = (a[0] - x0) * inv
                fr = np.where(fr > 0, fr, dt(0))
                fr = np.where(fr > nt - 1, dt(nt - 1), fr)
                i = np.minimum(fr.astype(np.int32), nt - 2)
                t = (fr - i.astype(dt)).astype(dt)
                tab = np.stack(a[1:])
                lo_ = np.take_along_axis(tab, i[None, :].astype(np.int64), axis=0)[0]
                hi_ = np.take_along_axis(tab, (i + 1)[None, :].astype(np.int64), axis=0)[0]
                r = lo_ + t * (hi_ - lo_)
            elif k == "gt":
                r = a[0] > a[1]
            elif k == "or":
                r = a[0] | a[1]
            elif k == "and":
                r = a[0] & a[1]
            elif k == "not":
                r = ~a[0]
            elif k == "inrange":
                r = (a[0] >= a[1]) & (a[0] <= a[2])
            elif k == "setflag":
                flags |= np.where(a[0], 1 << self.bits[o.attr[0]], 0)
                r = a[0]
            elif k == "select":
                r = np.where(a[0], a[1], a[2])
            elif k == "acc_add":  # a (Kahan where compensated) step, then the projection clamp
                name = o.attr[0]
                kahan = compensated(self.fmt, self.p_state[name])
                w = state[name]
                inc = a[0] * a[1]
                if kahan:
                    c = state[companion(name)]
                    y = inc - c
                    t = w + y
                    cn = (t - w) - y
                else:
                    t = w + inc
                lim = a[2]
                hi_, lo_ = t > lim, t < -lim
                flags |= np.where(hi_ | lo_, 1 << self.bits[o.attr[1]], 0)
                t = np.where(hi_, lim, np.where(lo_, -lim, t))
                nxt = {name: t.astype(dt)}
                if kahan:
                    nxt[companion(name)] = np.where(hi_ | lo_, np.zeros_like(cn), cn).astype(dt)
                r = (t, nxt)
            else:
                raise ValueError(f"no float rule for {k}")
            if not isinstance(r, tuple) and k not in ("gt", "or", "and", "not", "inrange", "setflag"):
                r = np.asarray(r, dtype=dt)
            v.append(r)
        return v

    def _run_q(self, params: dict[str, Any], state: dict[str, np.ndarray], inputs: dict[str, np.ndarray],
               flags: np.ndarray, n: int) -> list[Any]:
        q = self.q
        assert q is not None
        f = q.plan.op_frac
        v: list[Any] = []
        for o, d in zip(self.p.ops, q.op):
            a = [v[i] for i in o.args]
            k = o.kind
            r: Any
            if k == "input":  # the raw int32 as received: the op list checks it (inrange, clamp)
                r = np.asarray(inputs[o.attr[0]], dtype=np.int64)
            elif k == "param":
                r = np.full(n, int(params[o.attr[0]]), dtype=np.int64)
            elif k == "state":
                r = state[o.attr[0]]
            elif k == "const":
                r = np.full(n, d["raw"], dtype=np.int64)
            elif k == "add":
                r = fx.add(a[0], d["sa"], a[1], d["sb"], d["sh"], flags)
            elif k == "sub":
                r = fx.sub(a[0], d["sa"], a[1], d["sb"], d["sh"], flags)
            elif k == "mul":
                r = fx.mul(a[0], a[1], d["sh"], flags)
            elif k == "neg":
                r = fx.neg(a[0], d["sh"], flags)
            elif k == "abs":
                r = fx.abs_(a[0], d["sh"], flags)
            elif k == "sgn":
                r = fx.sgn(a[0], d["one"])
            elif k == "sqrt":
                r = fx.sqrt(a[0], d["s"])
            elif k == "cbrt":
                r = fx.cbrt(a[0], d["s"])
            elif k == "root":
                r = fx.root(a[0], o.attr[0], d["s"])
            elif k == "exp":
                x = fx.rescale(a[0], d["pre"], flags) if d["pre"] else a[0]
                r = np.asarray(kernels.exp_q(x, d["fx"], f[o.id]), dtype=np.int64)
            elif k == "clamp":
                lo, hi = fx.bound(a[1], d["slo"]), fx.bound(a[2], d["shi"])
                r = fx.clamp(a[0], lo, hi, 1 << self.bits[o.attr[0]] if o.attr[0] else 0, flags)
            elif k == "mulclamp":
                pr = a[0] * a[1]
                lo_, hi_ = fx.shift64(a[2], d["slo"]), fx.shift64(a[3], d["shi"])
                pr = np.where(pr < lo_, lo_, np.where(pr > hi_, hi_, pr))
                r = fx.rescale(pr, d["sh"], flags)
            elif k == "div":
                r = fx.div(a[0], a[1], d["s"], flags)
            elif k == "ratio":
                r = fx.ratio(a[0], a[1], d["sa"], d["sb"])
            elif k == "interp":
                r = fx.interp(a[0], a[1:], d["x0"], d["k"], d["kk"])
            elif k == "gt":
                r = fx.shift64(a[0], d["sa"]) > fx.shift64(a[1], d["sb"])
            elif k == "or":
                r = a[0] | a[1]
            elif k == "and":
                r = a[0] & a[1]
            elif k == "not":
                r = ~a[0]
            elif k == "inrange":
                x = a[0]
                r = (fx.shift64(x, d["sa"]) >= fx.shift64(a[1], d["sl"])) & (fx.shift64(x, d["sa2"]) <= fx.shift64(a[2], d["sh"]))
            elif k == "setflag":
                flags |= np.where(a[0], 1 << self.bits[o.attr[0]], 0)
                r = a[0]
            elif k == "select":  # C evaluates one branch only: so do its flags
                fa, fb = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
                ra, rb = fx.rescale(a[1], d["sa"], fa), fx.rescale(a[2], d["sb"], fb)
                flags |= np.where(a[0], fa, fb)
                r = np.where(a[0], ra, rb)
            elif k == "acc_read":
                r = fx.rescale(state[o.attr[0]], d["sh"], flags)
            elif k == "acc_add":
                lim = fx.shift64(a[2], d["slim"])
                nv = fx.acc_add(state[o.attr[0]], a[0], a[1], d["sh"], lim, 1 << self.bits[o.attr[1]], flags)
                r = (nv, {o.attr[0]: nv})
            else:
                raise ValueError(f"no Q rule for {k}")
            v.append(r)
        return v
