"""Render the ECU program bound to the generated FOWT controller into ``generated_c/ecu/``.

``generate(ctrl, root)`` writes ``root/ecu/``:

* ``ecu_core.h``, ``ecu_core.c``: the hand-written ECU logic (frames in, frames out through a
  callback, time handed in as integer ms; the twin of :class:`can_bridge.ecu.EcuNode`) and
  ``ecu_main.c``, the SocketCAN main loop around it, copied from ``can_bridge/ecu_template/``
  (edit them there);
* ``ecu_ctrl.h``: its controller interface, rendered with the bus contract (PITCH_CMD's
  scale, range and safe start value, the sensor scales: all from the DBC) and the ECU's
  default options (:class:`can_bridge.ecu.WatchdogConfig`, the period from the controller's
  sample time);
* ``ecu_ctrl_fowt_<fmt>.c`` for f64, f32 and q: the binding that calls ``<p>_step_<fmt>``,
  rendered from ``ecu_template/ecu_ctrl_fowt.c.jinja`` with the input map of the spec's I/O
  contract checked against the DBC (:func:`can_bridge.signals.bus_map`): the raw CAN integers
  are exactly what the fixed-point controller consumes.

Build one ECU with the codec (``generated_c/can``) and the controller (``generated_c/fowt_r2_implicit``)::

    gcc -std=c99 ... -Igenerated_c/can -Igenerated_c/fowt_r2_implicit -Igenerated_c/ecu \\
        generated_c/ecu/ecu_main.c generated_c/ecu/ecu_core.c generated_c/ecu/ecu_ctrl_fowt_q.c \\
        generated_c/fowt_r2_implicit/fowt_hosmc_q.c generated_c/can/fowt_can.c \\
        generated_c/can/fowt_can_e2e.c
"""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2

from can_bridge import codec
from can_bridge.ecu import HEARTBEAT_MS, ControllerLayout, GenEcuError, WatchdogConfig, layout
from can_bridge.signals import BusMap, bus_map
from codegen.controller import Controller
from codegen.rounding import round_half_up

SUBDIR = "ecu"
FORMATS = ("f64", "f32", "q")
COPIED = ("ecu_core.h", "ecu_core.c", "ecu_main.c")
HEADER = "ecu_ctrl.h.jinja"
BINDING = "ecu_ctrl_fowt.c.jinja"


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


def _dbc_sha() -> str:
    return hashlib.sha256(resources.files("can_bridge").joinpath(codec.DBC_NAME).read_bytes()).hexdigest()[:16]


def _deg(raw: int, frac: int) -> str:
    return f"{raw / (1 << frac):g}"


def header_context(ctrl: Controller) -> dict[str, Any]:
    """ecu_ctrl.h: the bus contract from the DBC and the ECU's defaults."""
    cmd = codec.command_format()
    sensors = []
    for field, msg, sig in codec.SENSOR_SIGNALS:
        s = codec.message(msg).get_signal_by_name(sig)
        k = codec.scale_bits(msg, sig)
        sensors.append({"field": field, "message": msg, "signal": sig, "frac": k, "scale": f"0x1p-{k}f",
                        "raw_field": f"{sig.lower()}_raw", "ctype": "int32_t" if s.is_signed else "uint32_t",
                        "unit": s.unit, "lo": f"{s.minimum:g}", "hi": f"{s.maximum:g}"})
    wd = WatchdogConfig.for_sample_time(ctrl.sample_time)
    return {"dbc_name": codec.DBC_NAME, "dbc_sha": _dbc_sha(), "cmd": cmd, "sensors": sensors, "wd": wd,
            "heartbeat_ms": HEARTBEAT_MS, "prefix": ctrl.name, "in_fault_bit": ctrl.program.flag_bit("IN_FAULT"),
            "cmd_min_deg": _deg(cmd.min_raw, cmd.frac), "cmd_max_deg": _deg(cmd.max_raw, cmd.frac),
            "cmd_safe_deg": _deg(cmd.safe_raw, cmd.frac)}


def binding_context(fmt: str, bm: BusMap, lay: ControllerLayout) -> dict[str, Any]:
    suffix = "f" if fmt == "f32" else ""
    cmd = bm.command
    f = lay.pitch_cmd_frac
    lo, hi = cmd.to_deg(cmd.min_raw), cmd.to_deg(cmd.max_raw)
    return {
        "file": binding_name(fmt), "fmt": fmt, "prefix": lay.prefix,
        "ctype": "float" if fmt == "f32" else "double",
        "dbc_name": codec.DBC_NAME, "dbc_sha": _dbc_sha(),
        "spec_name": lay.spec_name, "spec_sha": lay.spec_sha,
        "inputs": [{"name": i.name, "field": i.raw_field, "message": i.message, "signal": i.signal,
                    "frac": i.frac, "scale_literal": f"0x1p-{i.frac}{suffix}"} for i in bm.inputs],
        "out_frac": f, "cmd_frac": cmd.frac, "cmd_one": f"{float(1 << cmd.frac)!r}",
        "cmd_min_deg": f"{lo:g}", "cmd_max_deg": f"{hi:g}",
        # the DBC range in the output's own Q format (exact: the range is a multiple of 2^-frac)
        "cmd_min_raw": str(round_half_up(lo, f)), "cmd_max_raw": str(round_half_up(hi, f)),
        "cmd_min_literal": f"{lo:.1f}{suffix}", "cmd_max_literal": f"{hi:.1f}{suffix}",
        "weights": list(lay.weights), "w_frac": lay.weight_frac,
    }


def render(ctrl: Controller) -> dict[str, str]:
    """All files of ``ecu/``, name -> text."""
    try:
        bm = bus_map(ctrl)
    except ValueError as exc:
        raise GenEcuError(str(exc)) from None
    lay = layout(ctrl)
    env = _env()
    out = {name: (_template_dir() / name).read_text(encoding="utf-8") for name in COPIED}
    out["ecu_ctrl.h"] = env.get_template(HEADER).render(header_context(ctrl))
    tmpl = env.get_template(BINDING)
    for fmt in FORMATS:
        out[binding_name(fmt)] = tmpl.render(binding_context(fmt, bm, lay))
    return out


def generate(ctrl: Controller, root: Path) -> list[Path]:
    """Write ``root/ecu/``; returns the paths. Files no longer rendered are removed."""
    target = Path(root) / SUBDIR
    target.mkdir(parents=True, exist_ok=True)
    files = render(ctrl)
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
