"""The generated RBFNN-HOSMC behind the simulator's Controller interface.

`rbfnn-hosmc-c:<fmt>` runs the generated C (ctypes), `rbfnn-hosmc-ref:<fmt>` the bit-true
Python reference of the same op list; <fmt> is f64, f32 or q, optionally `,spec=PATH` (or a shipped spec by its file name, `spec=fowt_r3.toml`) for
another FOWT spec (default: codegen.controller.DEFAULT_FOWT_SPEC). Which measurement feeds which input
is the spec's I/O contract (`[[io.input]] measurement`), not a table here.
"""

from __future__ import annotations

from pathlib import Path

from codegen.controller import DEFAULT_FOWT_SPEC, Controller, load_controller, shipped
from codegen.native import GeneratedLaw
from sim_python.controller import Command, ControllerContext, Measurement

DIAG = {"u0": "u0", "uNN": "unn", "u": "u", "e": "e"}  # diagnostic name -> controller output


class GeneratedController:
    def __init__(self, ctrl: Controller, fmt: str, impl: str, name: str | None = None) -> None:
        if ctrl.spec.kind == "chain":
            raise ValueError(f"{ctrl.spec.source}: not a FOWT controller (no [fowt] or [region3] section)")
        self.law = GeneratedLaw(ctrl, fmt, impl)
        self.ts = ctrl.sample_time
        self.name = name or f"rbfnn-hosmc-{impl}-{fmt}"
        missing = [s.name for s in ctrl.inputs if s.measurement is None]
        if missing:
            raise ValueError(f"{ctrl.spec.source}: io.input {', '.join(missing)}: no measurement declared")
        self._feed = [(s.name, str(s.measurement)) for s in ctrl.inputs]
        self._cmd = ctrl.spec.io.output("pitch_cmd").name

    def step(self, m: Measurement) -> Command:
        o = self.law.step({name: getattr(m, meas) for name, meas in self._feed})
        diag = {k: o[v] for k, v in DIAG.items()}
        diag["flags"] = float(o["flags"])
        return Command(pitch_deg=o[self._cmd], diag=diag)

    def close(self) -> None:
        pass


def _factory(impl: str):  # type: ignore[no-untyped-def]
    def make(spec: str, ctx: ControllerContext) -> GeneratedController:
        fmt, *opts = (spec or "f64").split(",")
        if fmt not in ("f64", "f32", "q"):
            raise ValueError(f"rbfnn-hosmc-{impl}: format must be f64, f32 or q (got {fmt!r})")
        path = None
        for o in opts:
            k, _, v = o.partition("=")
            if k != "spec" or not v:
                raise ValueError(f"rbfnn-hosmc-{impl}: unknown option {o!r} (allowed: spec=PATH)")
            path = v
        # a shipped spec by its file name (spec=fowt_r3.toml), else a path
        shipped_name = path and "/" not in path and not Path(path).is_file()
        ctrl = shipped(path) if shipped_name else load_controller(path) if path else shipped(DEFAULT_FOWT_SPEC)
        c = GeneratedController(ctrl, fmt, "c" if impl == "c" else "python")
        if abs(c.ts - ctx.ts) > 1e-12:
            raise ValueError(f"rbfnn-hosmc-{impl}: spec sample time {c.ts} s differs from the run's {ctx.ts} s")
        return c
    return make


FACTORIES = {"rbfnn-hosmc-c": _factory("c"), "rbfnn-hosmc-ref": _factory("ref")}
