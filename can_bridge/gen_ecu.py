"""Render the ECU program bound to the generated FOWT controller into ``generated_c/ecu/``.

``generate(root)`` writes ``root/ecu/``:

* ``ecu_main.c``, ``ecu_ctrl.h``: the hand-written SocketCAN main loop and its controller
  interface, copied from ``can_bridge/ecu_template/`` (edit them there);
* ``ecu_ctrl_fowt_<fmt>.c`` for f64, f32 and q: the binding that calls
  ``fowt_hosmc_step_<fmt>``, rendered from ``ecu_template/ecu_ctrl_fowt.c.jinja`` with the input
  map, the Q formats and the state's weights taken from the spec's op list
  (``codegen.lower.program``), so nothing is typed in twice.

The generator refuses a spec whose Q input formats differ from the DBC scales: the contract is
that the raw CAN integers are exactly what the fixed-point controller consumes.

:func:`can_bridge.gen_codec.generate` calls this, so ``make gen`` (``codegen.make_gen``) picks
it up without edits. Build one ECU with the codec (``generated_c/can``) and the controller
(``generated_c/fowt_r3``)::

    gcc -std=c99 ... -Igenerated_c/can -Igenerated_c/fowt_r3 -Igenerated_c/ecu \\
        generated_c/ecu/ecu_main.c generated_c/ecu/ecu_ctrl_fowt_q.c \\
        generated_c/fowt_r3/fowt_hosmc_q.c generated_c/can/fowt_can.c \\
        generated_c/can/fowt_can_e2e.c -lm
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2

from can_bridge import codec

SUBDIR = "ecu"
FORMATS = ("f64", "f32", "q")
SPEC_NAME = "fowt_r3.toml"
COPIED = ("ecu_main.c", "ecu_ctrl.h")
TEMPLATE = "ecu_ctrl_fowt.c.jinja"
CMD_MIN_DEG, CMD_MAX_DEG = -5, 95  # the DBC range of PITCH_CMD.PITCH_CMD


@dataclass(frozen=True)
class InputMap:
    """One controller input and where it comes from on the bus."""

    name: str  #: controller input name (spec)
    field: str  #: member of sensors_t (ecu_ctrl.h) holding the raw integer
    message: str  #: DBC message
    signal: str  #: DBC signal


INPUTS = (
    InputMap("rotor_speed", "rotor_speed_q16", codec.SENSORS_A, "ROTOR_SPEED"),
    InputMap("platform_pitch_rate", "platform_pitch_rate_q14", codec.SENSORS_A,
             "PLATFORM_PITCH_RATE"),
    InputMap("blade_pitch", "blade_pitch_q12", codec.SENSORS_B, "BLADE_PITCH"),
)


class GenEcuError(RuntimeError):
    """The spec and the DBC do not fit together."""


@dataclass(frozen=True)
class ControllerLayout:
    """What the binding needs to know about the generated controller."""

    prefix: str
    spec_name: str
    spec_sha: str
    input_names: tuple[str, ...]
    input_frac: dict[str, int]  #: Q fraction bits of each input
    pitch_cmd_frac: int  #: Q fraction bits of the pitch_cmd output
    weights: tuple[str, ...]  #: state members w1..wN
    weight_frac: int  #: Q fraction bits of the (wide) weight states


@cache
def layout(spec_name: str = SPEC_NAME) -> ControllerLayout:
    """The controller layout from the spec's op list (cached; about 0.4 s the first time)."""
    from codegen.formats import q_layout
    from codegen.lower import program
    from codegen.spec import load, shipped_spec

    spec = load(shipped_spec(spec_name))
    prog = program(spec)
    q = q_layout(prog)
    outs = {v.name: i for v, i in prog.outputs}
    weights = tuple(v.name for v in prog.states
                    if v.name.startswith("w") and v.name[1:].isdigit())
    wfrac = {q.plan.var_frac[w] for w in weights}
    if not weights or len(wfrac) != 1:
        raise GenEcuError(f"{spec_name}: expected weights w1..wN sharing one Q format")
    return ControllerLayout(
        prefix=prog.name, spec_name=spec_name,
        spec_sha=spec.sha256(),  # the hash in the controller's own banner
        input_names=tuple(v.name for v in prog.inputs),
        input_frac={v.name: q.plan.var_frac[v.name] for v in prog.inputs},
        pitch_cmd_frac=q.plan.op_frac[outs["pitch_cmd"]],
        weights=weights, weight_frac=wfrac.pop(),
    )


def _check(lay: ControllerLayout) -> None:
    mapped = {i.name for i in INPUTS}
    if set(lay.input_names) != mapped:
        raise GenEcuError(f"{lay.spec_name}: inputs {lay.input_names} are not the mapped "
                          f"{sorted(mapped)}")
    for i in INPUTS:
        k = codec.scale_bits(i.message, i.signal)
        if lay.input_frac[i.name] != k:
            raise GenEcuError(
                f"{lay.spec_name}: input {i.name} is Q.{lay.input_frac[i.name]} but the DBC's "
                f"{i.message}.{i.signal} is 2^-{k}: the raw CAN integer must be the Q input")
    if lay.pitch_cmd_frac < 17 or lay.pitch_cmd_frac > 30:
        raise GenEcuError(f"{lay.spec_name}: pitch_cmd Q.{lay.pitch_cmd_frac}: the binding "
                          "needs 17..30 fraction bits (right shift to Q.16)")


def _template_dir() -> Path:
    return Path(str(resources.files("can_bridge"))) / "ecu_template"


def _env() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(_template_dir())),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
        keep_trailing_newline=True, autoescape=False,
    )


def binding_name(fmt: str) -> str:
    """File name of the binding for ``fmt``."""
    return f"ecu_ctrl_fowt_{fmt}.c"


def _context(fmt: str, lay: ControllerLayout) -> dict[str, Any]:
    dbc = resources.files("can_bridge").joinpath(codec.DBC_NAME).read_bytes()
    suffix = "f" if fmt == "f32" else ""
    f = lay.pitch_cmd_frac
    return {
        "file": binding_name(fmt), "fmt": fmt, "prefix": lay.prefix,
        "ctype": "float" if fmt == "f32" else "double",
        "dbc_name": codec.DBC_NAME, "dbc_sha": hashlib.sha256(dbc).hexdigest()[:16],
        "spec_name": lay.spec_name, "spec_sha": lay.spec_sha,
        "inputs": [{"name": i.name, "field": i.field, "message": i.message, "signal": i.signal,
                    "frac": lay.input_frac[i.name],
                    "scale_literal": f"0x1p-{lay.input_frac[i.name]}{suffix}"}
                   for i in INPUTS],
        "out_frac": f,
        "cmd_min_raw": f"({CMD_MIN_DEG} * ((int32_t)1 << {f}))",
        "cmd_max_raw": f"({CMD_MAX_DEG} * ((int32_t)1 << {f}))",
        "cmd_min_literal": f"{CMD_MIN_DEG:.1f}{suffix}",
        "cmd_max_literal": f"{CMD_MAX_DEG:.1f}{suffix}",
        "weights": list(lay.weights), "w_frac": lay.weight_frac,
    }


def render(spec_name: str = SPEC_NAME) -> dict[str, str]:
    """All files of ``ecu/``, name -> text."""
    lay = layout(spec_name)
    _check(lay)
    out = {name: (_template_dir() / name).read_text(encoding="utf-8") for name in COPIED}
    tmpl = _env().get_template(TEMPLATE)
    for fmt in FORMATS:
        out[binding_name(fmt)] = tmpl.render(_context(fmt, lay))
    return out


def generate(root: Path) -> list[Path]:
    """Write ``root/ecu/``; returns the paths. Files no longer rendered are removed."""
    target = Path(root) / SUBDIR
    target.mkdir(parents=True, exist_ok=True)
    files = render()
    for stale in target.iterdir():
        if stale.is_file() and stale.name not in files:
            stale.unlink()
    written = []
    for name, text in files.items():
        path = target / name
        # Only touch files whose content changes, so make's timestamps stay meaningful.
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        written.append(path)
    return written
