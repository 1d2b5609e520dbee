"""`make bench-target`: cycles per step on Cortex-M, the generated C beside CasADi's and SymPy's.

Run: ``.venv/bin/python -m bench.target [--steps 200] [--out out/bench-target]``; a quick loop on
one build: ``--only chain_r3_stable --formats q --cores m3 --opts -Os --no-peers``.

* Ours: every format (f64, f32, q) of every shipped spec (generated_c/<spec>/, the committed
  output of ``make gen``) is built with arm-none-eabi-gcc for a Cortex-M4F (hard float,
  fpv4-sp-d16) and a Cortex-M3 (soft float) at -O2 and -Os, linked bare-metal with newlib's
  libm and libgcc (``--gc-sections``), and stepped in Unicorn over a fixed pseudo-random
  input trajectory (the inputs of ``make bench``) from the default parameters. Every output
  and every state word of every step must equal the bit-true Python reference
  (codegen.reference) or the bench exits 1, naming the first differing step and field.
* Peers, same run, same flags, same emulator: the chain law (r = 3, m = 5, the spec
  chain_r3_stable.toml) as CasADi's ``Function.generate`` makes it (casadi_real double, and
  float), and as SymPy's C99 printer makes it in float32 (``sympy.cse`` + ``ccode``, libm's
  expf/powf/sqrtf/fabsf); their libm and libgcc code is counted. They are checked against a
  float64 evaluation of the law (relative 1e-9 for double, 1e-3 for float) so that a peer that
  computes something else cannot look fast.
* Counted: instructions and estimated cycles (timing tables in bench.armv7m) per step, inside
  the step function and everything it calls, excluding the harness's own call; by function
  (innermost inlined function, from the DWARF line tables), so the kernels show even when
  inlined. Bytes: .text + .rodata + .data of an image whose only root is the step function
  (``-e <step> --gc-sections``): the step, its kernels and every library routine it reaches.

Writes ``target.md`` and ``target.json`` into the output folder and prints the table.
Exit 0: all emulated outputs equal the reference; 1: a mismatch or a failed build; 2: usage.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.armv7m import CORES, Counts, Image, Machine

ROOT = Path(__file__).resolve().parent.parent
SPECS = (("chain_r3_stable", "chain_r3_stable.toml"), ("chain_r3_paper", "chain_r3_paper.toml"),
         ("fowt_r3", "fowt_r3.toml"), ("fowt_r2_implicit", "fowt_r2_implicit.toml"))
FORMATS = ("f64", "f32", "q")
OPTS = ("-O2", "-Os")
ARCH = {
    "m4f": ["-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb"],
    "m3": ["-mcpu=cortex-m3", "-mfloat-abi=soft", "-mthumb"],
}
CFLAGS = ["-std=c99", "-ffp-contract=off", "-ffunction-sections", "-fdata-sections", "-g"]
WERROR = ["-Wall", "-Wextra", "-Werror"]
LDFLAGS = ["-nostartfiles", "--specs=nosys.specs", "-Wl,--gc-sections"]
LINK_LD = """MEMORY { MEM (rwx) : ORIGIN = 0x00001000, LENGTH = 0x000EF000 }
SECTIONS {
  .text : { *(.text*) } > MEM
  .rodata : { *(.rodata*) } > MEM
  .ARM.exidx : { *(.ARM.exidx*) } > MEM
  .data : { *(.data*) } > MEM
  .bss : { *(.bss*) *(COMMON) } > MEM
}
"""
# Floors of issue 13 (cycles per step; bytes of what the -Os step reaches).
FLOORS = {
    ("chain_r3_stable", "q", "m3", "-O2"): 1500, ("chain_r3_stable", "q", "m3", "-Os"): 2000,
    ("fowt_r3", "q", "m3", "-O2"): 3000, ("fowt_r3", "q", "m3", "-Os"): 3000,
    ("fowt_r2_implicit", "q", "m3", "-O2"): 3000, ("fowt_r2_implicit", "q", "m3", "-Os"): 3000,
    ("chain_r3_stable", "f32", "m4f", "-O2"): 600,
}
BYTES_FLOORS = {("chain_r3_stable", "f32"): 1536, ("chain_r3_stable", "q"): 2048}
HAND_F32_M4F = 509  # the factorised hand C as issue 13 measured it

HARNESS = """#include "{P}.h"
{P}_params_{f}_t bench_p;
{P}_state_{f}_t bench_s;
{P}_input_{f}_t bench_in;
{P}_output_{f}_t bench_out;
const unsigned bench_sizes[4] = {{sizeof bench_p, sizeof bench_s, sizeof bench_in, sizeof bench_out}};
void bench_init(void);
void bench_step(void);
void bench_init(void)
{{
    bench_p = {P}_default_params_{f};
    (void){P}_init_{f}(&bench_p, &bench_s);
}}
void bench_step(void)
{{
    {P}_step_{f}(&bench_p, &bench_s, &bench_in, &bench_out);
}}
"""


class BenchError(RuntimeError):
    """A build failed or an output differed (one-line message)."""


def _run(cmd: list[str], cwd: Path | None = None) -> str:
    r = subprocess.run(cmd, check=False, capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        raise BenchError(f"{' '.join(cmd)} failed: {r.stderr.strip()[-2000:]}")
    return r.stdout


@dataclass
class Row:
    controller: str
    impl: str
    fmt: str
    core: str
    opt: str
    instr: float
    cycles: float
    step_bytes: int
    by_func: dict[str, list[float]]
    steps: int
    checked: str


def link(objs: list[Path], out: Path, arch: list[str], entry: str, keep: list[str]) -> Image:
    ld = out.parent / "link.ld"
    if not ld.exists():
        ld.write_text(LINK_LD)
    _run(["arm-none-eabi-gcc", *arch, *LDFLAGS, "-T", str(ld), f"-Wl,-e,{entry}",
          *[f"-Wl,-u,{k}" for k in keep], *map(str, objs), "-lm", "-o", str(out)])
    return Image(out)


def compile_c(src: Path, obj: Path, arch: list[str], opt: str, inc: list[Path], strict: bool) -> Path:
    _run(["arm-none-eabi-gcc", *arch, opt, *CFLAGS, *(WERROR if strict else []),
          *[f"-I{i}" for i in inc], "-c", str(src), "-o", str(obj)])
    return obj


def reach_bytes(img: Image) -> int:
    """Flash bytes (.text, .rodata, .data and the exception index) of an image."""
    out = _run(["arm-none-eabi-size", "-A", str(img.elf)])
    total = 0
    for line in out.splitlines():
        p = line.split()
        if len(p) >= 3 and p[0] in (".text", ".rodata", ".data", ".ARM.exidx"):
            total += int(p[1])
    return total


# ---------------------------------------------------------------------------- ours

def _struct(name: str, members: list[Any]) -> type[ctypes.Structure]:
    from codegen.native import CT
    return type(name, (ctypes.Structure,), {"_fields_": [(m.name, CT[m.ctype]) for m in members]})


def _raw_inputs(ctrl: Any, fmt: str, data: np.ndarray) -> np.ndarray:
    if fmt == "f64":
        return data.astype(np.float64)
    if fmt == "f32":
        return data.astype(np.float32)
    from codegen.rounding import round_half_up_array

    return round_half_up_array(data, np.array([ctrl.q.plan.var_frac[v.name] for v in ctrl.program.inputs]))


class Ours:
    """One spec and format: its structs, its trajectory and the reference's answers."""

    def __init__(self, folder: str, spec_file: str, fmt: str, steps: int) -> None:
        from bench.run import chain_inputs, fowt_inputs
        from codegen.controller import shipped

        self.folder, self.fmt = folder, fmt
        ctrl = shipped(spec_file)
        self.prog = ctrl.program
        self.P = self.prog.name
        em = ctrl.emitter(fmt)
        self.Input = _struct("Input", em.input_members())
        self.Output = _struct("Output", em.output_members())
        self.State = _struct("State", em.state_members())
        self.Params = _struct("Params", em.param_members())
        data = fowt_inputs(steps) if self.prog.inputs[0].name == "rotor_speed" else chain_inputs(steps)
        self.raw = _raw_inputs(ctrl, fmt, data[:, :len(self.prog.inputs)])
        ref = ctrl.reference(fmt)
        params, state = ref.default_params(), ref.init_state(1)
        dt = {"f64": np.float64, "f32": np.float32, "q": np.int64}[fmt]
        self.expected: list[tuple[bytes, bytes]] = []
        self.in_bytes: list[bytes] = []
        for row in self.raw:
            ins = {v.name: np.asarray([x], dtype=dt) for v, x in zip(self.prog.inputs, row)}
            cin = self.Input(*[x.item() for x in row])
            self.in_bytes.append(bytes(cin))
            out, state = ref.step(params, state, ins)
            o = self.Output()
            for name, _t in self.Output._fields_:  # type: ignore[misc]
                setattr(o, name, out[name][0].item())
            s = self.State()
            for name, _t in self.State._fields_:  # type: ignore[misc]
                setattr(s, name, state[name][0].item())
            self.expected.append((bytes(o), bytes(s)))

    def diff(self, step: int, got_out: bytes, got_state: bytes) -> str | None:
        exp_out, exp_state = self.expected[step]
        for blob, exp, T in ((got_out, exp_out, self.Output), (got_state, exp_state, self.State)):
            if blob != exp:
                a, b = T.from_buffer_copy(blob), T.from_buffer_copy(exp)
                for name, _t in T._fields_:  # type: ignore[attr-defined]
                    if getattr(a, name) != getattr(b, name) and not (
                            getattr(a, name) != getattr(a, name) and getattr(b, name) != getattr(b, name)):
                        return f"step {step}, field {name}: emulated {getattr(a, name)!r} vs reference {getattr(b, name)!r}"
                return f"step {step}: bytes differ"
        return None


def measure_ours(o: Ours, core: str, opt: str, work: Path) -> Row:
    src = ROOT / "generated_c" / o.folder
    d = work / o.folder / f"{o.fmt}_{core}_{opt.strip('-')}"
    d.mkdir(parents=True, exist_ok=True)
    arch = ARCH[core]
    harness = d / "harness.c"
    harness.write_text(HARNESS.format(P=o.P, f=o.fmt))
    ctrl = compile_c(src / f"{o.P}_{o.fmt}.c", d / "ctrl.o", arch, opt, [src], True)
    hobj = compile_c(harness, d / "harness.o", arch, opt, [src], True)
    step_fn = f"{o.P}_step_{o.fmt}"
    nbytes = reach_bytes(link([ctrl], d / "reach.elf", arch, step_fn, []))
    img = link([hobj, ctrl], d / "bench.elf", arch, "bench_step", ["bench_init", "bench_sizes"])
    m = Machine(img, CORES[core])
    sizes = np.frombuffer(m.read("bench_sizes", 16), dtype="<u4")
    want = [ctypes.sizeof(o.Params), ctypes.sizeof(o.State), ctypes.sizeof(o.Input), ctypes.sizeof(o.Output)]
    if list(sizes) != want:
        raise BenchError(f"{o.folder} {o.fmt}: struct sizes on the target {list(sizes)} != host {want}")
    m.call("bench_init")
    c = Counts()
    no, ns = ctypes.sizeof(o.Output), ctypes.sizeof(o.State)
    for k, ib in enumerate(o.in_bytes):
        m.write("bench_in", ib)
        m.call("bench_step", c)
        msg = o.diff(k, m.read("bench_out", no), m.read("bench_s", ns))
        if msg:
            raise BenchError(f"{o.folder} {o.fmt} {CORES[core].name} {opt}: emulated output differs "
                             f"from the reference at {msg}")
    return _row(o.folder, "generated (ours)", o.fmt, core, opt, c, len(o.in_bytes), nbytes,
                "bit-exact vs reference")


def _row(controller: str, impl: str, fmt: str, core: str, opt: str, c: Counts, steps: int, nbytes: int,
         checked: str) -> Row:
    harness = c.by_func.pop("bench_step", [0, 0])
    by = {k: [v[0] / steps, v[1] / steps] for k, v in sorted(c.by_func.items(), key=lambda kv: -kv[1][1])}
    return Row(controller, impl, fmt, core, opt, (c.instr - harness[0]) / steps, (c.cycles - harness[1]) / steps,
               nbytes, by, steps, checked)


# ---------------------------------------------------------------------------- peers

PEER_HARNESS = """#include <stddef.h>
{decl}
{T} bench_x[{nx}];
{T} bench_y[{ny}];
const {T} *bench_arg[4];
{T} *bench_res[{ny}];
long long bench_iw[64];
{T} bench_w[{nw}];
void bench_init(void);
void bench_step(void);
void bench_init(void)
{{
    int j;
    bench_arg[0] = bench_x;
    for (j = 0; j < {ny}; j++) {{
        bench_res[j] = &bench_y[j];
    }}
}}
void bench_step(void)
{{
    int j;
    {call}
    for (j = 0; j < {m}; j++) {{
        bench_x[3 + j] = bench_y[{ny} - {m} + j];
    }}
}}
"""


def peer_exprs() -> tuple[list[Any], dict[str, Any]]:
    """The chain law (chain_r3_stable) as SymPy expressions: args sigma1..3, w1..5."""
    import sympy as sp

    from codegen.derive import adaptive_law, derive, substitute_gains
    from codegen.spec import load, shipped_spec

    spec = load(shipped_spec("chain_r3_stable.toml"))
    c, rb = spec.controller, spec.rbfnn
    d = derive(c.order)
    law = adaptive_law(d, rb.centers, rb.widths, c.dv_form)
    g = list(c.gains)
    step = sp.Float(rb.eta * c.sample_time, 17)
    psi = substitute_gains(d, d.psi_r if c.dv_form == "psi" else d.dV0_dsigma_r, g)
    outs: dict[str, Any] = {"u0": substitute_gains(d, d.u0, g)}
    for j, h in enumerate(law.h, 1):
        outs[f"h{j}"] = h
    outs["unn"] = law.u_nn
    outs["u"] = substitute_gains(d, law.u, g)
    for j, (w, h) in enumerate(zip(law.w, law.h), 1):
        outs[f"w{j}_next"] = w + step * psi * h
    return [*d.sigma, *law.w], outs


def _plain(e: Any) -> Any:
    """SignedPow/AbsPow -> sign/Abs/Pow, which SymPy's C printer knows."""
    import sympy as sp

    from codegen.derive import AbsPow, SignedPow
    return e.replace(SignedPow, lambda x, a: sp.sign(x) * sp.Abs(x) ** a).replace(
        AbsPow, lambda x, a: sp.Abs(x) ** a)


def sympy_c(args: list[Any], outs: dict[str, Any]) -> str:
    """float32 C from SymPy: cse over all outputs, C99 printer with float32 types."""
    import sympy as sp
    from sympy.codegen.ast import float32, real
    from sympy.printing.c import C99CodePrinter

    pr = C99CodePrinter(settings={"type_aliases": {real: float32}})
    env = {s: sp.Symbol(f"x[{i}]", real=True) for i, s in enumerate(args)}
    exprs = [_plain(e).subs(env) for e in outs.values()]
    reps, red = sp.cse(exprs, symbols=sp.numbered_symbols("c"))
    lines = ["#include <math.h>", "#ifndef M_PI", "#define M_PI 3.14159265358979323846", "#endif",
             "#ifndef M_SQRT2", "#define M_SQRT2 1.41421356237309504880", "#endif",
             "void sympy_chain(const float *x, float *y);",
             "void sympy_chain(const float *x, float *y)", "{"]
    for s, e in reps:
        lines.append(f"    const float {s} = {pr.doprint(e)};")
    for j, e in enumerate(red):
        lines.append(f"    y[{j}] = {pr.doprint(e)};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _law_f64(args: list[Any], outs: dict[str, Any]) -> Any:
    import sympy as sp
    return sp.lambdify(args, [_plain(e) for e in outs.values()], "math")


def measure_peer(kind: str, core: str, opt: str, steps: int, work: Path) -> Row:
    import casadi as ca

    from bench.run import chain_inputs, casadi_law

    args, outs = peer_exprs()
    nx, ny, m = len(args), len(outs), len(args) - 3
    d = work / "peers" / f"{kind}_{core}_{opt.strip('-')}"
    d.mkdir(parents=True, exist_ok=True)
    arch = ARCH[core]
    T = "float" if kind in ("casadi_f32", "sympy_f32", "hand5_f32", "hand2_f32") else "double"
    if kind.startswith("casadi"):
        f, _m = casadi_law()
        opts = {"with_header": True, **({"casadi_real": "float"} if T == "float" else {})}
        cg = ca.CodeGenerator("hosmc_casadi.c", opts)
        cg.add(f)
        cg.generate(f"{d}/")
        decl = '#include "hosmc_casadi.h"'
        call = "hosmc_casadi(bench_arg, bench_res, (void *)bench_iw, bench_w, 0);"
        csrc, fn, nw = d / "hosmc_casadi.c", "hosmc_casadi", 512
        label = "CasADi Function.generate, " + ("casadi_real = float" if T == "float" else "f64")
    elif kind.startswith("hand"):
        fn = "hand5_chain" if kind == "hand5_f32" else "hand2_chain"
        shutil.copy(ROOT / "bench" / "peers" / "hand_chain_f32.c", d / "hand_chain_f32.c")
        decl = f"void {fn}(const float *x, float *y);"
        call = f"{fn}(bench_x, bench_y);"
        csrc, nw = d / "hand_chain_f32.c", 1
        label = "hand C, f32, " + ("5 expf" if kind == "hand5_f32" else "2 expf (factorised Gaussians)")
    else:
        (d / "sympy_chain.c").write_text(sympy_c(args, outs))
        decl = "void sympy_chain(const float *x, float *y);"
        call = "sympy_chain(bench_x, bench_y);"
        csrc, fn, nw = d / "sympy_chain.c", "sympy_chain", 1
        label = "SymPy cse + ccode, float32"
    (d / "harness.c").write_text(PEER_HARNESS.format(decl=decl, T=T, nx=nx, ny=ny, nw=nw, m=m, call=call))
    cobj = compile_c(csrc, d / "peer.o", arch, opt, [d], False)
    hobj = compile_c(d / "harness.c", d / "harness.o", arch, opt, [d], False)
    nbytes = reach_bytes(link([cobj], d / "reach.elf", arch, fn, []))
    img = link([hobj, cobj], d / "bench.elf", arch, "bench_step", ["bench_init"])
    mach = Machine(img, CORES[core])
    mach.call("bench_init")
    data = chain_inputs(steps)
    dt = np.float32 if T == "float" else np.float64
    ref = _law_f64(args, outs)
    c = Counts()
    w = np.zeros(m)
    tol = 1e-3 if T == "float" else 1e-9
    for k in range(steps):
        x = np.zeros(nx, dtype=dt)
        x[:3] = data[k]
        xb = bytearray(mach.read("bench_x", nx * x.itemsize))
        xb[:3 * x.itemsize] = x[:3].tobytes()
        mach.write("bench_x", bytes(xb))
        cur = np.frombuffer(bytes(xb), dtype=dt).astype(np.float64)
        mach.call("bench_step", c)
        y = np.frombuffer(mach.read("bench_y", ny * x.itemsize), dtype=dt).astype(np.float64)
        want = np.array(ref(*cur), dtype=np.float64)
        err = np.abs(y - want) / np.maximum(1.0, np.abs(want))
        if not np.all(err <= tol):
            j = int(np.argmax(err))
            raise BenchError(f"peer {label} on {CORES[core].name} {opt}: output {list(outs)[j]} at step {k} "
                             f"is {y[j]!r}, the law gives {want[j]!r}")
        w = y[-m:]
    del w
    return _row("chain_r3_stable", label, "f64" if T == "double" else "f32", core, opt, c, steps, nbytes,
                f"within {tol:g} of the float64 law")


# ---------------------------------------------------------------------------- report

def table(rows: list[Row]) -> str:
    key: dict[tuple[str, str, str], dict[tuple[str, str], Row]] = {}
    for r in rows:
        key.setdefault((r.controller, r.impl, r.fmt), {})[(r.core, r.opt)] = r
    lines = ["| controller | implementation | format | M4F cycles/step -O2 | M3 cycles/step -O2 | "
             "-Os M4F / M3 | instr. M4F -O2 | step bytes M4F -O2 / -Os | step bytes M3 -Os |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for (ctrl, impl, fmt), g in key.items():
        def cyc(core: str, opt: str, g: dict[tuple[str, str], Row] = g) -> str:
            r = g.get((core, opt))
            return f"{r.cycles:,.0f}" if r else "-"

        def nb(core: str, opt: str, g: dict[tuple[str, str], Row] = g) -> str:
            r = g.get((core, opt))
            return f"{r.step_bytes:,}" if r else "-"
        r0 = g.get(("m4f", "-O2"))
        lines.append(f"| {ctrl} | {impl} | {fmt} | {cyc('m4f', '-O2')} | {cyc('m3', '-O2')} | "
                     f"{cyc('m4f', '-Os')} / {cyc('m3', '-Os')} | {f'{r0.instr:,.0f}' if r0 else '-'} | "
                     f"{nb('m4f', '-O2')} / {nb('m4f', '-Os')} | {nb('m3', '-Os')} |")
    return "\n".join(lines) + "\n"


def where(rows: list[Row], top: int = 6) -> str:
    lines = ["| controller | implementation | format | core, opt | cycles/step | where (cycles/step, innermost function) |",
             "|---|---|---|---|---:|---|"]
    for r in rows:
        if r.impl != "generated (ours)" and not (r.core == "m4f" and r.opt == "-O2"):
            continue
        parts = ", ".join(f"{k} {v[1]:.0f}" for k, v in list(r.by_func.items())[:top])
        lines.append(f"| {r.controller} | {r.impl} | {r.fmt} | {CORES[r.core].name} {r.opt} | {r.cycles:,.0f} | {parts} |")
    return "\n".join(lines) + "\n"


def floors(rows: list[Row]) -> list[str]:
    idx = {(r.controller, r.fmt, r.core, r.opt): r for r in rows if r.impl == "generated (ours)"}
    out = []
    for k, lim in FLOORS.items():
        r = idx.get(k)
        if r:
            out.append(f"{k[0]} {k[1]} {CORES[k[2]].name} {k[3]}: {r.cycles:,.0f} cycles (floor {lim:,}): "
                       f"{'met' if r.cycles <= lim else 'NOT met'}")
    for (ctrl, fmt), lim in BYTES_FLOORS.items():
        # f32 on the core with an FPU (on the M3 the soft-float library dominates), q on both
        for core in (("m4f",) if fmt == "f32" else tuple(CORES)):
            r = idx.get((ctrl, fmt, core, "-Os"))
            if r:
                out.append(f"{ctrl} {fmt} {CORES[core].name} -Os step bytes: {r.step_bytes:,} (floor {lim:,}): "
                           f"{'met' if r.step_bytes <= lim else 'NOT met'}")
    for ctrl in ("chain_r3_stable", "fowt_r3", "fowt_r2_implicit"):
        for opt in OPTS:
            q, f = idx.get((ctrl, "q", "m3", opt)), idx.get((ctrl, "f32", "m3", opt))
            if q and f:
                out.append(f"{ctrl} Cortex-M3 {opt}: q {q.cycles:,.0f} vs f32 soft float {f.cycles:,.0f}: "
                           f"{'q faster' if q.cycles < f.cycles else 'q NOT faster'}")
    f = idx.get(("chain_r3_stable", "f32", "m4f", "-O2"))
    hand = [r for r in rows if r.impl.startswith("hand C, f32, 2") and r.core == "m4f" and r.opt == "-O2"]
    if f:
        ref, what = (hand[0].cycles, "the factorised hand C, same run") if hand else (HAND_F32_M4F, "issue 13's hand C")
        out.append(f"chain f32 Cortex-M4F -O2: {f.cycles:,.0f} cycles vs {what} ({ref:,.0f}): "
                   f"{'at or below' if f.cycles <= ref else 'above'}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.target", description="Cortex-M cycles per step, emulated")
    ap.add_argument("--steps", type=int, default=200, help="steps per build (default 200)")
    ap.add_argument("--peer-steps", type=int, default=50, help="steps per peer build (default 50)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench-target"), help="output folder")
    ap.add_argument("--only", default="", help="comma-separated spec folders to run (default: all)")
    ap.add_argument("--no-peers", action="store_true", help="skip CasADi and SymPy")
    ap.add_argument("--formats", default="", help=f"comma-separated formats of ours ({', '.join(FORMATS)}; default: all)")
    ap.add_argument("--cores", default="", help=f"comma-separated cores ({', '.join(CORES)}; default: all)")
    ap.add_argument("--opts", default="", help=f"comma-separated -O levels ({', '.join(OPTS)}; default: all)")
    args = ap.parse_args(argv)
    if not 1 <= args.steps <= 10_000 or not 1 <= args.peer_steps <= 10_000:
        print("bench.target: --steps and --peer-steps must be in 1..10000", file=sys.stderr)
        return 2
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-addr2line"):
        if shutil.which(tool) is None:
            print(f"bench.target: {tool} not found (Debian gcc-arm-none-eabi libnewlib-arm-none-eabi; "
                  "`make bench-target` installs them)", file=sys.stderr)
            return 1
    only = [s for s in args.only.split(",") if s]
    unknown = [s for s in only if s not in [f for f, _ in SPECS]]
    if unknown:
        print(f"bench.target: --only: unknown spec folder {unknown[0]!r} (one of "
              f"{', '.join(f for f, _ in SPECS)})", file=sys.stderr)
        return 2
    sel: dict[str, tuple[str, ...]] = {}
    for opt_name, allowed in (("formats", FORMATS), ("cores", tuple(CORES)), ("opts", OPTS)):
        want = [x for x in getattr(args, opt_name).split(",") if x]
        bad = [x for x in want if x not in allowed]
        if bad:
            print(f"bench.target: --{opt_name}: unknown {bad[0]!r} (one of {', '.join(allowed)})", file=sys.stderr)
            return 2
        sel[opt_name] = tuple(x for x in allowed if not want or x in want)
    work = ROOT / "build" / "bench-target"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    t0 = time.perf_counter()
    rows: list[Row] = []
    try:
        for folder, spec_file in SPECS:
            if only and folder not in only:
                continue
            for fmt in sel["formats"]:
                o = Ours(folder, spec_file, fmt, args.steps)
                for core in sel["cores"]:
                    for opt in sel["opts"]:
                        rows.append(measure_ours(o, core, opt, work))
                        r = rows[-1]
                        print(f"  {folder} {fmt} {CORES[core].name} {opt}: {r.cycles:,.0f} cycles, "
                              f"{r.instr:,.0f} instr., {r.step_bytes} B", file=sys.stderr)
        if not args.no_peers and (not only or "chain_r3_stable" in only):
            for kind in ("casadi_f64", "casadi_f32", "sympy_f32", "hand5_f32", "hand2_f32"):
                for core in sel["cores"]:
                    for opt in sel["opts"]:
                        rows.append(measure_peer(kind, core, opt, args.peer_steps, work))
                        r = rows[-1]
                        print(f"  {r.impl} {CORES[core].name} {opt}: {r.cycles:,.0f} cycles", file=sys.stderr)
    except BenchError as e:
        print(f"bench.target: {e}", file=sys.stderr)
        return 1
    md = ["# Cortex-M cycles per step (Unicorn + capstone, bench.armv7m timing tables)", "",
          f"arm-none-eabi-gcc {_run(['arm-none-eabi-gcc', '-dumpversion']).strip()}, "
          f"`{' '.join(CFLAGS)}`; M4F `{' '.join(ARCH['m4f'])}`, M3 `{' '.join(ARCH['m3'])}`; "
          f"{args.steps} steps per build of ours (each output and state word equal to the reference), "
          f"{args.peer_steps} per peer.", "", table(rows), "## Where the cycles go", "", where(rows),
          "## Floors (issue 13)", "", *[f"- {x}" for x in floors(rows)], "",
          f"Wall time {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(md) + "\n"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "target.md").write_text(text)
    (out / "target.json").write_text(json.dumps([vars(r) for r in rows], indent=1) + "\n")
    print(text, end="")
    print(f"wrote {out}/target.md, target.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
