"""`make gen`: regenerate generated_c/ for the shipped specs (one folder per spec file),
plus the CAN codec and the programs built on them. Output is a pure function of the inputs."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from .generate import generate_files
from .spec import load, shipped_spec

SHIPPED = ("chain_r3_paper.toml", "chain_r3_stable.toml", "fowt_r3.toml")


def main(argv: list[str]) -> int:
    root = Path(argv[0] if argv else "generated_c")
    root.mkdir(parents=True, exist_ok=True)
    for name in SHIPPED:
        path = shipped_spec(name)
        if not path.exists():
            continue
        out = root / Path(name).stem
        if out.exists():
            shutil.rmtree(out)  # files the generator no longer makes must go too
        generate_files(load(path), ["f64", "f32", "q"], out)
    from can_bridge.gen_codec import generate as gen_can

    from .discon import generate as gen_discon

    gen_can(root)  # CAN codec, E2E helper and the ECU program
    gen_discon(root)  # the Bladed-style DISCON wrapper
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
