"""The replay contract: input records (hex raw bits) in, output + state records out.

The Python side runs the bit-true reference; the C side builds the generated controller with
its own replay driver (part of the generated output). Both carry the state from record to
record, so equal outputs over a trajectory prove the C equal to the reference bit for bit.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any, Iterable, TextIO

import numpy as np

from .controller import Controller
from .records import C_TYPE, HEX_DIGITS, NUMPY_TYPE, from_raw, hex_field
from .toolchain import compile_c


class ParseError(ValueError):
    """A malformed input record (the message names the line and the field)."""


def encode_inputs(ctrl: Controller, fmt: str, rows: np.ndarray) -> str:
    """Input records for an array of raw input values (n x inputs)."""
    T = C_TYPE[fmt]
    return "".join(" ".join(hex_field(x, T) for x in row) + "\n" for row in rows)


def parse_inputs(ctrl: Controller, fmt: str, lines: Iterable[str]) -> list[list[Any]]:
    T = C_TYPE[fmt]
    w = HEX_DIGITS[T]
    names = [v.name for v in ctrl.program.inputs]
    rows = []
    for n, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        toks = s.split()
        if len(toks) != len(names):
            raise ParseError(f"line {n}: expected {len(names)} fields ({', '.join(names)}), got {len(toks)}")
        row = []
        for name, t in zip(names, toks):
            if len(t) != w or any(c not in "0123456789abcdefABCDEF" for c in t):
                raise ParseError(f"line {n}: field {name}: expected {w} hex digits, got {t!r}")
            row.append(from_raw(int(t, 16), T))
        rows.append(row)
    return rows


def run_python(ctrl: Controller, fmt: str, rows: list[list[Any]], out: TextIO) -> None:
    """The reference through the replay contract: one output record per input record."""
    for rec in run_python_lanes(ctrl, fmt, [rows])[0]:
        out.write(rec + "\n")


def run_python_lanes(ctrl: Controller, fmt: str, trajectories: list[list[list[Any]]]) -> list[list[str]]:
    """Independent trajectories of equal length stepped side by side (the reference is
    vectorised over lanes; each lane carries its own state): the output records of each."""
    ref = ctrl.reference(fmt)
    params = ref.default_params()
    n = len(trajectories)
    if len({len(t) for t in trajectories}) > 1:
        raise ValueError("run_python_lanes: trajectories of different lengths")
    state = ref.init_state(n)
    fl = ctrl.fields(fmt)
    outs = [f for f in fl if f["role"] == "output"]
    sts = [f for f in fl if f["role"] == "state"]
    dt = NUMPY_TYPE[fmt]
    records: list[list[str]] = [[] for _ in range(n)]
    for k in range(len(trajectories[0]) if n else 0):
        inputs = {v.name: np.asarray([t[k][i] for t in trajectories], dtype=dt)
                  for i, v in enumerate(ctrl.program.inputs)}
        o, state = ref.step(params, state, inputs)
        cols = [[hex_field(x, f["ctype"]) for x in o[f["name"]]] for f in outs]
        cols += [[hex_field(x, f["ctype"]) for x in state[f["name"]]] for f in sts]
        for lane in range(n):
            records[lane].append(" ".join(c[lane] for c in cols))
    return records


def build_c(gen_dir: Path, ctrl: Controller, fmt: str, out_dir: Path, cc: str = "gcc",
            extra: list[str] | None = None) -> Path:
    """Compile the generated controller in `gen_dir` and its replay driver, warnings as errors."""
    P = ctrl.name
    return compile_c([gen_dir / f"{P}_{fmt}.c", gen_dir / f"{P}_replay_{fmt}.c"],
                     out_dir / f"{P}_replay_{fmt}", include=[gen_dir], extra=extra or [], cc=cc)


def run_c(exe: Path, records: str) -> list[str]:
    """Feed input records to a compiled replay driver; its output records."""
    res = subprocess.run([str(exe)], input=records, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(res.stderr.strip().splitlines()[-1] if res.stderr.strip() else f"replay exited {res.returncode}")
    return res.stdout.splitlines()
