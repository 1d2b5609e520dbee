"""`make bench`: x86-64 instructions per step of the generated C against CasADi's C, same run.

Run: ``.venv/bin/python -m bench.run [--steps 2000] [--no-sim] [--out out/bench]``; a quick loop
on the chain controller only: ``--quick f64,f32`` (with the CasADi peer, no FOWT, sizes or sim).

* Ours: for each format (f64, f32, q) of the chain controller ``generated_c/chain_r3_stable/``
  and of the FOWT controller ``generated_c/fowt_r3/``, a driver steps the controller over a
  fixed input trajectory; ``valgrind --tool=callgrind --toggle-collect=<step function>``
  counts the instructions (Ir) spent inside the step function and everything it calls;
  divided by the number of steps.
* Peer: the same chain law (r = 3, m = 5; u0, h_j, uNN, u and the weight update
  w += Ts eta psi_r h) from the same SymPy derivation (codegen.derive) through CasADi's
  ``Function.generate``, stepped over the same sigma trajectory with its weights fed back;
  counted the same way (inclusive of its libm calls: pow, exp, ...). The peer is built with
  CasADi's common-subexpression elimination (``cse``); the graph without it is also shown.
* Everything is compiled with the same flags: ``gcc -O2 -std=c99 -ffp-contract=off``.
* Prints the table with ratios and ``.text`` sizes (x86-64 objects; Cortex-M4F too when
  arm-none-eabi-gcc is installed, see bench.arm_sizes), writes ``bench.md`` and
  ``bench.json`` into the output folder, then runs bench.sim_speed (simulator real-time factor).

Goals (issue 3): f64 <= 0.5x CasADi's instructions; f32 and q <= 300 instructions per step.
Inputs: sigma in [-2, 2] (the RBF support, where a closed loop spends its time) for the chain;
rotor speed 12.1 +- 1.5 rpm, platform pitch rate +- 1.5 deg/s, pitch 15 deg for the FOWT.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off"]
FORMATS = ("f64", "f32", "q")
CHAIN = ("chain_r3_stable", "chain_r3_stable", "chain_r3_stable.toml")
FOWT = ("fowt_r3", "fowt_paper", "fowt_r3.toml")
CASADI_NAME = "hosmc_casadi"
GOAL_F64_RATIO = 0.5
GOAL_INSTR = 300


class BenchError(RuntimeError):
    """A tool is missing or a build/run failed (one-line message)."""


def _run(cmd: list[str], cwd: Path | None = None) -> str:
    r = subprocess.run(cmd, check=False, capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        raise BenchError(f"{' '.join(cmd)} failed: {r.stderr.strip().splitlines()[-1:] or ''}")
    return r.stdout


def _text_size(obj: Path) -> int:
    """.text of an object (GNU size, Berkeley format: text includes .rodata)."""
    return int(_run(["size", str(obj)]).splitlines()[1].split()[0])


def callgrind_ir(exe: Path, fn: str, work: Path) -> int:
    """Instructions executed inside fn (and its callees) over the whole run."""
    out = work / f"callgrind.{exe.parent.name}.out"
    _run(["valgrind", "--tool=callgrind", f"--toggle-collect={fn}", f"--callgrind-out-file={out}",
          str(exe)])
    m = re.search(r"^(?:summary|totals):\s*(\d+)", out.read_text(), re.MULTILINE)
    if not m:
        raise BenchError(f"no totals in {out}")
    return int(m.group(1))


# ---------------------------------------------------------------------------- inputs

def chain_inputs(n: int) -> np.ndarray:
    """(n, 3) sigma trajectory: a slow Lissajous curve plus noise, inside [-2, 2]."""
    rng = np.random.default_rng(7)
    t = np.arange(n) * 0.01
    base = np.stack([1.5 * np.sin(0.9 * t), 1.5 * np.sin(1.3 * t + 1.0), 1.5 * np.sin(1.7 * t + 2.0)], axis=1)
    return np.clip(base + 0.3 * rng.standard_normal((n, 3)), -2.0, 2.0)


def fowt_inputs(n: int) -> np.ndarray:
    rng = np.random.default_rng(8)
    t = np.arange(n) * 0.01
    return np.stack([12.1 + 1.0 * np.sin(0.5 * t) + 0.2 * rng.standard_normal(n),
                     1.5 * np.sin(0.2 * t), 15.0 + 0.5 * np.sin(0.1 * t)], axis=1)


def _fields(folder: str, P: str) -> dict[str, Any]:
    return json.loads((ROOT / "generated_c" / folder / f"{P}_spec.json").read_text())["fields"]


def _literal(x: float, fmt: str, frac: int | None) -> str:
    if fmt == "f64":
        return float(x).hex()
    if fmt == "f32":
        return float(np.float32(x)).hex() + "f"
    assert frac is not None
    return str(int(np.floor(x * 2.0**frac + 0.5)))


# ---------------------------------------------------------------------------- ours

DRIVER = """#include "{P}.h"
static const {T} inputs[{n}][{k}] = {{
{rows}
}};
volatile double sink;
int main(void)
{{
    {P}_state_{fmt}_t s;
    {P}_input_{fmt}_t in;
    {P}_output_{fmt}_t out;
    int i;
    if ({P}_init_{fmt}(&{P}_default_params_{fmt}, &s) != 0) {{
        return 1;
    }}
    for (i = 0; i < {n}; i++) {{
{assign}
        {P}_step_{fmt}(&{P}_default_params_{fmt}, &s, &in, &out);
        sink = (double)out.{first_out};
    }}
    return 0;
}}
"""


def build_ours(folder: str, P: str, fmt: str, data: np.ndarray, work: Path) -> tuple[Path, Path]:
    """Driver executable and the controller object for one controller and format."""
    src = ROOT / "generated_c" / folder
    f = _fields(folder, P)[fmt]
    ins = [x for x in f if x["role"] == "input"]
    outs = [x for x in f if x["role"] == "output"]
    T = {"f64": "double", "f32": "float", "q": "int32_t"}[fmt]
    rows = ",\n".join("    {" + ", ".join(_literal(v, fmt, x.get("frac_bits")) for v, x in zip(row, ins)) + "}"
                      for row in data)
    assign = "\n".join(f"        in.{x['name']} = inputs[i][{j}];" for j, x in enumerate(ins))
    d = work / f"{folder}_{fmt}"
    d.mkdir(parents=True, exist_ok=True)
    drv = d / "driver.c"
    drv.write_text(DRIVER.format(P=P, T=T, n=len(data), k=len(ins), rows=rows, fmt=fmt, assign=assign,
                                 first_out=outs[0]["name"]))
    obj = d / f"{P}_{fmt}.o"
    _run(["gcc", *CFLAGS, "-I", str(src), "-c", str(src / f"{P}_{fmt}.c"), "-o", str(obj)])
    exe = d / "bench"
    _run(["gcc", *CFLAGS, "-I", str(src), str(drv), str(obj), "-o", str(exe)])
    return exe, obj


# ---------------------------------------------------------------------------- CasADi peer

def casadi_law(spec_name: str = CHAIN[2], cse: bool = True) -> Any:
    """CasADi Function of x = (sigma1..3, w1..5) -> u0, h1..5, unn, u, w_next1..5."""
    import sympy as sp

    from codegen.casadi_bridge import casadi_function
    from codegen.derive import adaptive_law, derive, substitute_gains
    from codegen.spec import load, shipped_spec

    spec = load(shipped_spec(spec_name))
    c, rb = spec.controller, spec.rbfnn
    d = derive(c.order)
    law = adaptive_law(d, rb.centers, rb.widths, c.dv_form)
    g = list(c.gains)
    step = sp.Float(rb.eta * c.sample_time, 17)
    psi = substitute_gains(d, d.psi_r if c.dv_form == "psi" else d.dV0_dsigma_r, g)
    outs: dict[str, sp.Expr] = {"u0": substitute_gains(d, d.u0, g)}
    for j, h in enumerate(law.h, 1):
        outs[f"h{j}"] = h
    outs["unn"] = law.u_nn
    outs["u"] = substitute_gains(d, law.u, g)
    for j, (w, h) in enumerate(zip(law.w, law.h), 1):
        outs[f"w{j}_next"] = w + step * psi * h
    f = casadi_function(CASADI_NAME, [*d.sigma, *law.w], outs)
    # casadi_function translates each output on its own; CasADi's common-subexpression
    # elimination shares h_j and psi_r between outputs again, as a hand-built SX graph would
    import casadi as ca
    if not cse:
        return f, len(law.w)
    x = f.sx_in()
    return ca.Function(CASADI_NAME, x, f.call(x), f.name_in(), f.name_out(), {"cse": True}), len(law.w)


CASADI_DRIVER = """#include "{name}.h"
static const double inputs[{n}][3] = {{
{rows}
}};
volatile double sink;
int main(void)
{{
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    static const casadi_real *arg[64];
    static casadi_real *res[64];
    static casadi_int iw[256];
    static casadi_real w[4096];
    static casadi_real out[{n_out}];
    casadi_real x[{n_x}] = {{0}};
    int i, j;
    {name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    if (sz_arg > 64 || sz_res > 64 || sz_iw > 256 || sz_w > 4096) {{
        return 2;
    }}
    for (j = 0; j < {n_out}; j++) {{
        res[j] = &out[j];
    }}
    arg[0] = x;
    for (i = 0; i < {n}; i++) {{
        x[0] = inputs[i][0];
        x[1] = inputs[i][1];
        x[2] = inputs[i][2];
        {name}(arg, res, iw, w, 0);
        for (j = 0; j < {m}; j++) {{
            x[3 + j] = out[{n_out} - {m} + j];
        }}
        sink = out[{u_index}];
    }}
    return 0;
}}
"""


def build_casadi(data: np.ndarray, work: Path, cse: bool = True) -> tuple[Path, Path]:
    f, m = casadi_law(cse=cse)
    d = work / ("casadi" if cse else "casadi_nocse")
    d.mkdir(parents=True, exist_ok=True)
    import casadi as ca
    cg = ca.CodeGenerator(f"{CASADI_NAME}.c", {"with_header": True})
    cg.add(f)
    cg.generate(f"{d}/")  # the prefix is the folder: nothing written into the cwd
    names = f.name_out()
    rows = ",\n".join("    {" + ", ".join(float(v).hex() for v in row) + "}" for row in data)
    (d / "driver.c").write_text(CASADI_DRIVER.format(
        name=CASADI_NAME, n=len(data), rows=rows, n_out=len(names), n_x=3 + m, m=m,
        u_index=names.index("u")))
    obj = d / f"{CASADI_NAME}.o"
    _run(["gcc", *CFLAGS, "-c", str(d / f"{CASADI_NAME}.c"), "-o", str(obj)])
    exe = d / "bench"
    _run(["gcc", *CFLAGS, "-I", str(d), str(d / "driver.c"), str(obj), "-lm", "-o", str(exe)])
    return exe, obj


# ---------------------------------------------------------------------------- report

def measure(steps: int, work: Path, formats: tuple[str, ...] = FORMATS, fowt: bool = True) -> dict[str, Any]:
    for tool in ("gcc", "valgrind", "size"):
        if shutil.which(tool) is None:
            raise BenchError(f"{tool} not found (Debian: make setup installs gcc and valgrind)")
    rows: list[dict[str, Any]] = []
    cdata = chain_inputs(steps)
    exe, obj = build_casadi(cdata, work, cse=False)
    raw = callgrind_ir(exe, CASADI_NAME, work) / steps
    exe, obj2 = build_casadi(cdata, work, cse=True)
    peer = callgrind_ir(exe, CASADI_NAME, work) / steps
    rows.append({"controller": "chain r=3 m=5", "impl": "CasADi Function.generate, cse (the peer)",
                 "format": "f64", "instr_per_step": peer, "text_bytes": _text_size(obj2),
                 "ratio_to_casadi": 1.0})
    rows.append({"controller": "chain r=3 m=5", "impl": "CasADi, no cse (casadi_bridge graph as built)",
                 "format": "f64", "instr_per_step": raw, "text_bytes": _text_size(obj),
                 "ratio_to_casadi": raw / peer})
    for (folder, P, _), data in ((CHAIN, cdata), *(((FOWT, fowt_inputs(steps)),) if fowt else ())):
        for fmt in formats:
            exe, obj = build_ours(folder, P, fmt, data, work)
            ir = callgrind_ir(exe, f"{P}_step_{fmt}", work) / steps
            rows.append({"controller": folder, "impl": "generated (ours)", "format": fmt,
                         "instr_per_step": ir, "text_bytes": _text_size(obj),
                         "ratio_to_casadi": ir / peer})
    return {"steps": steps, "cflags": CFLAGS, "casadi_instr_per_step": peer, "rows": rows}


def goals(res: dict[str, Any]) -> list[str]:
    out = []
    for r in res["rows"]:
        if r["controller"] != CHAIN[0]:
            continue
        if r["format"] == "f64":
            ok = r["ratio_to_casadi"] <= GOAL_F64_RATIO
            out.append(f"f64 step {r['ratio_to_casadi']:.2f}x CasADi (goal <= {GOAL_F64_RATIO}x): "
                       f"{'met' if ok else 'NOT met'}")
        else:
            ok = r["instr_per_step"] <= GOAL_INSTR
            out.append(f"{r['format']} step {r['instr_per_step']:.0f} instructions (goal <= {GOAL_INSTR}): "
                       f"{'met' if ok else 'NOT met'}")
    return out


def markdown(res: dict[str, Any], arm: str | None, sim: str | None) -> str:
    lines = [f"# Benchmark: instructions per step (x86-64, callgrind), {res['steps']} steps",
             "", f"Compiler flags (ours and CasADi): `gcc {' '.join(res['cflags'])}`.", "",
             "| controller | implementation | format | instructions / step | vs CasADi | .text [B] |",
             "|---|---|---|---:|---:|---:|"]
    for r in res["rows"]:
        ratio = f"{r['ratio_to_casadi']:.2f}x"
        lines.append(f"| {r['controller']} | {r['impl']} | {r['format']} | {r['instr_per_step']:.1f} | "
                     f"{ratio} | {r['text_bytes']} |")
    lines += ["", "Goals (chain controller):", *[f"- {g}" for g in goals(res)], ""]
    lines.append("The peer is the same law (u0, h, uNN, u, weight update) built from the same SymPy "
                 "expressions by codegen.casadi_bridge (one subexpression cache for all outputs) and "
                 "generated by CasADi's Function.generate, with and without its cse option. The FOWT rows include the differentiator, input "
                 "map and actuator inverse (no CasADi peer: their ratio is against the bare chain law). "
                 "Instructions are counted inside the step function and its callees (libm for CasADi).")
    if arm:
        lines += ["", "## Cortex-M4F (arm-none-eabi-gcc -Os)", "", arm]
    if sim:
        lines += ["", "## Simulator real-time factor (bench.sim_speed)", "", "```", sim.rstrip(), "```"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.run", description="instructions per step vs CasADi")
    ap.add_argument("--steps", type=int, default=2000, help="steps per measurement (default 2000)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench"), help="output folder")
    ap.add_argument("--no-sim", action="store_true", help="skip bench.sim_speed")
    ap.add_argument("--quick", default="", metavar="FORMATS",
                    help="a quick loop: only these comma-separated formats of the chain controller, "
                         "no FOWT, no Cortex-M sizes, no simulator (implies --no-sim)")
    args = ap.parse_args(argv)
    quick = tuple(f for f in args.quick.split(",") if f)
    if [f for f in quick if f not in FORMATS]:
        print(f"bench.run: --quick: formats among {', '.join(FORMATS)}", file=sys.stderr)
        return 2
    if not 10 <= args.steps <= 100_000:
        print("bench.run: --steps must be in 10..100000", file=sys.stderr)
        return 2
    out = Path(args.out)
    work = ROOT / "build" / "bench"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    t0 = time.perf_counter()
    try:
        res = measure(args.steps, work, quick or FORMATS, fowt=not quick)
    except BenchError as e:
        print(f"bench.run: {e}", file=sys.stderr)
        return 1
    arm_md = None
    if quick:
        pass
    elif shutil.which("arm-none-eabi-gcc"):
        from bench import arm_sizes
        try:
            arm_rows = arm_sizes.measure()
            arm_md = arm_sizes.table(arm_rows)
            res["arm"] = [vars(r) for r in arm_rows]
        except RuntimeError as e:
            arm_md = f"(Cortex-M4F build failed: {str(e).splitlines()[0]})"
    else:
        arm_md = ("(arm-none-eabi-gcc not installed: Debian gcc-arm-none-eabi libnewlib-arm-none-eabi; "
                  "`make arm` installs them)")
    sim = None
    if not args.no_sim and not quick:
        from bench import sim_speed
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            sim_speed.main([])
        sim = buf.getvalue()
        res["sim_speed"] = sim.splitlines()
    res["wall_s"] = time.perf_counter() - t0
    md = markdown(res, arm_md, sim)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.md").write_text(md)
    (out / "bench.json").write_text(json.dumps(res, indent=2) + "\n")
    print(md, end="")
    print(f"wrote {out}/bench.md, bench.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
