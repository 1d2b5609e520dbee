"""The generated RBFNN-HOSMC behind the simulator's Controller interface.

`rbfnn-hosmc-c:<fmt>` runs the generated C (ctypes), `rbfnn-hosmc-ref:<fmt>` the bit-true
Python reference of the same op list; <fmt> is f64, f32 or q, optionally `,spec=PATH` for
another FOWT spec (default: codegen/specs/fowt_r3.toml).
"""

from __future__ import annotations

from sim_python.controllers import Command, ControllerContext, Measurement, register_controller

DEFAULT_SPEC = "fowt_r3.toml"


class GeneratedController:
    def __init__(self, fmt: str, impl: str, spec_path: str | None = None, name: str | None = None) -> None:
        from codegen.spec import load, shipped_spec
        from codegen.target import GeneratedLaw

        spec = load(spec_path or shipped_spec(DEFAULT_SPEC))
        if spec.fowt is None:
            raise ValueError(f"{spec.source}: spec has no [fowt] section (not a FOWT controller)")
        self.law = GeneratedLaw(spec, fmt, impl)
        self.ts = spec.controller.sample_time
        self.name = name or f"rbfnn-hosmc-{impl}-{fmt}"

    def step(self, m: Measurement) -> Command:
        o = self.law.step({"rotor_speed": m.rotor_speed_rpm, "platform_pitch_rate": m.platform_pitch_rate_deg_s,
                           "blade_pitch": m.blade_pitch_deg})
        return Command(pitch_deg=o["pitch_cmd"], diag={"u0": o["u0"], "uNN": o["unn"], "u": o["u"], "e": o["e"],
                                                       "flags": float(o["flags"])})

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
        c = GeneratedController(fmt, "c" if impl == "c" else "python", path)
        if abs(c.ts - ctx.ts) > 1e-12:
            raise ValueError(f"rbfnn-hosmc-{impl}: spec sample time {c.ts} s differs from the run's {ctx.ts} s")
        return c
    return make


def register() -> None:
    register_controller("rbfnn-hosmc-c", _factory("c"))
    register_controller("rbfnn-hosmc-ref", _factory("ref"))
