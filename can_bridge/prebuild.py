"""Build on the host the C programs that the vcan tests run inside user-mode Linux (and the
ECU's host-side replay driver).

gcc inside UML is about 20x slower than on the host (every syscall traps), so
``.ci/vcan-tests`` runs ``python -m can_bridge.prebuild`` first. It writes ``build/vcan/``:

* ``gen/can/``: the C codec freshly generated from the DBC (:mod:`can_bridge.gen_codec`);
* ``can_responder``: the raw-socket peer of ``tests/test_vcan_c.py``;
* ``gen/<default FOWT spec>/``: the controller C of the current spec from the front door
  (:mod:`codegen.controller`: the same text ``codegen.native.GeneratedLaw(impl="c")`` compiles,
  so the C ECU and the ctypes controller node run the same C even while ``generated_c/`` is
  being regenerated);
* ``gen/ecu/``: the ECU program as :mod:`can_bridge.gen_ecu` renders it for that controller;
* ``ecu``: the ECU program with the placeholder pass-through controller binding;
* ``ecu_fowt_<fmt>`` (f64, f32, q): the ECU program bound to the controller
  (``<p>_step_<fmt>``);
* ``ecu_replay``, ``ecu_replay_fowt_<fmt>``: the ECU's logic (``ecu_core.c``) on a fake clock,
  records on stdin and the frames it sends on stdout (``can_bridge/c/ecu_replay.c``), with
  the pass-through and the generated bindings: what ``tests/test_ecu_core.py`` holds against
  :class:`can_bridge.ecu.EcuNode`.

Everything is compiled with the project's flags (:mod:`codegen.toolchain`).

Rebuilds only what is older than its sources, so calling :func:`ensure_built` from a test is
cheap when the prebuild already ran.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from can_bridge import gen_codec, gen_ecu
from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from codegen.toolchain import BuildError, compile_c

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "vcan"
CONTROLLER_SUBDIR = Path(DEFAULT_FOWT_SPEC).stem
FORMATS = ("f64", "f32", "q")


@dataclass(frozen=True)
class Program:
    """One executable: its C sources relative to ``can_bridge/`` (plus the generated codec)."""

    name: str
    sources: tuple[str, ...]
    libs: tuple[str, ...] = ()
    #: sources in the generated tree: ("gen", path under build/gen) or ("ctrl", file name
    #: in build/gen/<default FOWT spec>); their directories go on the include path
    generated: tuple[tuple[str, str], ...] = ()


def _programs() -> tuple[Program, ...]:
    P = shipped(DEFAULT_FOWT_SPEC).name
    core = ("gen", "ecu/ecu_core.c")
    return (
        Program("can_responder", ("c/can_responder.c",)),
        Program("ecu", ("ecu_template/ecu_ctrl_passthrough.c",), (), (("gen", "ecu/ecu_main.c"), core)),
        *(Program(f"ecu_fowt_{fmt}", (), (),
                  (("gen", "ecu/ecu_main.c"), core, ("gen", f"ecu/ecu_ctrl_fowt_{fmt}.c"), ("ctrl", f"{P}_{fmt}.c")))
          for fmt in FORMATS),
        # the ECU's logic on a fake clock: records on stdin, frames out (tests/test_ecu_core.py)
        Program("ecu_replay", ("c/ecu_replay.c", "ecu_template/ecu_ctrl_passthrough.c"), (), (core,)),
        *(Program(f"ecu_replay_fowt_{fmt}", ("c/ecu_replay.c",), (),
                  (core, ("gen", f"ecu/ecu_ctrl_fowt_{fmt}.c"), ("ctrl", f"{P}_{fmt}.c")))
          for fmt in FORMATS),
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
        try:
            compile_c(sources, exe, include=[gen, *src_dirs], libs=prog.libs, cc=cc)
        except BuildError as exc:
            raise RuntimeError(f"prebuild: {prog.name} failed to compile:\n{exc}") from None
    return exe


def render_controller(build: Path) -> None:
    """Write the FOWT controller's C and its ECU program into ``build/gen``, touching only changes."""
    ctrl = shipped(DEFAULT_FOWT_SPEC)
    out = build / "gen" / CONTROLLER_SUBDIR
    out.mkdir(parents=True, exist_ok=True)
    for name, text in ctrl.texts.items():
        path = out / name
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    gen_ecu.generate(ctrl, build / "gen")


def ensure_built(build: Path = BUILD) -> dict[str, Path]:
    """Build every program that is missing or stale; name -> path."""
    build.mkdir(parents=True, exist_ok=True)
    render_controller(build)
    return {p.name: build_program(p, build) for p in _programs()}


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
