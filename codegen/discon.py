"""DISCON wrapper: the generated FOWT controller as a Bladed-style external controller library.

`generate(ctrl, root)` writes `root/discon/`: the wrapper `<name>_discon.c` (rendered from
`templates/discon.c.jinja` for a FOWT controller), the controller files it compiles
(`<name>.h`, `<name>_{f64,f32,q}.c`, runtime headers) and an example input file
`<name>_discon.in`. `build(ctrl, src, out)` compiles them into `lib<name>_discon.so`.

Default format: f32. avrSWAP carries float32 records, so f32 takes the signals without a
further quantisation step, keeps the full dynamic range of psi_r and the weights (no Q
saturation paths to reason about on a host simulator) and is what a PLC with an FPU runs;
the fixed-point build (`format = q`) is one line in the input file away and is the same C
the SocketCAN ECU runs.

`make discon` builds it (`hosmc discon build`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import safe_path
from .controller import Controller
from .emit_c import banner, template_env
from .generate import write_texts
from .toolchain import SHARED, compile_c

SUBDIR = "discon"
DEFAULT_FORMAT = "f32"
N_INSTANCES = 8
# Host call schedule (see the wrapper's header): DT in [Ts / MAX_CALLS_PER_SAMPLE,
# MAX_CATCHUP Ts]; Ts / DT taken as p/q with q <= SCHED_QMAX within SCHED_RTOL.
MAX_CATCHUP = 100
MAX_CALLS_PER_SAMPLE = 10000
SCHED_QMAX = 100000
SCHED_RTOL = "1e-7"
SWAP_DEFAULT = 500  # records assumed when the host leaves record 129 at 0 (a Bladed array)
INFILE_MAX = 65536  # bytes of the input file read at most
# The wrapper is host code (stdio, strtod): the same strict flags, exporting only DISCON.
HOST_FLAGS = (*SHARED, "-fvisibility=hidden")


def lib_name(ctrl: Controller) -> str:
    return f"lib{ctrl.name}_discon.so"


def _c_double(x: float) -> str:
    """A double literal that round-trips (repr), always with a decimal point or exponent."""
    s = repr(float(x))
    return s if any(c in s for c in ".eE") else s + ".0"


def fault_response(ts: float, fault_after: int) -> dict[str, Any]:
    """The template's numbers of the fault response, from codegen.safe_path (the ECU's too):
    the hold in whole samples, the ramp's step per sample [deg]."""
    n = round(safe_path.HOLD_S / ts)
    return {"fault_after": fault_after, "fault_hold_s": f"{safe_path.HOLD_S:g}", "fault_hold_n": n,
            "fault_rate_dps": f"{safe_path.RATE_DPS:g}", "fault_step_deg": _c_double(safe_path.RATE_DPS * ts)}


def render_wrapper(ctrl: Controller) -> dict[str, str]:
    """File name -> text of the wrapper and its example input file."""
    spec, prog, ql = ctrl.spec, ctrl.program, ctrl.q
    P = prog.name
    if spec.kind == "chain":
        raise ValueError(f"{spec.source}: the DISCON wrapper needs a FOWT controller (a [fowt] or [region3] section)")
    if spec.actuator is not None and spec.actuator.stage != "none":
        raise ValueError(f"{spec.source}: actuator.stage = {spec.actuator.stage!r}: the DISCON's hosts apply the "
                         "pitch command directly (ElastoDyn), so the DISCON needs stage \"none\"")
    w_rd = spec.fowt.rated_rotor_speed if spec.fowt else spec.region3.rated_rotor_speed if spec.region3 else 12.1
    inputs = [(s.name, _c_double(s.min), _c_double(s.max), ql.plan.var_frac[s.name]) for s in ctrl.inputs]
    ctx = {"P": P, "PU": P.upper(), "banner": banner(spec), "Ts": spec.controller.sample_time,
           "Ts_literal": _c_double(spec.controller.sample_time), "n_instances": N_INSTANCES,
           "default_format": DEFAULT_FORMAT, "inputs": inputs, "pitch_cmd_frac": ctrl.output_frac("pitch_cmd"),
           "params": [(v.name, ql.plan.var_frac[v.name]) for v in prog.params],
           "spec_hash": spec.sha256(), "max_catchup": MAX_CATCHUP,
           "max_calls_per_sample": MAX_CALLS_PER_SAMPLE, "sched_qmax": SCHED_QMAX,
           "sched_rtol": SCHED_RTOL, "swap_default": SWAP_DEFAULT, "infile_max": INFILE_MAX,
           **fault_response(spec.controller.sample_time, spec.io.fault_after)}
    c = template_env().get_template("discon.c.jinja").render(**ctx)
    infile = (f"# {P} DISCON input file (accINFILE). key = value; '#' or '!' start a comment.\n"
              f"format = {DEFAULT_FORMAT}            # f32 | f64 | q\n"
              f"sample_time = {spec.controller.sample_time}      # checked against the controller's Ts\n"
              "platform_pitch_rate = auto  # auto | ext | zero (record 1011, OpenFAST EXavrSWAP)\n"
              "speed_signal = rotor        # rotor (record 21) | generator (record 20 / gearbox_ratio)\n"
              "gearbox_ratio = 97\n"
              "gen_torque = 43093.55       # N m: OC3 baseline constant torque above rated\n"
              "# controller parameter overrides, physical units (see the header), e.g.\n"
              f"# w_rd = {w_rd}\n")
    return {f"{P}_discon.c": c, f"{P}_discon.in": infile}


def texts(ctrl: Controller) -> dict[str, str]:
    """Every file of the DISCON folder: the wrapper, its input file and the controller's C."""
    P = ctrl.name
    need = [f"{P}.h", f"{P}_f64.c", f"{P}_f32.c", f"{P}_q.c", "hosmc_rt.h", "hosmc_q.h"]
    out = {k: ctrl.texts[k] for k in need}
    out.update(render_wrapper(ctrl))
    return out


def generate(ctrl: Controller, root: Path) -> list[Path]:
    """Write `root/discon/` (replacing it: files no longer generated go too); returns the paths."""
    return write_texts(texts(ctrl), Path(root) / SUBDIR, replace=True)


def build(ctrl: Controller, src: Path, out: Path, cc: str = "gcc") -> Path:
    """Compile the wrapper and the three controller formats in `src` into `out/lib<name>_discon.so`."""
    srcs = sorted(Path(src).glob("*.c"))
    if not srcs:
        raise FileNotFoundError(f"no C sources in {src} (run make gen)")
    return compile_c(srcs, Path(out) / lib_name(ctrl), include=[src], extra=HOST_FLAGS, cc=cc)
