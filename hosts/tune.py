"""Tune the shipped DISCON in OpenFAST one case at a time, without regenerating it.

    .venv/bin/python -m hosts.tune --case turb18 [--set controller.horizon=1.5 ...] [--format f32]
        [--out out/openfast_tune]

Each ``--set SECTION.KEY=VALUE`` changes the default FOWT spec (codegen/specs/<default>); the spec
is validated and lowered as usual, and every parameter of the changed op list whose value differs
from the shipped one goes into the DISCON's input file as an override (the library's parameter
overrides, checked there against the ranges the generated C assumes). A change that alters the op
list's structure rather than its constants (another filter order, a notch switched on) is refused:
that needs `make gen`. The case runs in OpenFAST (hosts.comparison's decks and metrics) and one
line is printed: rotor-speed std, travel, largest per-sample pitch jump.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any

import mpmath

from codegen.controller import DEFAULT_FOWT_SPEC, build, shipped
from codegen.spec import SpecError, parse, shipped_spec
from hosts import comparison as C
from hosts import deck
from hosts.openfast import HostError, locate


def overrides(changes: list[str]) -> list[str]:
    """The input-file lines that turn the shipped DISCON into the spec with ``changes``."""
    data: dict[str, Any] = tomllib.loads(shipped_spec(DEFAULT_FOWT_SPEC).read_text())
    for ch in changes:
        key, sep, val = ch.partition("=")
        sect, dot, name = key.strip().partition(".")
        if not sep or not dot or sect not in data or name not in data[sect]:
            raise SpecError(f"--set {ch!r}: expected SECTION.KEY=VALUE with a key of the spec")
        data[sect][name] = tomllib.loads(f"v = {val.strip()}")["v"]
    base, new = shipped(DEFAULT_FOWT_SPEC).program, build(parse(data, DEFAULT_FOWT_SPEC)).program
    if [o.kind for o in base.ops] != [o.kind for o in new.ops] or [p.name for p in base.params] != [p.name for p in new.params]:
        raise SpecError("--set: the change alters the op list, not only its constants: run make gen with the new spec")
    lines = []
    for a, b in zip(base.params, new.params):
        if mpmath.mpf(a.default) != mpmath.mpf(b.default):
            lines.append(f"{b.name} = {float(mpmath.mpf(b.default))!r}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hosts.tune", description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="turb18", choices=sorted(C.CASES))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--format", default="f32", choices=["f64", "f32", "q"])
    ap.add_argument("--out", default="out/openfast_tune")
    args = ap.parse_args(argv)
    try:
        lines = overrides(args.set)
    except SpecError as e:
        print(f"hosts.tune: {e}", file=sys.stderr)
        return 2
    work = Path(args.out)
    tag = "_".join(s.partition("=")[0].split(".")[-1] + s.partition("=")[2].strip() for s in args.set) or "shipped"
    try:
        tools = locate(build=True)
        inf = C.hosmc_infile(args.format, work / "inputs" / f"{tag}.in")
        inf.write_text(inf.read_text() + "".join(f"{ln}\n" for ln in lines))
        lib = C.HOSMC_LIB if C.HOSMC_LIB.is_file() else C.discon.build(C.CTRL, C.HOSMC_SRC, work / "lib")
        case = C.CASES[args.case]
        wind, _ = C.wind_file(case, work, tools.turbsim)
    except (HostError, OSError) as e:
        print(f"hosts.tune: {e}", file=sys.stderr)
        return 2
    o = C.run_one(case, deck.Controller(tag, lib, inf), tools.openfast, work, wind)
    if o.error or o.metrics is None:
        print(f"hosts.tune: {args.case} / {tag}: {o.error}", file=sys.stderr)
        return 1
    m = o.metrics
    print(f"{args.case} {' '.join(args.set) or '(shipped)'} [{args.format}]: rotor speed std "
          f"{m['rotor_speed_rpm']['std']:.4f} rpm, travel {m['blade_pitch_travel_deg']:.1f} deg, largest pitch jump "
          f"{m['pitch_jump_max_deg']:.4f} deg ({o.wall_s:.0f} s); overrides: {', '.join(lines) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
