"""<p>_check_state_<t> (issue 12 item 2): the generated C and its Python twin
(Reference.check_state) agree on accept / refuse for random, edge and corrupted states of
every shipped spec and format, refuse each member corrupted alone with the code that names
it, and accept every state a step writes from a valid state (so a checkpoint the controller
made is never refused), whatever the inputs."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.controller import Controller, shipped
from codegen.generate import write_texts
from codegen.records import NUMPY_TYPE, hex_field, state_bounds
from codegen.reference import ERR_STATE_BASE
from codegen.toolchain import compile_c

SPECS = ["chain_r3_stable.toml", "chain_r3_paper.toml", "fowt_r3.toml", "fowt_r2_implicit.toml"]  # hosmc.make_gen.SHIPPED
FORMATS = ["f64", "f32", "q"]
DT = {"double": np.float64, "float": np.float32}
TYPE_LIMITS = {"int32_t": (-(2**31), 2**31 - 1), "int64_t": (-(2**63), 2**63 - 1)}

DRIVER = r"""
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "{P}.h"

/* stdin: one state per line, the members' raw bits in hex (header order); stdout: the code
 * check_state returns and the member state_name gives for it ("-" for none). */
int main(void)
{{
    {P}_params_{f}_t p = {P}_default_params_{f};
    {P}_state_{f}_t s;
    char line[4096];
    memset(&s, 0, sizeof s);
    if ({P}_check_state_{f}(NULL, &s) != {PU}_ERR_NULL || {P}_check_state_{f}(&p, NULL) != {PU}_ERR_NULL) {{
        return 3;
    }}
    while (fgets(line, (int)sizeof line, stdin) != NULL) {{
        char *tok = strtok(line, " \n");
        int code;
        const char *name;
{reads}
        code = {P}_check_state_{f}(&p, &s);
        name = {P}_state_name_{f}(code);
        printf("%d %s\n", code, name != NULL ? name : "-");
    }}
    return 0;
}}
"""


def read_member(name: str, ctype: str) -> str:
    u = "uint64_t" if ctype in ("double", "int64_t") else "uint32_t"
    return (f"        {{ {u} u = ({u})strtoull(tok, NULL, 16); memcpy(&s.{name}, &u, sizeof u); "
            f"tok = strtok(NULL, \" \\n\"); }}")


@pytest.fixture(scope="module")
def drivers(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Path]:
    out = {}
    for spec in SPECS:
        ctrl = shipped(spec)
        d = tmp_path_factory.mktemp(Path(spec).stem)
        write_texts(ctrl.texts_for(FORMATS), d)
        for f in FORMATS:
            P = ctrl.name
            reads = "\n".join(read_member(n, t) for n, t in ctrl.reference(f).state_fields())
            src = d / f"check_{f}.c"
            src.write_text(DRIVER.format(P=P, PU=P.upper(), f=f, reads=reads))
            out[spec, f] = compile_c([src, d / f"{P}_{f}.c"], d / f"check_{f}", include=[d])
    return out


def run_c(exe: Path, ctrl: Controller, fmt: str, states: dict[str, np.ndarray]) -> list[tuple[int, str]]:
    fields = ctrl.reference(fmt).state_fields()
    n = len(next(iter(states.values())))
    text = "".join(" ".join(hex_field(states[name][k] if fmt != "q" else int(states[name][k]), t)
                            for name, t in fields) + "\n" for k in range(n))
    res = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    rows = [ln.split() for ln in res.stdout.splitlines()]
    return [(int(c), name) for c, name in rows]


def corruptions(lo: object, hi: object, ctype: str) -> tuple[list[object], list[object]]:
    """(values the check must accept, values it must refuse) for one member."""
    if ctype in DT:
        t = DT[ctype]
        lo_, hi_ = t(lo), t(hi)
        below, above = np.nextafter(lo_, t(-np.inf)), np.nextafter(hi_, t(np.inf))
        mx = np.finfo(t).max
        return [lo_, hi_, t((float(lo_) + float(hi_)) / 2)], [t(np.nan), t(np.inf), t(-np.inf), below, above, mx, -mx]
    tmin, tmax = TYPE_LIMITS[ctype]
    li, hi_i = int(lo), int(hi)  # type: ignore[call-overload]
    bad = [v for v in (li - 1, hi_i + 1, tmin, tmax) if tmin <= v <= tmax and not li <= v <= hi_i]
    return [li, hi_i, (li + hi_i) // 2], bad


def random_states(ctrl: Controller, fmt: str, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Half uniform inside the accepted bounds (valid), half from random raw bits (mostly not)."""
    ref = ctrl.reference(fmt)
    out: dict[str, np.ndarray] = {}
    for m, lo, hi in state_bounds(ctrl.program, fmt, ctrl.q if fmt == "q" else None):
        if fmt == "q":
            tmin, tmax = TYPE_LIMITS[m.ctype]
            inside = [int(rng.integers(int(lo), int(hi), endpoint=True)) for _ in range(n // 2)]
            raw = [int(rng.integers(tmin, tmax, endpoint=True)) for _ in range(n - n // 2)]
            out[m.name] = np.array(inside + raw, dtype=object)
        else:
            t = DT[m.ctype]
            inside = rng.uniform(float(lo), float(hi), n // 2).astype(t)
            bits = rng.integers(0, 2 ** (8 * np.dtype(t).itemsize), n - n // 2, dtype=np.uint64)
            raw = bits.astype(np.uint32 if t is np.float32 else np.uint64).view(t)
            out[m.name] = np.concatenate([inside, raw]).astype(t)
    assert list(out) == [name for name, _ in ref.state_fields()]
    return out


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("fmt", FORMATS)
def test_c_and_python_agree_on_corrupted_states(spec: str, fmt: str, drivers: dict[tuple[str, str], Path]) -> None:
    ctrl = shipped(spec)
    ref = ctrl.reference(fmt)
    base = ref.init_state(1)
    bounds = state_bounds(ctrl.program, fmt, ctrl.q if fmt == "q" else None)
    states, expect = [], []
    for i, (m, lo, hi) in enumerate(bounds):
        good, bad = corruptions(lo, hi, m.ctype)
        for v, want in [(v, 0) for v in good] + [(v, ERR_STATE_BASE - i) for v in bad]:
            s = {k: np.array([int(x) if fmt == "q" else x for x in a], dtype=object if fmt == "q" else a.dtype)
                 for k, a in base.items()}
            s[m.name] = np.array([v], dtype=object if fmt == "q" else s[m.name].dtype)
            states.append(s)
            expect.append(want)
    rng = np.random.default_rng(12)
    rand = random_states(ctrl, fmt, 2000, rng)
    allst = {k: np.concatenate([np.concatenate([s[k] for s in states]), rand[k]]) for k in rand}
    py = ref.check_state(ref.default_params(), allst)
    c = run_c(drivers[spec, fmt], ctrl, fmt, allst)
    assert [code for code, _ in c] == [int(x) for x in py], f"{spec} {fmt}: C and Python disagree"
    # each member corrupted alone is refused with its own code, its in-range values accepted
    assert [int(x) for x in py[:len(expect)]] == expect
    names = [m.name for m, _, _ in bounds]
    for code, name in c:
        assert name == (names[ERR_STATE_BASE - code] if code < 0 else "-")
        assert name == (ref.state_name(code) or "-")
    # the random half inside the bounds is valid, the raw half mostly not: both verdicts occur
    assert (py[len(expect):len(expect) + 1000] == 0).all()
    assert (py[len(expect) + 1000:] < 0).sum() > 900


def bad_inputs(ctrl: Controller, fmt: str, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Inputs of every kind: in range, beyond it, NaN, Inf, huge, raw int32 extremes (q)."""
    out = {}
    for v in ctrl.program.inputs:
        if fmt == "q":
            f = ctrl.q.plan.var_frac[v.name]
            x = rng.uniform(v.lo, v.hi, n) * 2.0**f
            raw = rng.integers(-(2**31), 2**31 - 1, n, endpoint=True)
            pick = rng.integers(0, 4, n)
            col = np.where(pick == 0, raw, np.where(pick == 1, np.int64(-(2**31)), np.where(pick == 2, 2**31 - 1, x)))
            out[v.name] = np.where(rng.random(n) < 0.6, x.astype(np.int64), col.astype(np.int64))
        else:
            t = NUMPY_TYPE[fmt]
            x = rng.uniform(v.lo - 0.2 * (v.hi - v.lo), v.hi + 0.2 * (v.hi - v.lo), n)
            special = np.array([np.nan, np.inf, -np.inf, 1e30, -1e30, v.lo, v.hi])[rng.integers(0, 7, n)]
            out[v.name] = np.where(rng.random(n) < 0.8, x, special).astype(t)
    return out


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("fmt", FORMATS)
def test_every_state_a_step_writes_passes(spec: str, fmt: str, drivers: dict[tuple[str, str], Path]) -> None:
    """Closure: from any state check_state accepts (random, at its bounds), one step with any
    input gives a state it accepts again; so does a trajectory from init. Both in C."""
    ctrl = shipped(spec)
    ref = ctrl.reference(fmt)
    params = ref.default_params()
    rng = np.random.default_rng(7)
    n = 1500
    st = random_states(ctrl, fmt, 2 * n, rng)
    st = {k: (np.array([int(x) for x in a[:n]], dtype=np.int64) if fmt == "q" else a[:n]) for k, a in st.items()}
    edges = {}
    for m, lo, hi in state_bounds(ctrl.program, fmt, ctrl.q if fmt == "q" else None):
        side = np.where(rng.random(n) < 0.5, lo, hi)
        edges[m.name] = (side.astype(np.int64) if fmt == "q" else side.astype(st[m.name].dtype))
    start = {k: np.concatenate([st[k], edges[k]]) for k in st}
    assert (ref.check_state(params, start) == 0).all()
    _, after = ref.step(params, start, bad_inputs(ctrl, fmt, 2 * n, rng))
    traj = ref.init_state(200)
    seen = []
    for k in range(150):
        _, traj = ref.step(params, traj, bad_inputs(ctrl, fmt, 200, rng))
        if k % 10 == 9:
            seen.append(traj)
    written = {k: np.concatenate([after[k], *(s[k] for s in seen)]) for k in after}
    py = ref.check_state(params, written)
    bad = np.flatnonzero(py != 0)
    assert bad.size == 0, f"{spec} {fmt}: a step wrote a state check_state refuses: " \
        f"{ref.state_name(int(py[bad[0]]))} = {written[ref.state_name(int(py[bad[0]]))][bad[0]]!r}"
    c = run_c(drivers[spec, fmt], ctrl, fmt, written)
    assert all(code == 0 for code, _ in c)


@pytest.mark.parametrize("fmt", FORMATS)
def test_fuzz_step_harness_turns_its_restored_state_tier_on(fmt: str) -> None:
    """tests/fuzz/run.py finds the check_state prototype in the committed header (so fuzz_step.c
    hands raw restored states to it), and the C refuses the corpus' poisoned state and accepts
    its edge state (both built by tests/fuzz/make_corpus.py from the spec JSON)."""
    from codegen.controller import DEFAULT_FOWT_SPEC
    from codegen.native import GeneratedLaw
    from tests.fuzz import make_corpus
    from tests.fuzz import run as fuzz

    ranges = fuzz.ranges_header(fuzz.GEN, fuzz.STEP_FOLDER)
    assert f"#define FUZZ_HAVE_CHECK_STATE_{fmt.upper()} 1" in ranges
    law = GeneratedLaw(shipped(DEFAULT_FOWT_SPEC), fmt, "c")
    for blob, refused in ((make_corpus.poisoned_state(fmt), True), (make_corpus.edge_state(fmt), False)):
        law.load_state(blob[:ctypes_size(law)])
        assert (law.check_state() != 0) is refused, (fmt, refused, law.state_name(law.check_state()))


def ctypes_size(law: object) -> int:
    import ctypes

    return ctypes.sizeof(law.c_state)  # type: ignore[attr-defined]


def hosmc(*args: str, stdin: str = "") -> subprocess.CompletedProcess[str]:
    import sys

    return subprocess.run([sys.executable, "-m", "hosmc.cli", *args], input=stdin, capture_output=True, text=True)


@pytest.mark.parametrize("fmt", FORMATS)
def test_replay_restores_a_checked_state(fmt: str) -> None:
    """`hosmc replay` (both impls): a `state` record (the state part of an output record)
    resumes the trajectory exactly where it was; the same record with a member corrupted is
    refused with one line naming it, exit 2, no traceback. C == Python."""
    from codegen.replay import encode_inputs
    from codegen.spec import shipped_spec

    spec_name = "fowt_r3.toml"  # a network (int64 weights in q, Kahan companions in float)
    ctrl = shipped(spec_name)
    spec = str(shipped_spec(spec_name))
    gen = str(Path(__file__).resolve().parents[1] / "generated_c" / "fowt_r3")  # committed, current (check-gen)

    def replay(impl: str, stdin: str) -> subprocess.CompletedProcess[str]:
        extra = ["--gen-dir", gen] if impl == "c" else []
        return hosmc("replay", "--spec", spec, "--format", fmt, "--impl", impl, *extra, stdin=stdin)

    rng = np.random.default_rng(3)
    ins = bad_inputs(ctrl, fmt, 40, rng)
    rows = np.stack([ins[v.name] for v in ctrl.program.inputs], axis=1)
    text = encode_inputs(ctrl, fmt, rows)
    lines = text.splitlines(keepends=True)
    n_out = len(ctrl.fields(fmt)) - len(ctrl.reference(fmt).state_fields()) - len(ctrl.program.inputs)
    whole = {impl: replay(impl, text) for impl in ("python", "c")}
    assert all(r.returncode == 0 for r in whole.values()), {k: r.stderr for k, r in whole.items()}
    assert whole["python"].stdout == whole["c"].stdout
    out = whole["c"].stdout.splitlines()
    saved = " ".join(out[19].split()[n_out:])  # the state after record 20
    resumed = "state " + saved + "\n" + "".join(lines[20:])
    for impl in ("python", "c"):
        r = replay(impl, resumed)
        assert r.returncode == 0, r.stderr
        assert r.stdout.splitlines() == out[20:], impl  # resumes bit for bit
    fields = saved.split()
    names = [n for n, _ in ctrl.reference(fmt).state_fields()]
    i = names.index("w2")
    fields[i] = "7fffffffffffffff" if fmt != "f32" else "7fc00000"  # q: INT64_MAX; f64: a NaN; f32: NaN
    bad = "".join(lines[:5]) + "state " + " ".join(fields) + "\n" + "".join(lines[5:])
    for impl in ("python", "c"):
        r = replay(impl, bad)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "line 6" in r.stderr, r.stderr
        assert "restored state refused: w2 is not finite or outside its declared range" in r.stderr, r.stderr
        assert r.stdout.splitlines() == out[:5]  # the records before it ran
