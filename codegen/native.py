"""The generated controller as a Python object: the bit-true reference or the compiled C.

`GeneratedLaw(ctrl, fmt, impl)` steps one sample at a time with physical inputs (floats in
the spec's units) and returns physical outputs; quantisation is explicit: f32 rounds to the
nearest float, q rounds half up to the input's Q format (as a CAN codec with the same
scaling would). `impl="c"` compiles the controller's generated C (the text of
`generated_c/<spec>/`) into a shared library in a cache folder outside the working directory,
keyed by the content hash, and calls it through ctypes: the same C a PLC runs. Both keep
their state between steps; `raw_step` exposes the raw values for bit-for-bit comparisons.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .controller import Controller
from .rounding import round_half_up_sat32
from .toolchain import SHARED, compile_c

CT = {"double": ctypes.c_double, "float": ctypes.c_float, "int32_t": ctypes.c_int32,
      "int64_t": ctypes.c_int64, "uint32_t": ctypes.c_uint32}


def cache_root() -> Path:
    """Where compiled controllers are kept: $HOSMC_CACHE or $XDG_CACHE_HOME/hosmc (~/.cache/hosmc)."""
    if os.environ.get("HOSMC_CACHE"):
        return Path(os.environ["HOSMC_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hosmc"


def _struct(name: str, members: list[Any]) -> type[ctypes.Structure]:
    return type(name, (ctypes.Structure,), {"_fields_": [(m.name, CT[m.ctype]) for m in members]})


def build_shared(ctrl: Controller, fmt: str, root: Path | None = None) -> Path:
    """Compile the controller's `<name>_<fmt>.c` into a shared library, cached by content:
    `<cache>/native/<name>_<fmt>_<hash>/lib<name>_<fmt>.so`."""
    texts = ctrl.texts_for([fmt])
    key = hashlib.sha256("".join(k + texts[k] for k in sorted(texts)).encode()).hexdigest()[:16]
    d = (root or cache_root() / "native") / f"{ctrl.name}_{fmt}_{key}"
    lib = d / f"lib{ctrl.name}_{fmt}.so"
    if lib.exists():
        return lib
    d.mkdir(parents=True, exist_ok=True)
    for k, v in texts.items():
        (d / k).write_text(v)
    # build beside, then rename: a concurrent process never loads a half-written library
    with tempfile.TemporaryDirectory(dir=d) as tmp:
        out = compile_c([d / f"{ctrl.name}_{fmt}.c"], Path(tmp) / lib.name, include=[d], extra=SHARED)
        os.replace(out, lib)
    return lib


class GeneratedLaw:
    def __init__(self, ctrl: Controller, fmt: str, impl: str = "python") -> None:
        if impl not in ("python", "c"):
            raise ValueError(f"impl must be 'python' or 'c' (got {impl!r})")
        self.ctrl, self.fmt, self.impl = ctrl, fmt, impl
        self.spec = ctrl.spec
        self.p = ctrl.program
        self.em = ctrl.emitter(fmt)
        self.q = ctrl.q if fmt == "q" else None
        self.library: Path | None = None
        self.in_names = [v.name for v in self.p.inputs]
        self.out_names = [v.name for v, _ in self.p.outputs] + ["flags"]
        if self.q is not None:
            self._in_frac = {n: self.q.plan.var_frac[n] for n in self.in_names}
            self._out_scale = {v.name: 2.0 ** -self.q.plan.op_frac[i] for v, i in self.p.outputs}
        if impl == "python":
            self.ref = ctrl.reference(fmt)
            self.params = self.ref.default_params()
            self.state = self.ref.init_state(1)
        else:
            self._load_c()

    def _load_c(self) -> None:
        self.library = build_shared(self.ctrl, self.fmt)
        lib = ctypes.CDLL(str(self.library))
        P, f = self.p.name, self.fmt
        self.Params = _struct("Params", self.em.param_members())
        self.State = _struct("State", self.em.state_members())
        self.Input = _struct("Input", self.em.input_members())
        self.Output = _struct("Output", self.em.output_members())
        self.c_params = self.Params.in_dll(lib, f"{P}_default_params_{f}")
        self.c_state, self.c_in, self.c_out = self.State(), self.Input(), self.Output()
        self._step = getattr(lib, f"{P}_step_{f}")
        self._step.restype = None
        self._check = getattr(lib, f"{P}_check_state_{f}")
        self._check.restype = ctypes.c_int
        self._reset = getattr(lib, f"{P}_reset_{f}")
        self._reset.restype = None
        init = getattr(lib, f"{P}_init_{f}")
        init.restype = ctypes.c_int
        rc = init(ctypes.byref(self.c_params), ctypes.byref(self.c_state))
        if rc != 0:
            raise RuntimeError(f"{P}_init_{f} returned {rc}")
        self._lib = lib

    # ---------------------------------------------------------------- state
    def check_state(self) -> int:
        """<p>_check_state_<t> of the current state: 0, or the code naming the first bad member."""
        if self.impl == "python":
            return int(self.ref.check_state(self.params, self.state)[0])
        return int(self._check(ctypes.byref(self.c_params), ctypes.byref(self.c_state)))

    def state_name(self, code: int) -> str | None:
        """The state member a check_state code names."""
        return self.ctrl.reference(self.fmt).state_name(code)

    def reset(self) -> None:
        """<p>_reset_<t>: the state back to its initial values."""
        if self.impl == "python":
            self.state = self.ref.init_state(1)
        else:
            self._reset(ctypes.byref(self.c_params), ctypes.byref(self.c_state))

    # ---------------------------------------------------------------- quantisation
    def quantise(self, name: str, x: float) -> Any:
        if self.fmt == "f64":
            return float(x)
        if self.fmt == "f32":
            return np.float32(x)
        assert self.q is not None
        return round_half_up_sat32(float(x), self._in_frac[name])

    def dequantise(self, name: str, raw: Any) -> float:
        if name == "flags":
            return int(raw)
        if self.fmt != "q":
            return float(raw)
        return float(raw) * self._out_scale[name]

    # ---------------------------------------------------------------- stepping
    def raw_step(self, raw_inputs: dict[str, Any]) -> dict[str, Any]:
        if self.impl == "python":
            dt = {"f64": np.float64, "f32": np.float32, "q": np.int64}[self.fmt]
            ins = {k: np.asarray([raw_inputs[k]], dtype=dt) for k in self.in_names}
            out, self.state = self.ref.step(self.params, self.state, ins)
            return {k: out[k][0] for k in self.out_names}
        for k in self.in_names:
            setattr(self.c_in, k, raw_inputs[k])
        self._step(ctypes.byref(self.c_params), ctypes.byref(self.c_state), ctypes.byref(self.c_in), ctypes.byref(self.c_out))
        return {k: getattr(self.c_out, k) for k in self.out_names}

    def step(self, inputs: dict[str, float]) -> dict[str, float]:
        raw = self.raw_step({k: self.quantise(k, inputs[k]) for k in self.in_names})
        return {k: self.dequantise(k, v) for k, v in raw.items()}

    def save_state(self) -> Any:
        if self.impl == "python":
            return {k: v.copy() for k, v in self.state.items()}
        return bytes(self.c_state)

    def load_state(self, saved: Any) -> None:
        if self.impl == "python":
            self.state = {k: v.copy() for k, v in saved.items()}
        else:
            ctypes.memmove(ctypes.byref(self.c_state), saved, ctypes.sizeof(self.c_state))
