"""The paper scenario open loop: one closed-loop run (generated C, f64) records the inputs the
controller read, rounded to the I/O contract's scaling (the numbers a host sends on the bus);
the generated C in f64, f32 and q then each step through those same inputs from reset. Shared by tests/test_qerror.py and `python tests/paper_open_loop.py [SPEC] [--decisions]`.

`--decisions` says where a format departs from f64: the C's state is recorded before every
step, every op is evaluated at every sample from it (the bit-true reference, vectorised over
the samples), and each decision of the op list (comparison, sign, clamp) that the format takes
otherwise than f64 is listed with f64's margin there; "own state" is the format run on its own,
"f64's state" one step of the format from f64's state (the decisions its arithmetic flips at
once, against those it inherits from a drifted state)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from codegen.controller import DEFAULT_FOWT_SPEC, Controller, shipped
from codegen.ir import Op
from codegen.native import GeneratedLaw
from codegen.records import state_members
from codegen.rounding import round_half_up_sat32
from sim_python.controller import Command, Measurement
from sim_python.generated import GeneratedController
from sim_python.run import Case


@dataclass
class OpenLoop:
    inputs: dict[str, np.ndarray]  # what the closed-loop controller read, per sample
    outputs: dict[str, dict[str, np.ndarray]]  # format -> output -> per sample (flags as int)


class _Recorder:
    def __init__(self, inner: GeneratedController, names: list[tuple[str, str]]) -> None:
        self.inner, self.names = inner, names
        self.name, self.ts = inner.name, inner.ts
        self.rows: list[list[float]] = []

    def step(self, m: Measurement) -> Command:
        self.rows.append([getattr(m, meas) for _, meas in self.names])
        return self.inner.step(m)

    def close(self) -> None:
        self.inner.close()


@lru_cache(maxsize=4)
def open_loop(spec: str = DEFAULT_FOWT_SPEC, duration: float = 600.0, seed: int = 1) -> OpenLoop:
    ctrl: Controller = shipped(spec)
    names = [(s.name, str(s.measurement)) for s in ctrl.inputs]
    rec = _Recorder(GeneratedController(ctrl, "f64", "c"), names)
    Case(scenario="paper", duration=duration, seed=seed).setup().run(rec)
    x = np.asarray(rec.rows)
    # the values on the bus: each input rounded (half up) to its I/O contract's scaling, so
    # every format reads the same numbers (the q controller cannot read others)
    inputs = {n: np.floor(x[:, j] * 2.0**s.frac + 0.5) * 2.0**-s.frac if s.frac is not None else x[:, j]
              for j, ((n, _), s) in enumerate(zip(names, ctrl.inputs))}
    outputs: dict[str, dict[str, np.ndarray]] = {}
    for fmt in ("f64", "f32", "q"):
        law = GeneratedLaw(ctrl, fmt, "c")
        cols: dict[str, list[float]] = {}
        for k in range(x.shape[0]):
            o = law.step({n: inputs[n][k] for n, _ in names})
            for key, v in o.items():
                cols.setdefault(key, []).append(v)
        outputs[fmt] = {k: np.asarray(v, dtype=np.int64 if k == "flags" else np.float64) for k, v in cols.items()}
    return OpenLoop(inputs, outputs)


def flag_counts(ctrl: Controller, flags: np.ndarray) -> dict[str, int]:
    """How many samples set each flag bit (by the program's flag names; bit 31 is Q_SAT)."""
    out = {name: int(np.count_nonzero(flags & (1 << i))) for i, (name, _) in enumerate(ctrl.program.flags)}
    out["Q_SAT"] = int(np.count_nonzero(flags & (1 << 31)))
    return {k: v for k, v in out.items() if v}


@dataclass
class Decision:
    op: int  # the op's id
    kind: str  # gt, sgn or clamp (with its flag)
    own: np.ndarray  # samples where the format, on its own state, decides otherwise than f64
    local: np.ndarray  # the same, one step from f64's state
    margin: np.ndarray  # f64's margin at every sample (a - b, the sign's argument, the distance to a bound)


def _states(ctrl: Controller, fmt: str, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The generated C's state members before every step (raw values)."""
    law = GeneratedLaw(ctrl, fmt, "c")
    names = [v.name for v in ctrl.program.inputs]
    members = [m.name for m in state_members(ctrl.program, fmt)]
    n = len(inputs[names[0]])
    dt = np.int64 if fmt == "q" else np.float64 if fmt == "f64" else np.float32
    st = {m: np.zeros(n, dtype=dt) for m in members}
    for k in range(n):
        for m in members:
            st[m][k] = getattr(law.c_state, m)
        law.step({nm: inputs[nm][k] for nm in names})
    return st


def _op_values(ctrl: Controller, fmt: str, inputs: dict[str, np.ndarray], st: dict[str, np.ndarray]) -> list[np.ndarray]:
    """Every op's value at every sample (q: dequantised), one vectorised reference step."""
    ref = ctrl.reference(fmt)
    p = ctrl.program
    n = len(next(iter(st.values())))
    if fmt == "q":
        ins = {v.name: np.array([round_half_up_sat32(float(x), ctrl.q.plan.var_frac[v.name]) for x in inputs[v.name]],
                                dtype=np.int64) for v in p.inputs}
    else:
        ins = {v.name: np.asarray(inputs[v.name], dtype=np.float64 if fmt == "f64" else np.float32) for v in p.inputs}
    flags = np.zeros(n, dtype=np.int64)
    run = ref._run_q if fmt == "q" else ref._run_float  # noqa: SLF001 (the op values, not only the outputs)
    vals = run(ref.default_params(), st, ins, flags, n)
    out = []
    for o, x in zip(p.ops, vals):
        x = np.asarray(x[0] if isinstance(x, tuple) else x, dtype=np.float64)
        if fmt == "q" and o.kind not in ("gt", "or", "and", "not", "inrange", "setflag", "acc_add"):
            x = x * 2.0 ** -ctrl.q.plan.op_frac[o.id]
        out.append(x)
    return out


def _from_f64(ctrl: Controller, fmt: str, st: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """f64's states in the format's representation (q: rounded to each state's format)."""
    if fmt == "f32":
        return {k: v.astype(np.float32) for k, v in st.items()}
    return {v.name: np.floor(st[v.name] * 2.0 ** ctrl.q.plan.var_frac[v.name] + 0.5).astype(np.int64)
            for v in ctrl.program.states}


def _side(o: Op, v: list[np.ndarray]) -> np.ndarray:
    """The decision op `o` takes at every sample: a comparison's truth, a sign, a clamp's activity."""
    if o.kind == "gt":
        return v[o.id].astype(bool)
    if o.kind == "sgn":
        return np.sign(v[o.id])
    return (v[o.args[0]] < v[o.args[1]]) | (v[o.args[0]] > v[o.args[2]])


def decisions(spec: str, fmt: str = "q") -> list[Decision]:
    """Every decision of the op list that `fmt` takes otherwise than f64 somewhere in the run."""
    ctrl = shipped(spec)
    ol = open_loop(spec)
    s64 = _states(ctrl, "f64", ol.inputs)
    v64 = _op_values(ctrl, "f64", ol.inputs, s64)
    vown = _op_values(ctrl, fmt, ol.inputs, _states(ctrl, fmt, ol.inputs))
    vloc = _op_values(ctrl, fmt, ol.inputs, _from_f64(ctrl, fmt, s64))
    out = []
    for o in ctrl.program.ops:
        if o.kind == "gt":
            margin = v64[o.args[0]] - v64[o.args[1]]
        elif o.kind == "sgn":
            margin = v64[o.args[0]]
        elif o.kind == "clamp" and o.attr[0]:
            margin = np.minimum(np.abs(v64[o.args[0]] - v64[o.args[1]]), np.abs(v64[o.args[0]] - v64[o.args[2]]))
        else:
            continue
        ref = _side(o, v64)
        own, local = np.nonzero(_side(o, vown) != ref)[0], np.nonzero(_side(o, vloc) != ref)[0]
        if len(own) or len(local):
            out.append(Decision(o.id, o.kind + (f" {o.attr[0]}" if o.kind == "clamp" else ""), own, local, margin))
    return out


def main(argv: list[str]) -> int:
    show = "--decisions" in argv
    argv = [a for a in argv if a != "--decisions"]
    spec = argv[0] if argv else DEFAULT_FOWT_SPEC
    ol = open_loop(spec)
    ctrl = shipped(spec)
    ref = ol.outputs["f64"]["pitch_cmd"]
    for fmt in ("f32", "q"):
        d = np.abs(ol.outputs[fmt]["pitch_cmd"] - ref)
        k = int(np.argmax(d))
        print(f"{fmt}: max |pitch_cmd - f64| = {d[k]:.3g} deg at sample {k} (t = {k * ctrl.sample_time:.2f} s)")
    for fmt in ("f64", "f32", "q"):
        print(f"{fmt}: flags set in {len(ref)} samples: {flag_counts(ctrl, ol.outputs[fmt]['flags'])}")
    if show:
        ts = ctrl.sample_time
        for fmt in ("f32", "q"):
            print(f"{fmt}: decisions taken otherwise than f64 (op, kind, samples on its own state / from f64's; "
                  "first ones: t [s] and f64's margin)")
            for d in decisions(spec, fmt):
                first = ", ".join(f"{k * ts:.2f} s ({d.margin[k]:.2g})" for k in d.own[:4])
                print(f"  t{d.op} {d.kind}: {len(d.own)} / {len(d.local)}; {first}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
