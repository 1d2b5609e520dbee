"""Many input sequences through the generated C step in one native call (tests/property/batch.c).

`BatchStep(ctrl, fmt, build_dir)` writes the controller's generated files (the front door's
texts, the same as generated_c/) into `build_dir`, compiles them with batch.c into a shared
library with the project's flags (codegen.toolchain) and calls it through ctypes on numpy
structured arrays whose layout is the C structs' (checked against the C's sizeof).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from codegen.controller import Controller
from codegen.toolchain import SHARED, compile_c

HERE = Path(__file__).resolve().parent
NP = {"double": np.float64, "float": np.float32, "int32_t": np.int32, "int64_t": np.int64, "uint32_t": np.uint32}


def dtype(members: list) -> np.dtype:  # type: ignore[type-arg]
    """A numpy struct with the C struct's layout (natural alignment, as the C compiler lays it out)."""
    return np.dtype([(m.name, NP[m.ctype]) for m in members], align=True)


class BatchStep:
    def __init__(self, ctrl: Controller, fmt: str, build_dir: Path) -> None:
        self.ctrl, self.fmt = ctrl, fmt
        em = ctrl.emitter(fmt)
        self.in_dtype, self.out_dtype, self.st_dtype = (dtype(em.input_members()), dtype(em.output_members()),
                                                        dtype(em.state_members()))
        d = build_dir / f"{ctrl.name}_{fmt}"
        d.mkdir(parents=True, exist_ok=True)
        for k, v in ctrl.texts_for([fmt]).items():
            (d / k).write_text(v)
        lib = compile_c([HERE / "batch.c", d / f"{ctrl.name}_{fmt}.c"], d / f"libprop_{fmt}.so", include=[d],
                        extra=[*SHARED, f"-DPROP_P={ctrl.name}", f"-DPROP_FMT={fmt}",
                               f'-DPROP_HEADER="{ctrl.name}.h"'])
        self._lib = ctypes.CDLL(str(lib))
        self._lib.prop_sizeof.restype = ctypes.c_size_t
        self._lib.prop_sizeof.argtypes = [ctypes.c_int]
        for which, dt in enumerate((self.in_dtype, self.out_dtype, self.st_dtype)):
            if self._lib.prop_sizeof(which) != dt.itemsize:
                raise RuntimeError(f"{ctrl.name} {fmt}: struct {which} is {self._lib.prop_sizeof(which)} bytes in C, "
                                   f"{dt.itemsize} in numpy")
        self._lib.prop_run.restype = ctypes.c_int
        self._lib.prop_run.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]

    def run(self, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """inputs: (n_seq, n_steps) of the input dtype; the outputs and the state after every step."""
        inputs = np.ascontiguousarray(inputs, dtype=self.in_dtype)
        out = np.empty(inputs.shape, self.out_dtype)
        st = np.empty(inputs.shape, self.st_dtype)
        rc = self._lib.prop_run(inputs.shape[0], inputs.shape[1], inputs.ctypes.data, out.ctypes.data, st.ctypes.data)
        if rc != 0:
            raise RuntimeError(f"{self.ctrl.name}_init_{self.fmt} returned {rc}")
        return out, st
