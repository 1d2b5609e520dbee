"""Build on the host the C programs that the vcan tests run inside user-mode Linux.

gcc inside UML is about 20x slower than on the host (every syscall traps), so
``.ci/vcan-tests`` runs ``python -m can_bridge.prebuild`` first. It writes ``build/vcan/``:

* ``gen/can/``: the C codec freshly generated from the DBC (:mod:`can_bridge.gen_codec`);
* ``can_responder``: the raw-socket peer of ``tests/test_vcan_c.py``;
* ``ecu``: the standalone ECU program (``ecu_template/ecu_main.c``) with the placeholder
  pass-through controller binding;
* ``gen/fowt_r3/``: the controller C rendered from the current spec by the lead's codegen
  (the same text ``codegen.target.GeneratedLaw(impl="c")`` compiles, so the C ECU and the
  ctypes controller node run the same C even while ``generated_c/`` is being regenerated);
* ``ecu_fowt_<fmt>`` (f64, f32, q): the ECU program as generated into ``gen/ecu/`` by
  :mod:`can_bridge.gen_ecu`, bound to that controller (``fowt_hosmc_step_<fmt>``) and
  compiled with the controller's own flags (``-ffp-contract=off``, ``-Wdouble-promotion``).

Rebuilds only what is older than its sources, so calling :func:`ensure_built` from a test is
cheap when the prebuild already ran.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from can_bridge import gen_codec

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "vcan"
CFLAGS = (
    "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion",
    "-Wshadow", "-Wstrict-prototypes",
)
# The generated controller's float formats assume no FMA contraction (see fowt_hosmc.h).
FOWT_CFLAGS = ("-Wdouble-promotion", "-ffp-contract=off")
CONTROLLER_SUBDIR = "fowt_r3"


@dataclass(frozen=True)
class Program:
    """One executable: its C sources relative to ``can_bridge/`` (plus the generated codec)."""

    name: str
    sources: tuple[str, ...]
    libs: tuple[str, ...] = ()
    #: sources in the generated tree: ("gen", path under build/gen) or ("ctrl", file name
    #: in generated_c/fowt_r3); their directories go on the include path
    generated: tuple[tuple[str, str], ...] = ()
    cflags: tuple[str, ...] = ()


PROGRAMS = (
    Program("can_responder", ("c/can_responder.c",)),
    Program("ecu", ("ecu_template/ecu_main.c", "ecu_template/ecu_ctrl_passthrough.c"),
            ("-lm",)),
    *(Program(f"ecu_fowt_{fmt}", (), ("-lm",),
              (("gen", "ecu/ecu_main.c"), ("gen", f"ecu/ecu_ctrl_fowt_{fmt}.c"),
               ("ctrl", f"fowt_hosmc_{fmt}.c")), FOWT_CFLAGS)
      for fmt in ("f64", "f32", "q")),
)


def _pkg_dir() -> Path:
    return Path(str(resources.files("can_bridge")))


def _stale(target: Path, inputs: list[Path]) -> bool:
    if not target.exists():
        return True
    mtime = target.stat().st_mtime
    return any(p.stat().st_mtime > mtime for p in inputs)


def build_program(prog: Program, build: Path = BUILD, cc: str = "gcc") -> Path:
    """Compile ``prog`` against the generated codec in ``build/gen/can``; returns the binary."""
    gen = build / "gen" / gen_codec.SUBDIR
    gen_codec.generate(build / "gen")
    codec_c = [gen / f"{gen_codec.DATABASE_NAME}.c", gen / f"{gen_codec.DATABASE_NAME}_e2e.c"]
    roots = {"gen": build / "gen", "ctrl": build / "gen" / CONTROLLER_SUBDIR}
    extra = [roots[kind] / rel for kind, rel in prog.generated]
    sources = [_pkg_dir() / s for s in prog.sources] + extra + codec_c
    src_dirs = sorted({(_pkg_dir() / s).parent for s in prog.sources} | {p.parent for p in extra})
    headers = sorted(gen.glob("*.h")) + [h for d in src_dirs for h in sorted(d.glob("*.h"))]
    exe = build / prog.name
    if _stale(exe, sources + headers):
        incs = [f"-I{d}" for d in src_dirs]
        cmd = [cc, *CFLAGS, *prog.cflags, f"-I{gen}", *incs, "-o", str(exe),
               *map(str, sources), *prog.libs]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"prebuild: {prog.name} failed to compile:\n{proc.stderr}")
    return exe


def render_controller(out: Path) -> None:
    """Write the generated FOWT controller C (all formats) into ``out``, touching only changes."""
    from codegen.emit_c import render
    from codegen.lower import program
    from codegen.spec import load, shipped_spec

    from can_bridge.gen_ecu import SPEC_NAME

    spec = load(shipped_spec(SPEC_NAME))
    out.mkdir(parents=True, exist_ok=True)
    for name, text in render(spec, program(spec), ["f64", "f32", "q"]).items():
        path = out / name
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")


def ensure_built(build: Path = BUILD) -> dict[str, Path]:
    """Build every program that is missing or stale; name -> path."""
    build.mkdir(parents=True, exist_ok=True)
    render_controller(build / "gen" / CONTROLLER_SUBDIR)
    return {p.name: build_program(p, build) for p in PROGRAMS}


def main() -> int:
    try:
        built = ensure_built()
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 1
    for name, path in built.items():
        print(f"prebuild: {name} -> {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
