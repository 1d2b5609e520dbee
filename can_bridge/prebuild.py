"""Build on the host the C programs that the vcan tests run inside user-mode Linux.

gcc inside UML is about 20x slower than on the host (every syscall traps), so
``.ci/vcan-tests`` runs ``python -m can_bridge.prebuild`` first. It writes ``build/vcan/``:

* ``gen/can/``: the C codec freshly generated from the DBC (:mod:`can_bridge.gen_codec`);
* ``can_responder``: the raw-socket peer of ``tests/test_vcan_c.py``;
* ``ecu``: the standalone ECU program (``ecu_template/ecu_main.c``) with the placeholder
  pass-through controller binding.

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


@dataclass(frozen=True)
class Program:
    """One executable: its C sources relative to ``can_bridge/`` (plus the generated codec)."""

    name: str
    sources: tuple[str, ...]
    libs: tuple[str, ...] = ()


PROGRAMS = (
    Program("can_responder", ("c/can_responder.c",)),
    Program("ecu", ("ecu_template/ecu_main.c", "ecu_template/ecu_ctrl_passthrough.c"),
            ("-lm",)),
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
    sources = [_pkg_dir() / s for s in prog.sources] + codec_c
    src_dirs = sorted({(_pkg_dir() / s).parent for s in prog.sources})
    headers = sorted(gen.glob("*.h")) + [h for d in src_dirs for h in sorted(d.glob("*.h"))]
    exe = build / prog.name
    if _stale(exe, sources + headers):
        incs = [f"-I{d}" for d in src_dirs]
        cmd = [cc, *CFLAGS, f"-I{gen}", *incs, "-o", str(exe), *map(str, sources), *prog.libs]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"prebuild: {prog.name} failed to compile:\n{proc.stderr}")
    return exe


def ensure_built(build: Path = BUILD) -> dict[str, Path]:
    """Build every program that is missing or stale; name -> path."""
    build.mkdir(parents=True, exist_ok=True)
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
