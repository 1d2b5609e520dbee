"""`hosmc generate`: the spec's controller as C99 in f64, f32 and/or q."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .emit_c import render
from .lower import program
from .replay import fields
from .spec import Spec, load


def generate_files(spec: Spec, formats: list[str], out: Path) -> list[Path]:
    """Write every file for the formats into out (created); returns the paths written."""
    prog = program(spec)
    texts = render(spec, prog, formats)
    doc = {"spec": spec.canonical(), "sha256": spec.sha256(),
           "fields": {f: fields(prog, f) for f in formats}}
    texts[f"{prog.name}_spec.json"] = json.dumps(doc, indent=2, sort_keys=True) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in sorted(texts):
        path = out / name
        path.write_text(texts[name])
        written.append(path)
    return written


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--spec", required=True)
    p.add_argument("--format", choices=["f64", "f32", "q", "all"], default="all")
    p.add_argument("--out", required=True, help="output folder")


def run(args: argparse.Namespace) -> int:
    spec = load(args.spec)
    formats = ["f64", "f32", "q"] if args.format == "all" else [args.format]
    for p in generate_files(spec, formats, Path(args.out)):
        print(p)
    return 0
