"""The replay contract: input records (hex raw bits) in, output + state records out.

The Python side runs the bit-true reference; the C side builds the generated controller with
its own replay driver (part of the generated output). Both carry the state from record to
record, so equal outputs over a trajectory prove the C equal to the reference bit for bit.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, TextIO

import numpy as np

from .controller import Controller
from .records import C_TYPE, HEX_DIGITS, NUMPY_TYPE, from_raw, hex_field
from .toolchain import compile_c


class ParseError(ValueError):
    """A malformed input record (the message names the line and the field)."""


class StateRefused(ValueError):
    """A restored state (a ``state`` record) that <p>_check_state_<t> refuses (the message
    names the line and the member)."""


@dataclass(frozen=True)
class StateRecord:
    """``state <fields>``: restore the state, its members in header order as raw bits in hex
    (the state part of an output record); checked before anything runs on it."""

    line: int
    values: dict[str, Any]


def _hex(n: int, name: str, t: str, width: int) -> int:
    if len(t) != width or any(c not in "0123456789abcdefABCDEF" for c in t):
        raise ParseError(f"line {n}: field {name}: expected {width} hex digits, got {t!r}")
    return int(t, 16)


def encode_inputs(ctrl: Controller, fmt: str, rows: np.ndarray) -> str:
    """Input records for an array of raw input values (n x inputs)."""
    T = C_TYPE[fmt]
    return "".join(" ".join(hex_field(x, T) for x in row) + "\n" for row in rows)


def parse_inputs(ctrl: Controller, fmt: str, lines: Iterable[str]) -> list[list[Any]]:
    """The input records (a ``state`` record is a ParseError here: see parse_records)."""
    rows = []
    for r in parse_records(ctrl, fmt, lines):
        if isinstance(r, StateRecord):
            raise ParseError(f"line {r.line}: a state record where only input records are read")
        rows.append(r)
    return rows


def parse_records(ctrl: Controller, fmt: str, lines: Iterable[str]) -> list[list[Any] | StateRecord]:
    """Input records, and ``state`` records (restore a state: its fields as the output records'
    state part)."""
    T = C_TYPE[fmt]
    w = HEX_DIGITS[T]
    names = [v.name for v in ctrl.program.inputs]
    sfields = ctrl.reference(fmt).state_fields()
    rows: list[list[Any] | StateRecord] = []
    for n, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        toks = s.split()
        if toks[0] == "state":
            if len(toks) - 1 != len(sfields):
                raise ParseError(f"line {n}: a state record has {len(sfields)} fields "
                                 f"({', '.join(f for f, _ in sfields)}), got {len(toks) - 1}")
            vals = {}
            for (name, ct), t in zip(sfields, toks[1:]):
                u = _hex(n, name, t, HEX_DIGITS[ct])
                vals[name] = _state_value(u, ct)
            rows.append(StateRecord(n, vals))
            continue
        if len(toks) != len(names):
            raise ParseError(f"line {n}: expected {len(names)} fields ({', '.join(names)}), got {len(toks)}")
        rows.append([from_raw(_hex(n, name, t, w), T) for name, t in zip(names, toks)])
    return rows


def _state_value(u: int, ctype: str) -> Any:
    """A state member's value from its raw bits (the reference's array element)."""
    if ctype == "int64_t":
        return u - (1 << 64) if u >= 1 << 63 else u
    return from_raw(u, ctype)


def check_restored(ctrl: Controller, fmt: str, rec: StateRecord) -> dict[str, np.ndarray]:
    """The state of a ``state`` record as the reference holds it, once check_state accepts it."""
    ref = ctrl.reference(fmt)
    dt = NUMPY_TYPE[fmt]
    st = {k: np.asarray([v], dtype=dt) for k, v in rec.values.items()}
    code = int(ref.check_state(ref.default_params(), st)[0])
    if code != 0:
        raise StateRefused(f"line {rec.line}: restored state refused: {ref.state_name(code)} is not finite or "
                           f"outside its declared range ({ctrl.name}_check_state_{fmt} returned {code})")
    return st


def run_python(ctrl: Controller, fmt: str, rows: list[list[Any] | StateRecord], out: TextIO) -> None:
    """The reference through the replay contract: one output record per input record; a
    ``state`` record restores the state (StateRefused if check_state refuses it)."""
    state = None
    seg: list[list[Any]] = []

    def flush() -> None:
        nonlocal state, seg
        if seg:
            recs, state = _run_lane(ctrl, fmt, seg, state)
            for rec in recs:
                out.write(rec + "\n")
        seg = []

    for r in rows:
        if isinstance(r, StateRecord):
            flush()
            state = check_restored(ctrl, fmt, r)
        else:
            seg.append(r)
    flush()


def _run_lane(ctrl: Controller, fmt: str, rows: list[list[Any]], state: dict[str, np.ndarray] | None
              ) -> tuple[list[str], dict[str, np.ndarray]]:
    recs, states = run_python_lanes(ctrl, fmt, [rows], state, return_state=True)
    return recs[0], states


def run_python_lanes(ctrl: Controller, fmt: str, trajectories: list[list[list[Any]]],
                     start: dict[str, np.ndarray] | None = None, return_state: bool = False) -> Any:
    """Independent trajectories of equal length stepped side by side (the reference is
    vectorised over lanes; each lane carries its own state, from init or ``start``): the output
    records of each (and the final state with ``return_state``)."""
    ref = ctrl.reference(fmt)
    params = ref.default_params()
    n = len(trajectories)
    if len({len(t) for t in trajectories}) > 1:
        raise ValueError("run_python_lanes: trajectories of different lengths")
    state = ref.init_state(n) if start is None else start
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
    return (records, state) if return_state else records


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
