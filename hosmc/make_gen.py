"""`make gen`: regenerate generated_c/ for the shipped specs (one folder per spec file), the
CAN codec, and the ECU program and the DISCON library built on the FOWT controller. Every
spec is loaded and lowered once (the front door); output is a pure function of the inputs."""

from __future__ import annotations

import sys
from pathlib import Path

from can_bridge import gen_codec, gen_ecu
from codegen import discon
from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from codegen.generate import write_texts

# The paper's FOWT law (fowt_r3.toml, explicit, reproducible) beside the default one (the DISCON and
# the ECU are built on the default). chain_r3_implicit.toml is not shipped as C: clang -O2 needs
# minutes for its 24 unrolled Illinois steps; tests/test_codegen.py proves it with gcc.
SHIPPED = ("chain_r3_paper.toml", "chain_r3_stable.toml", "fowt_r3.toml", DEFAULT_FOWT_SPEC)


def main(argv: list[str]) -> int:
    if len(argv) > 1 or (argv and argv[0].startswith("-")):
        # an option taken for the output folder once wrote a tree named '--check'
        print(f"make_gen: error: {' '.join(argv)}: expected one output folder and no options "
              "(usage: python -m hosmc.make_gen [DIR]; make check-gen checks)", file=sys.stderr)
        return 2
    root = Path(argv[0] if argv else "generated_c")
    root.mkdir(parents=True, exist_ok=True)
    ctrls = {name: shipped(name) for name in SHIPPED}
    for name, ctrl in ctrls.items():
        write_texts(ctrl.texts, root / Path(name).stem, replace=True)  # stale files go too
    gen_codec.generate(root)
    fowt = ctrls[DEFAULT_FOWT_SPEC]
    gen_ecu.generate(fowt, root)
    discon.generate(fowt, root)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
