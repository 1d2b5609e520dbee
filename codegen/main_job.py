"""`make run`: the main job on the embedded default spec.

Derives and checks the default spec; later stages (generate, build, simulate, SIL) are added
as they land, each writing into the one output folder whose path is printed at the end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .check import check, format_result
from .cli import derive_document
from .spec import load, shipped_spec

DEFAULT_SPEC = "chain_r3_stable.toml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="make run")
    ap.add_argument("--out", default="out/run")
    ap.add_argument("--spec", default=str(shipped_spec(DEFAULT_SPEC)))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = load(args.spec)
    doc = derive_document(spec.order, [repr(g) for g in spec.controller.gains])
    print(f"[1] derive r = {spec.order}: beta = {doc['beta']}, homogeneous = {doc['homogeneity']['homogeneous']}")
    print(f"    psi_r = {doc['psi_r']}")
    res = check(spec)
    text = format_result(spec, res)
    print("[2] " + text)
    (out / "check.md").write_text(text + "\n")
    print(f"output folder: {out.resolve()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
