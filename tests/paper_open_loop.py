"""The paper scenario open loop: one closed-loop run (generated C, f64) records the inputs the
controller read, rounded to the I/O contract's scaling (the numbers a host sends on the bus);
the generated C in f64, f32 and q then each step through those same inputs from reset. Shared by tests/test_qerror.py and `python tests/paper_open_loop.py [SPEC]`."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from codegen.controller import DEFAULT_FOWT_SPEC, Controller, shipped
from codegen.native import GeneratedLaw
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


def main(argv: list[str]) -> int:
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
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
