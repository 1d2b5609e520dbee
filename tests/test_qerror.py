"""Fixed point chosen by error (issue 12 item 3): every output within its stated bound against
the exact law (tests/exact_law.py, mpmath) in every format; the paper scenario open loop (q and
f32 against f64, same inputs); no numeric or fault flag in normal operation; outputs cannot
saturate; the bounds are in the header and in `--describe`.

Quick versions run in `make test` (3000 random and 1000 near-manifold points per spec); the
`full` ones use 10^5 and 10^4 (`make test-bounds-full`, about 20 minutes under load)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import mpmath
import numpy as np
import pytest
import sympy as sp

from codegen.controller import shipped
from codegen.derive import SignedPow, derive
from codegen.qbounds import saturation_sites
from codegen.qerror import error_line, error_plan, stated
from codegen.ranges import analyse
from exact_law import evaluate
from qerror_check import NEAR_POINTS, measure, random_points, table

CHAIN = ("chain_r3_stable.toml", "chain_r3_paper.toml")
FOWT = ("fowt_r3.toml", "fowt_r2_implicit.toml")
#: checked at the quick sizes only: its law's Illinois solve is bounded by the clamp (the width of
#: [-l_3, l_3]), what 10^5 points would only confirm
QUICK_ONLY = ("chain_r3_implicit.toml",)
SHIPPED = sorted(p.name for p in (Path(__file__).resolve().parents[1] / "codegen" / "specs").glob("*.toml"))
NUMERIC_FLAGS = ("Q_SAT", "IN_BAD", "IN_CLAMP", "IN_FAULT", "EST_SAT", "PSI_SAT", "W_SAT")


def _check(spec: str, n: int, seed: int, near: bool) -> None:
    ctrl = shipped(spec)
    if not near:
        _check_points(ctrl, spec, random_points(ctrl, n, seed), near)
        return
    sets = NEAR_POINTS[ctrl.spec.kind]  # the FOWT: next to the differentiator's manifold, and to the law's
    for j, points in enumerate(sets):
        _check_points(ctrl, spec, points(ctrl, n // len(sets), seed + j), near)


def _check_points(ctrl: Any, spec: str, pts: Any, near: bool) -> None:
    rows = measure(ctrl, *pts)
    bad = [r for r in rows if r.measured > r.stated]
    assert not bad, f"{spec}: outputs beyond their stated bound\n" + table(bad)
    assert all(r.flagged == 0 for r in rows), f"{spec}: an internal narrowing saturated\n" + table(rows)
    # an output without decisions is checked everywhere; one with decisions where they go as in
    # the law: near the manifold that may be nowhere (the decision is the point), at random
    # points most of them (the chain's f32 u0: 99 %)
    ep = {fmt: error_plan(ctrl.program_for(fmt), ctrl.q, fmt) for fmt in ("f64", "f32", "q")}
    for r in rows:
        free = not ep[r.fmt].output(ctrl.program_for(r.fmt), r.output)[1]
        need = r.total if free else 0 if near else r.total // 10
        assert r.checked >= need, f"{spec}: {r.output} {r.fmt} checked at {r.checked} of {r.total} points"


@pytest.mark.parametrize("spec", CHAIN + FOWT + QUICK_ONLY)
def test_outputs_within_their_bounds_random(spec):
    _check(spec, 3_000, 1, near=False)


@pytest.mark.parametrize("spec", CHAIN + FOWT + QUICK_ONLY)
def test_outputs_within_their_bounds_near_manifold(spec):
    _check(spec, 1_000, 2, near=True)


#: outputs whose propagated bound exceeds their range's width, though finite: the paper law's
#: f32 psi_r (18600 against [-8192, 8192]: the Hölder bounds of its signed powers at the top of
#: the declared state ranges, not the implicit code; docs/fixed_point.md)
WIDER_THAN_RANGE = {("fowt_r3.toml", "f32", "psi_r")}


@pytest.mark.parametrize("spec", SHIPPED)
def test_every_output_has_a_finite_bound_within_its_range(spec):
    """Issue 12 item 3: no output of a shipped spec states an infinite bound, nor (but for
    WIDER_THAN_RANGE) one wider than its range, as the header states both (the implicit laws
    stated inf before the dead zone's case split and the quadratic root's rule in
    codegen.qerror)."""
    ctrl = shipped(spec)
    for fmt in ("f64", "f32", "q"):
        p = ctrl.program_for(fmt)
        ep = error_plan(p, ctrl.q, fmt)
        iv = ctrl.q.plan.intervals if fmt == "q" else analyse(p)  # the ranges the header states
        for v, i in p.outputs:
            e = stated(ep.err[i])
            assert math.isfinite(e), (spec, fmt, v.name)
            wide = e > iv[i].hi - iv[i].lo
            assert wide == ((spec, fmt, v.name) in WIDER_THAN_RANGE), (spec, fmt, v.name, e, iv[i])


def test_the_default_law_pitch_bounds():
    """The default law's pitch command: stated bounds far below 0.01 deg in every format
    (f64 1.25e-12, f32 7.12e-4, q 1.18e-4 deg: f32 from the speed low-pass's rounding, 2e-5 rpm,
    that the dead zone's finite difference divides by h; q from the law's x^2 in Q12)."""
    ctrl = shipped("fowt_r2_implicit.toml")
    want = {"f64": 1e-11, "f32": 1e-3, "q": 2e-4}
    for fmt, top in want.items():
        p = ctrl.program_for(fmt)
        e, _ = error_plan(p, ctrl.q, fmt).output(p, "pitch_cmd")
        assert e <= top, (fmt, e)


@pytest.mark.full
@pytest.mark.parametrize("spec", CHAIN + FOWT)
def test_outputs_within_their_bounds_1e5(spec):
    _check(spec, 100_000, 3, near=False)
    _check(spec, 10_000, 4, near=True)


def test_the_exact_law_is_the_derivation():
    """The oracle executes the op list; at the issue's near-manifold point its sw equals SymPy's
    switching argument evaluated at 30 digits (an independent path)."""
    ctrl = shipped("chain_r3_stable.toml")
    d = derive(3)
    s = (-2.23e-6, 2.57e-4, -6.2e-4)
    ins = {f"sigma{i + 1}": np.array([x]) for i, x in enumerate(s)}
    st = {v.name: np.zeros(1) for v in ctrl.program.states}
    val, _ = evaluate(ctrl.program, ins, st)
    sw = val[dict((v.name, i) for v, i in ctrl.program.outputs)["sw"]][0]
    expr = d.switching_argument.replace(SignedPow, lambda x, a: sp.sign(x) * sp.Abs(x) ** a)
    sub = {**{g: sp.Float(v, 30) for g, v in zip(d.gains, ctrl.spec.controller.gains)},
           **{sym: sp.Float(x, 30) for sym, x in zip(d.sigma, s)}}
    ref = mpmath.mpf(str(sp.N(expr.subs(sub), 30)))
    assert abs(sw - ref) < 1e-25 * max(1, abs(ref))


def test_the_cube_root_weak_spot_is_bounded():
    """The issue's point: q's sw is off by about 2e-3 there; the stated bound covers it, and the
    sign decision (u0) is stated as exact only farther from the surface than that bound."""
    ctrl = shipped("chain_r3_stable.toml")
    p, q = ctrl.program, ctrl.q
    ep = error_plan(p, q, "q")
    e_sw, _ = ep.output(p, "sw")
    raw = {f"sigma{i + 1}": np.array([round(x * 2.0 ** q.plan.var_frac[f"sigma{i + 1}"])])
           for i, x in enumerate((-2.23e-6, 2.57e-4, -6.2e-4))}
    ref = ctrl.reference("q")
    out, _ = ref.step(ref.default_params(), ref.init_state(1), raw)
    sw = out["sw"][0] * 2.0 ** -ctrl.output_frac("sw")
    val, _ = evaluate(p, {k: v * 2.0 ** -q.plan.var_frac[k] for k, v in raw.items()},
                      {v.name: np.zeros(1) for v in p.states})
    exact = float(val[dict((v.name, i) for v, i in p.outputs)["sw"]][0])
    assert abs(sw - exact) > 1e-3  # the weak spot is real
    assert abs(sw - exact) <= e_sw
    _, dep = ep.output(p, "u0")
    assert max(ep.margin[i] for i in dep if p.ops[i].kind == "sgn") >= abs(sw - exact)


@pytest.mark.parametrize("spec", CHAIN + FOWT + ("chain_r3_implicit.toml", "fowt_r2_implicit.toml"))
def test_no_output_can_saturate(spec):
    """Q_SAT means an internal narrowing: no output's narrowing keeps a range check."""
    ctrl = shipped(spec)
    outs = {i for _, i in ctrl.program.outputs}
    checked = [o.id for o, b in zip(ctrl.program.ops, ctrl.q.bounds) if o.id in outs
               and any(b[k].sat for k in ("n", "na", "nb") if k in b)]
    assert checked == []
    assert saturation_sites(ctrl.program, ctrl.q.bounds)["checked_narrowings"] <= 2


@pytest.mark.parametrize("fmt", ["f64", "f32", "q"])
def test_bounds_in_the_header_and_describe(fmt):
    ctrl = shipped("fowt_r3.toml")
    p = ctrl.program_for(fmt)
    ep = error_plan(p, ctrl.q, fmt)
    members = {m.name: m.doc for m in ctrl.emitter(fmt).output_members()}
    header = ctrl.texts[f"{ctrl.name}.h"]
    for v, _ in p.outputs:
        line = error_line(p, ep, v.name)
        assert line in members[v.name] and line in header
    res = subprocess.run([sys.executable, "-m", "hosmc.cli", "replay", "--spec", "codegen/specs/fowt_r3.toml",
                          "--format", fmt, "--describe"], capture_output=True, text=True, check=True)
    fields = {f["name"]: f for f in json.loads(res.stdout)["fields"] if f["role"] == "output" and f["name"] != "flags"}
    for v, i in p.outputs:
        assert ep.err[i] <= fields[v.name]["error_bound"] <= ep.err[i] * 1.01 + 1e-300


@pytest.mark.slow
def test_paper_scenario_open_loop_f32_within_0p01_deg_and_no_numeric_flag():
    from paper_open_loop import flag_counts, open_loop

    ol = open_loop("fowt_r3.toml")
    ctrl = shipped("fowt_r3.toml")
    ref = ol.outputs["f64"]["pitch_cmd"]
    assert len(ref) == 60_000
    assert np.max(np.abs(ol.outputs["f32"]["pitch_cmd"] - ref)) <= 0.01
    for fmt in ("f64", "f32", "q"):
        counts = flag_counts(ctrl, ol.outputs[fmt]["flags"])
        assert not set(counts) & set(NUMERIC_FLAGS), (fmt, counts)


@pytest.mark.slow
def test_paper_scenario_open_loop_q_within_0p01_deg():
    """The paper's law in q against f64, same inputs: within 0.01 deg at every sample of the
    600 s (measured 0.0023 deg at t = 315.89 s). It took the stops as a rate window (a stop
    decided by a comparison moved the actuator inverse's 5 deg jump by a sample: 5.64 deg), the
    reference's rounding kept in beta_lo, the rate step as one product (Q28) and weight_limit 50
    (u in Q23, was Q19); `python tests/paper_open_loop.py fowt_r3.toml --decisions` lists what
    q still decides otherwise than f64."""
    from paper_open_loop import open_loop

    ol = open_loop("fowt_r3.toml")
    ref = ol.outputs["f64"]["pitch_cmd"]
    assert len(ref) == 60_000
    assert np.max(np.abs(ol.outputs["q"]["pitch_cmd"] - ref)) <= 0.01


@pytest.mark.slow
def test_paper_scenario_region3_no_flag_at_all():
    """The region-3 law (fowt_r2_implicit.toml): not one flag in 600 s, in any format."""
    from paper_open_loop import flag_counts, open_loop

    ol = open_loop("fowt_r2_implicit.toml")
    ctrl = shipped("fowt_r2_implicit.toml")
    for fmt in ("f64", "f32", "q"):
        assert flag_counts(ctrl, ol.outputs[fmt]["flags"]) == {}, fmt


@pytest.mark.slow
def test_paper_scenario_region3_q_within_0p01_deg():
    """The default law (fowt_r2_implicit.toml) in q against f64, same inputs: within 0.01 deg at
    every sample of the 600 s (measured 0.0073 deg at t = 158.81 s: the speed low-pass's output
    rounded in Q23 each step, its bias amplified by the filter's 1 / (1 + a1 + a0) ~ 650, 1.5e-5
    rpm in e, integrated by the pitch reference)."""
    from paper_open_loop import open_loop

    ol = open_loop("fowt_r2_implicit.toml")
    ref = ol.outputs["f64"]["pitch_cmd"]
    assert len(ref) == 60_000
    assert np.max(np.abs(ol.outputs["q"]["pitch_cmd"] - ref)) <= 0.01


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="region 3 in f32: 0.157 deg at t = 159.38 s: the speed low-pass's states "
                   "near 12 rpm have an ulp of 9.5e-7 rpm, whose rounding its poles near 1 amplify by "
                   "1 / (1 + a1 + a0) ~ 650, and the open-loop pitch reference integrates the error in e")
def test_paper_scenario_region3_f32_within_0p01_deg():
    from paper_open_loop import open_loop

    ol = open_loop("fowt_r2_implicit.toml")
    ref = ol.outputs["f64"]["pitch_cmd"]
    assert np.max(np.abs(ol.outputs["f32"]["pitch_cmd"] - ref)) <= 0.01
