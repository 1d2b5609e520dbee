"""The front door: one controller, built once per process from its spec.

:func:`load_controller` reads and validates a spec file, lowers it to the op list and plans
its fixed-point layout, once per process and spec content; everything downstream (the C
files, replay, the DISCON and ECU generators, the simulator's generated-C controller, SIL,
the main job) takes the :class:`Controller` it returns. Nobody else calls the lowering.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from .emit_c import FormatEmitter, render
from .formats import QLayout, q_layout
from .fowt import fowt_program
from .ir import Program, check_raw_inputs, prune
from .chain import chain_program
from .rbf import factorise_gaussians
from .records import FORMATS, fields
from .reference import Reference
from .region3 import region3_program
from .spec import IoSignal, Spec, load, shipped_spec

#: how often each spec (by source name) was parsed and lowered in this process (tests count)
BUILDS: Counter[str] = Counter()
_BY_SPEC: dict[tuple[str, str], "Controller"] = {}
_BY_FILE: dict[tuple[str, str], "Controller"] = {}


@dataclass(frozen=True, eq=False)
class Controller:
    """A spec with its op list and fixed-point layout, and every text generated from them."""

    spec: Spec
    program: Program
    q: QLayout  #: the fixed-point layout (its range analysis holds for every format)
    _cache: dict[Any, Any] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        """The C prefix."""
        return self.program.name

    @property
    def sample_time(self) -> float:
        return self.spec.controller.sample_time

    @property
    def sha256(self) -> str:
        return self.spec.sha256()

    @property
    def inputs(self) -> tuple[IoSignal, ...]:
        """The I/O contract's inputs, in record order."""
        return self.spec.io.inputs

    def program_for(self, fmt: str) -> Program:
        """The op list a format executes: `program` for q; for the floats the same after the
        float-only passes (codegen.rbf: factorised Gaussians). Same inputs, parameters,
        states, outputs and flags; the emitter prints it and the reference executes it."""
        if fmt == "q":
            return self.program
        return self._memo("float_program", lambda: factorise_gaussians(self.program))

    def emitter(self, fmt: str) -> FormatEmitter:
        return self._memo(("emitter", fmt), lambda: FormatEmitter(self.program_for(fmt), fmt, self.q))

    def reference(self, fmt: str) -> Reference:
        """The bit-true Python reference (stateless: it steps a state dict it is given)."""
        return self._memo(("reference", fmt), lambda: Reference(self.program_for(fmt), fmt, self.q))

    def fields(self, fmt: str) -> list[dict[str, Any]]:
        """The replay records' fields (inputs, outputs, state), as `--describe` prints them."""
        return self._memo(("fields", fmt), lambda: fields(self.program_for(fmt), fmt, self.q))

    def output_frac(self, name: str) -> int:
        """Q fraction bits of an output in the q build."""
        return self.q.plan.op_frac[dict((v.name, i) for v, i in self.program.outputs)[name]]

    @cached_property
    def texts(self) -> dict[str, str]:
        """File name -> text of the controller's generated files (every format, the runtime
        headers, the spec as JSON): what `make gen` writes into its folder."""
        out = render(self.spec, self.program, list(FORMATS), {f: self.emitter(f) for f in FORMATS})
        doc = {"spec": self.spec.canonical(), "sha256": self.sha256,
               "fields": {f: self.fields(f) for f in FORMATS}}
        out[f"{self.name}_spec.json"] = json.dumps(doc, indent=2, sort_keys=True) + "\n"
        return out

    def texts_for(self, formats: list[str]) -> dict[str, str]:
        """The files a build of only `formats` needs (header, sources, replay drivers, runtime)."""
        keep = {f"{self.name}.h", "hosmc_rt.h", *(["hosmc_q.h"] if "q" in formats else [])}
        keep |= {f"{self.name}_{f}.c" for f in formats} | {f"{self.name}_replay_{f}.c" for f in formats}
        return {k: v for k, v in self.texts.items() if k in keep}

    def _memo(self, key: Any, make: Any) -> Any:
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]


def build(spec: Spec) -> Controller:
    """The controller of an already-validated spec (once per process and spec content)."""
    key = (spec.source, spec.sha256())
    if key not in _BY_SPEC:
        BUILDS[spec.source] += 1
        prog = prune({"fowt": fowt_program, "region3": region3_program, "chain": chain_program}[spec.kind](spec))
        check_raw_inputs(prog)
        _BY_SPEC[key] = Controller(spec, prog, q_layout(prog))
    return _BY_SPEC[key]


def load_controller(path: str | Path) -> Controller:
    """Read, validate, derive, lower and plan a spec file: once per process and file content.
    A bad spec raises :class:`codegen.spec.SpecError` (one line naming the key and the rule)."""
    p = Path(path)
    try:
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
    except OSError:
        digest = ""  # let load() report the problem in its own words
    key = (str(p.resolve()), digest)
    if key not in _BY_FILE:
        _BY_FILE[key] = build(load(p))
    return _BY_FILE[key]


def shipped(name: str) -> Controller:
    """A spec shipped in codegen/specs/, e.g. "fowt_r3.toml"."""
    return load_controller(shipped_spec(name))


#: the shipped FOWT controller: what the DISCON, the ECU, SIL and the main job use by default
DEFAULT_FOWT_SPEC = "fowt_r2_implicit.toml"
