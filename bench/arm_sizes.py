"""Cortex-M4F sizes of the generated controllers (`make arm`, issue 6 item 2).

Run: ``.venv/bin/python -m bench.arm_sizes [--out out/bench]``. For each format (f64, f32, q)
of each controller in generated_c/ (the chain law and the FOWT controller) this compiles the
generated C with arm-none-eabi-gcc for a Cortex-M4F with single-precision FPU
(``-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os -std=c99 -ffp-contract=off``,
``-ffunction-sections -fdata-sections``), prints .text/.data/.bss of the object, and links
a minimal image (newlib ``nosys.specs``, ``--gc-sections``) three times: the same main
without the controller, with one call of init + step, and with reset + step (no parameter
validation), so the growth is the controller alone (its code, the
default-parameter table and what it pulls from libgcc; the structs are on main's stack).
Goal (issue 6): growth <= 1.5 KB for f32 and q. Then the step alone (issue 13): the bytes of
everything the step function reaches (an image whose only root is ``<P>_step_<fmt>``,
``--gc-sections``: the step, its kernels, the libgcc it calls) at -Os on the Cortex-M4F and
the Cortex-M3 (soft float); goals for the chain controller 1.5 KB (f32) and 2 KB (q).
Writes ``arm_sizes.json`` and ``.md``.

If arm-none-eabi-gcc is missing it names the Debian packages to install and exits 1.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ARM_PKGS = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi")
CFLAGS = ["-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb", "-Os",
          "-std=c99", "-ffp-contract=off", "-ffunction-sections", "-fdata-sections",
          "-Wall", "-Wextra", "-Werror"]
LDFLAGS = ["--specs=nosys.specs", "-Wl,--gc-sections"]
# (folder under generated_c, header prefix)
CONTROLLERS = (("chain_r3_stable", "chain_r3_stable"), ("fowt_r3", "fowt_paper"))
FORMATS = ("f64", "f32", "q")
GOAL_BYTES = 1536
STEP_GOAL = {"f32": 1536, "q": 2048}  # issue 13: -Os chain step with its kernels

MAIN_C = r"""
#include "{P}.h"
/* Minimal image: bytes in through a volatile source, out to a volatile sink, so the
   compiler keeps the controller call; the same harness with and without the controller. */
volatile unsigned char src[64];
volatile unsigned char sink;
int main(void)
{{
    {P}_input_{T}_t in;
    {P}_output_{T}_t out;
    unsigned i;
    for (i = 0; i < sizeof in; i++) {{
        ((unsigned char *)&in)[i] = src[i % sizeof src];
    }}
    for (i = 0; i < sizeof out; i++) {{
        ((unsigned char *)&out)[i] = 0u;
    }}
#ifdef WITH_CTRL
    {{
        {P}_state_{T}_t s;
#ifdef STEP_ONLY
        {P}_reset_{T}(&{P}_default_params_{T}, &s); /* no parameter validation */
#else
        if ({P}_init_{T}(&{P}_default_params_{T}, &s) != 0) {{
            return 1;
        }}
#endif
        {P}_step_{T}(&{P}_default_params_{T}, &s, &in, &out);
    }}
#else
    for (i = 0; i < sizeof out && i < sizeof in; i++) {{
        ((unsigned char *)&out)[i] = ((unsigned char *)&in)[i];
    }}
#endif
    for (i = 0; i < sizeof out; i++) {{
        sink = ((unsigned char *)&out)[i];
    }}
    return 0;
}}
"""


@dataclass
class ArmSize:
    controller: str
    fmt: str
    text: int
    data: int
    bss: int
    image_base: int
    image_with: int
    growth: int
    growth_reset_step: int
    libgcc: list[str]


def missing_packages() -> list[str]:
    """ARM packages not installed (dpkg), or all of them if dpkg is unavailable."""
    out = []
    for p in ARM_PKGS:
        r = subprocess.run(["dpkg-query", "-W", "-f=${Status}", p], check=False, capture_output=True, text=True)
        if "install ok installed" not in r.stdout:
            out.append(p)
    return out


def _run(cmd: list[str]) -> str:
    r = subprocess.run(cmd, check=False, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def _size(path: Path) -> tuple[int, int, int]:
    """(.text, .data, .bss) from arm-none-eabi-size (Berkeley format)."""
    line = _run(["arm-none-eabi-size", str(path)]).splitlines()[1].split()
    return int(line[0]), int(line[1]), int(line[2])


def measure(build: Path = ROOT / "build" / "arm") -> list[ArmSize]:
    """Compile and link every controller and format; raises RuntimeError on a build error."""
    rows = []
    for folder, P in CONTROLLERS:
        src = ROOT / "generated_c" / folder
        for fmt in FORMATS:
            d = build / folder / fmt
            d.mkdir(parents=True, exist_ok=True)
            obj = d / f"{P}_{fmt}.o"
            _run(["arm-none-eabi-gcc", *CFLAGS, "-I", str(src), "-c", str(src / f"{P}_{fmt}.c"),
                  "-o", str(obj)])
            text, data, bss = _size(obj)
            main = d / "main.c"
            main.write_text(MAIN_C.format(P=P, T=fmt))
            images = []
            variants = {"base": [], "with": ["-DWITH_CTRL", str(obj)],
                        "reset_step": ["-DWITH_CTRL", "-DSTEP_ONLY", str(obj)]}
            for name, extra in variants.items():
                elf = d / f"{name}.elf"
                _run(["arm-none-eabi-gcc", *CFLAGS, *LDFLAGS, "-I", str(src), str(main), *extra,
                      "-o", str(elf)])
                t, dt, _bss = _size(elf)
                images.append(t + dt)  # flash: code + initialised data
            libgcc = _libgcc_pulled(d / "base.elf", d / "with.elf")
            rows.append(ArmSize(folder, fmt, text, data, bss, images[0], images[1],
                                images[1] - images[0], images[2] - images[0], libgcc))
    return rows


def _libgcc_pulled(base: Path, with_: Path) -> list[str]:
    """Functions in the image with the controller that the base image lacks, other than the
    controller's own: the libgcc/libc helpers it pulls in (e.g. soft double for f64)."""
    def funcs(elf: Path) -> set[str]:
        out = _run(["arm-none-eabi-nm", "--defined-only", str(elf)])
        return {ln.split()[-1] for ln in out.splitlines() if ln.split()[1] in ("T", "t")}
    extra = funcs(with_) - funcs(base)
    return sorted(f for f in extra if f.startswith("__"))


def step_sizes(build: Path = ROOT / "build" / "arm-step") -> list[dict[str, object]]:
    """Bytes the -Os step reaches, per controller, format and core (bench.target's link)."""
    from bench.target import ARCH, compile_c, link, reach_bytes

    out: list[dict[str, object]] = []
    for folder, P in CONTROLLERS:
        src = ROOT / "generated_c" / folder
        for fmt in FORMATS:
            row: dict[str, object] = {"controller": folder, "fmt": fmt}
            for core in ("m4f", "m3"):
                d = build / folder / f"{fmt}_{core}"
                d.mkdir(parents=True, exist_ok=True)
                obj = compile_c(src / f"{P}_{fmt}.c", d / "ctrl.o", ARCH[core], "-Os", [src], True)
                row[core] = reach_bytes(link([obj], d / "reach.elf", ARCH[core], f"{P}_step_{fmt}", []))
            out.append(row)
    return out


def step_table(rows: list[dict[str, object]]) -> str:
    lines = ["| controller | format | -Os step bytes, Cortex-M4F | -Os step bytes, Cortex-M3 | goal |",
             "|---|---|---:|---:|---|"]
    for r in rows:
        goal = STEP_GOAL.get(str(r["fmt"])) if r["controller"] == CONTROLLERS[0][0] else None
        # f32 on the M4F (its FPU; on the M3 the soft-float library dominates), q on both
        worst = int(str(r["m4f"])) if r["fmt"] == "f32" else max(int(str(r["m4f"])), int(str(r["m3"])))
        ok = "" if goal is None else f"<= {goal}: " + ("met" if worst <= goal else "NOT met")
        lines.append(f"| {r['controller']} | {r['fmt']} | {r['m4f']} | {r['m3']} | {ok or '-'} |")
    return "\n".join(lines) + "\n"


def table(rows: list[ArmSize]) -> str:
    lines = [("| controller | format | .text | .data | .bss | image growth init+step [B] | <= 1.5 KB "
              "| growth reset+step [B] | libgcc helpers |"),
             "|---|---|---:|---:|---:|---:|---|---:|---|"]
    for r in rows:
        ok = "yes" if r.growth <= GOAL_BYTES else "no"
        helpers = ", ".join(r.libgcc) if len(r.libgcc) <= 4 else f"{len(r.libgcc)} ({', '.join(r.libgcc[:3])}, ...)"
        lines.append(f"| {r.controller} | {r.fmt} | {r.text} | {r.data} | {r.bss} | {r.growth} | "
                     f"{ok if r.fmt != 'f64' else ok + ' (no goal)'} | {r.growth_reset_step} | {helpers or '-'} |")
    base = rows[0].image_base if rows else 0
    lines.append("")
    lines.append(f"Minimal image without the controller (nosys.specs, --gc-sections): {base} B flash "
                 "(.text + .data). Growth = flash of the same main with init + step minus that; "
                 "reset+step skips init's parameter range checks.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.arm_sizes", description="Cortex-M4F sizes of the generated C")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench"), help="folder for arm_sizes.{json,md}")
    args = ap.parse_args(argv)
    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("arm-none-eabi-size") is None:
        miss = missing_packages() or list(ARM_PKGS)
        print(f"bench.arm_sizes: arm-none-eabi-gcc not found; missing Debian packages: {' '.join(miss)}"
              f" (`make arm` installs them via tools/apt_install.sh {' '.join(ARM_PKGS)})",
              file=sys.stderr)
        return 1
    try:
        rows = measure()
        steps = step_sizes()
    except RuntimeError as e:
        print(f"bench.arm_sizes: build failed: {e}", file=sys.stderr)
        return 1
    md = table(rows) + "\n" + step_table(steps)
    print(md, end="")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "arm_sizes.json").write_text(json.dumps(
        {"cflags": CFLAGS, "ldflags": LDFLAGS, "goal_bytes": GOAL_BYTES,
         "rows": [asdict(r) for r in rows], "step_bytes_Os": steps}, indent=2) + "\n")
    (out / "arm_sizes.md").write_text("# Cortex-M4F sizes (arm-none-eabi-gcc)\n\n" + md)
    print(f"wrote {out}/arm_sizes.json, arm_sizes.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
