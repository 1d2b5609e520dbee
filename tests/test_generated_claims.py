"""What the README and the headers claim about the generated controllers, checked on the code:
no libm, no allocation, no stdio, no static storage (every object file has no .data, .bss or
common symbol, only constants), and bounded time (the step is straight-line code calling the
runtime kernels, whose loops all have constant trip counts)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from codegen.controller import shipped
from codegen.records import FORMATS
from codegen.toolchain import C_FLAGS

ROOT = Path(__file__).resolve().parents[1]
SPECS = [p.name for p in sorted((ROOT / "codegen" / "specs").glob("*.toml"))]
#: symbols a generated controller may take from the C library (memcpy: bit casts in the kernels)
ALLOWED_UNDEFINED = {"memcpy"}


@pytest.mark.parametrize("spec", SPECS)
def test_objects_have_no_state_and_call_nothing_but_memcpy(spec: str, tmp_path: Path) -> None:
    ctrl = shipped(spec)
    for name, text in ctrl.texts_for(list(FORMATS)).items():
        (tmp_path / name).write_text(text)
    for fmt in FORMATS:
        for opt in ("-O0", "-O2", "-Os"):
            obj = tmp_path / f"{fmt}{opt}.o"
            subprocess.run(["gcc", *C_FLAGS, opt, "-c", str(tmp_path / f"{ctrl.name}_{fmt}.c"), "-o", str(obj)],
                           check=True, capture_output=True, text=True)
            syms = [ln.split() for ln in subprocess.run(["nm", str(obj)], capture_output=True, text=True,
                                                        check=True).stdout.splitlines()]
            writable = [s for s in syms if len(s) == 3 and s[1] in "bBdDcCgGsS"]
            assert not writable, f"{spec} {fmt} {opt}: static storage {writable}"
            undef = {s[1] for s in syms if len(s) == 2 and s[0] == "U"}
            assert undef <= ALLOWED_UNDEFINED, f"{spec} {fmt} {opt}: calls {undef - ALLOWED_UNDEFINED}"


def _function_body(text: str, name: str) -> str:
    start = text.index(f"void {name}(")
    i = text.index("{", start)
    depth = 0
    for j in range(i, len(text)):
        depth += {"{": 1, "}": -1}.get(text[j], 0)
        if depth == 0:
            return text[i:j + 1]
    raise AssertionError(f"{name}: no body")


@pytest.mark.parametrize("spec", SPECS)
def test_step_is_straight_line(spec: str) -> None:
    ctrl = shipped(spec)
    for fmt in FORMATS:
        body = _function_body(ctrl.texts[f"{ctrl.name}_{fmt}.c"], f"{ctrl.name}_step_{fmt}")
        assert not re.search(r"\b(for|while|do|goto)\b", body), f"{spec} {fmt}: a loop in the step"
        assert f"{ctrl.name}_step_{fmt}(" not in body  # no recursion
    # the step's kernels (code it repeats, codegen.emit_c q_kernels): straight-line too, and
    # every shift in them a literal
    text = ctrl.texts[f"{ctrl.name}_q.c"]
    for m in re.finditer(rf"\n(static inline \w+ {ctrl.name}_kernel\d+_q\([^)]*\))\n(\{{.*?\n\}})", text, re.S):
        assert not re.search(r"\b(for|while|do|goto)\b", m.group(2)), f"{spec}: a loop in {m.group(1)}"
        assert not re.search(r"(<<|>>) *[a-z_]", m.group(2)), f"{spec}: a shift by a variable in {m.group(1)}"


# loops in the runtime kernels: each must run a constant number of times; those whose bound is a
# variable are listed with the reason it is bounded
BOUNDED_BY = {
    "for (b = nb; b-- > 0u;)": "nb = ceil(64 / n) with n clamped to 2..16 just above",
    "for (j = 2u; j < n; ++j)": "n <= 16 (clamped above)",
}


def test_runtime_loops_have_constant_trip_counts() -> None:
    for header in ("hosmc_rt.h", "hosmc_q.h"):
        text = (ROOT / "codegen" / "runtime" / header).read_text()
        for m in re.finditer(r"\b(for\s*\([^)]*\)|while\s*\([^)]*\))", text):
            loop = " ".join(m.group(1).split())
            if loop in BOUNDED_BY:
                continue
            assert re.fullmatch(r"for \((\w+) = \d+u?; \1 < \d+u?; (\+\+\1|\1\+\+)\)", loop), \
                f"{header}: loop without a constant trip count: {loop}"
