"""Measure every output of a controller in every format against the exact law (tests/exact_law.py)
and compare with the bounds of codegen.qerror: shared by tests/test_qerror.py and by
`python tests/qerror_check.py SPEC N` (prints the table of stated vs measured bounds)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any
import numpy as np

from codegen.controller import Controller, shipped
from codegen.qerror import error_plan
from codegen.records import FORMATS

from exact_law import evaluate, exact_value


@dataclass
class Row:
    output: str
    fmt: str
    stated: float
    measured: float
    checked: int  # points where every decision of the output is certain
    total: int
    flagged: int  # points dropped because an internal narrowing saturated (Q_SAT)


def _states(ctrl: Controller, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    p = ctrl.program
    st: dict[str, np.ndarray] = {}
    for v in p.states:
        f = ctrl.q.plan.var_frac[v.name]
        if v.name == "started":
            x = (rng.random(n) < 0.9).astype(np.float64)
        elif v.name == "bad_count":
            x = np.zeros(n)
        else:
            x = rng.uniform(v.lo, v.hi, n)
        st[v.name] = exact_value(x, f)
    return st


def random_points(ctrl: Controller, n: int, seed: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Inputs uniform in their declared ranges, states uniform in their bounds."""
    rng = np.random.default_rng(seed)
    ins = {v.name: exact_value(rng.uniform(v.lo, v.hi, n), ctrl.q.plan.var_frac[v.name]) for v in ctrl.program.inputs}
    return ins, _states(ctrl, n, rng)


def near_manifold_points(ctrl: Controller, n: int, seed: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Chain: sigma near the inner manifold l1^(3/2) sigma1 + [sigma2]^(3/2) = 0 and the outer one
    sw = 0 (log-uniform scales 1e-6..1 and relative offsets 1e-9..1e-2)."""
    rng = np.random.default_rng(seed)
    p = ctrl.program
    ins, st = random_points(ctrl, n, seed + 1)
    names = [v.name for v in p.inputs]
    if names[:3] != ["sigma1", "sigma2", "sigma3"]:
        raise ValueError("near-manifold points are defined for the chain controller (inputs sigma1..3)")
    l1, l2 = ctrl.spec.controller.gains[:2]
    s2 = rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-6, 0.5, n)
    psi_off = rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-9, -2, n)
    s1 = -(np.sign(s2) * np.abs(s2) ** 1.5) / l1**1.5 * (1 + psi_off)
    f = ctrl.q.plan.var_frac
    s1 = exact_value(s1, f["sigma1"])
    s2 = exact_value(s2, f["sigma2"])
    psi2 = np.sign(s2) * np.abs(s2) ** 1.5 + l1**1.5 * s1
    s3 = -l2 * np.cbrt(psi2) + rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-9, -2, n)
    ins.update(sigma1=s1, sigma2=s2, sigma3=exact_value(s3, f["sigma3"]))
    return ins, st


def differentiator_manifold_points(ctrl: Controller, n: int, seed: int
                                   ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """FOWT: the differentiator near its switching manifold z0 = e (where [z0 - e]^(1/3)
    amplifies every error: the weak spot of the q differentiator), z1, z2 small (|.| <= 1)."""
    rng = np.random.default_rng(seed)
    ins, st = random_points(ctrl, n, seed + 1)
    fw = ctrl.spec.fowt
    if fw is None:
        raise ValueError("differentiator-manifold points are defined for the [fowt] controller")
    f = ctrl.q.plan.var_frac
    e = ins["rotor_speed"] - fw.rated_rotor_speed * (1 - fw.k_y * ins["platform_pitch_rate"])
    off = rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-9, -2, n)
    st["z0"] = exact_value(np.clip(e + off, -fw.estimate_max[0], fw.estimate_max[0]), f["z0"])
    for i in (1, 2):
        st[f"z{i}"] = exact_value(rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-6, 0, n), f[f"z{i}"])
    st["started"] = np.ones(n)
    return ins, st


def fowt_law_manifold_points(ctrl: Controller, n: int, seed: int
                             ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """FOWT: states whose sigma (after the differentiator step) lies near the law's inner
    manifold l1^(3/2) sigma1 + [sigma2]^(3/2) = 0 and near sw = 0: target sigma chosen as for the
    chain, the states z found by iterating z <- z + (target - sigma(z)) / (c T^i) on the f64
    reference."""
    rng = np.random.default_rng(seed)
    ins, st = random_points(ctrl, n, seed + 1)
    fw = ctrl.spec.fowt
    assert fw is not None
    l1, l2 = ctrl.spec.controller.gains[:2]
    s2 = rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-5, 0.5, n)
    s1 = -(np.sign(s2) * np.abs(s2) ** 1.5) / l1**1.5 * (1 + rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-9, -2, n))
    psi2 = np.sign(s2) * np.abs(s2) ** 1.5 + l1**1.5 * s1
    s3 = -l2 * np.cbrt(psi2) + rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-7, -1, n)
    target = [s1, s2, s3]
    gain = [fw.sigma_gain * fw.time_scale**i for i in range(3)]
    st["started"] = np.ones(n)
    for i in range(3):
        st[f"z{i}"] = target[i] / gain[i]
    ref = ctrl.reference("f64")
    f = ctrl.q.plan.var_frac
    for _ in range(12):
        fst = ref.init_state(n)
        fst.update({k: np.asarray(v, dtype=np.float64) for k, v in st.items()})
        out, _ = ref.step(ref.default_params(), fst, {k: np.asarray(v) for k, v in ins.items()})
        for i in range(3):
            z = st[f"z{i}"] + (target[i] - out[f"sigma{i + 1}"]) / gain[i]
            st[f"z{i}"] = np.clip(z, -fw.estimate_max[i], fw.estimate_max[i])
    for i in range(3):
        st[f"z{i}"] = exact_value(st[f"z{i}"], f[f"z{i}"])
    return ins, st


def dead_zone_points(ctrl: Controller, n: int, seed: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Region 3 (implicit differentiator, order 1): states whose c = z0 + h z1 - e lies at the
    dead zone's edges |c| = h^2 k_1 (relative offsets 1e-9..1e-2) or inside it (where zeta_1'
    = (e - z0) / h is a finite difference), z1 uniform, e from the f64 reference."""
    rng = np.random.default_rng(seed)
    ins, st = random_points(ctrl, n, seed + 1)
    df, h = ctrl.spec.differentiator, ctrl.spec.controller.sample_time
    assert df is not None and ctrl.spec.order == 2
    dead = h * h * df.kappa[1] * df.lipschitz
    st["started"] = np.ones(n)
    ref = ctrl.reference("f64")
    fst = ref.init_state(n)
    fst.update({k: np.asarray(v, dtype=np.float64) for k, v in st.items()})
    out, _ = ref.step(ref.default_params(), fst, {k: np.asarray(v) for k, v in ins.items()})
    edge = rng.choice([-1, 1], n) * dead * (1 + rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-9, -2, n))
    c = np.where(rng.random(n) < 0.5, edge, rng.uniform(-dead, dead, n))
    z1 = rng.uniform(-1, 1, n)
    f = ctrl.q.plan.var_frac
    st["z1"] = exact_value(z1, f["z1"])
    st["z0"] = exact_value(np.clip(out["e"] - h * st["z1"] + c, -df.estimate_max[0], df.estimate_max[0]), f["z0"])
    return ins, st


def _to_format(x: np.ndarray, fmt: str, frac: int, wide: bool = False) -> np.ndarray:
    if fmt == "q":
        return np.round(x * 2.0**frac).astype(np.int64)
    return x.astype(np.float64 if fmt == "f64" else np.float32)


def measure(ctrl: Controller, ins: dict[str, np.ndarray], st: dict[str, np.ndarray],
            formats: tuple[str, ...] = FORMATS) -> list[Row]:
    rows: list[Row] = []
    n = len(next(iter(ins.values())))
    sat = 1 << 31
    law: dict[int, Any] = {}  # the exact law of each op list (the floats' may differ from q's)
    for fmt in formats:
        p = ctrl.program_for(fmt)
        if id(p) not in law:
            law[id(p)] = evaluate(p, ins, st)
        exact, margins = law[id(p)]
        ref = ctrl.reference(fmt)
        ep = error_plan(p, ctrl.q, fmt)
        frac = ctrl.q.plan.var_frac
        fin = {k: _to_format(v, fmt, frac[k]) for k, v in ins.items()}
        fst = ref.init_state(n)
        for v in p.states:
            fst[v.name] = _to_format(st[v.name], fmt, ctrl.q.acc_frac[v.name] if (fmt == "q" and v.wide) else frac[v.name])
        out, _ = ref.step(ref.default_params(), fst, fin)
        okq = (out["flags"] & sat) == 0 if fmt == "q" else np.ones(n, dtype=bool)
        for v, i in p.outputs:
            y = out[v.name].astype(np.float64)
            if fmt == "q":
                y = y * 2.0 ** -ctrl.q.plan.op_frac[i]
            ex = exact[i].astype(np.float64) if exact[i].dtype == object else exact[i].astype(np.float64)
            certain = okq.copy()
            for d in ep.deps[i]:
                certain &= margins[d] > ep.margin[d]
            diff = np.abs(y - ex)
            # the float64 conversion of the exact value rounds: half an ulp of it is not the format's
            diff = np.maximum(diff - np.abs(ex) * 2.0**-53, 0.0)
            rows.append(Row(v.name, fmt, ep.err[i], float(diff[certain].max()) if certain.any() else 0.0,
                            int(certain.sum()), n, int((~okq).sum())))
    return rows


def table(rows: list[Row]) -> str:
    lines = ["| output | format | stated bound | measured max | ratio | points checked / total | Q_SAT |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        ratio = r.measured / r.stated if r.stated > 0 else 0.0
        lines.append(f"| {r.output} | {r.fmt} | {r.stated:.3g} | {r.measured:.3g} | {ratio:.2f} | "
                     f"{r.checked} / {r.total} | {r.flagged} |")
    return "\n".join(lines)


#: the near-manifold point sets of each kind of controller
NEAR_POINTS = {"chain": [near_manifold_points], "fowt": [differentiator_manifold_points, fowt_law_manifold_points],
               "region3": [dead_zone_points]}


def main(argv: list[str]) -> int:
    spec, n = argv[0], int(argv[1]) if len(argv) > 1 else 2000
    ctrl = shipped(spec)
    rows = measure(ctrl, *random_points(ctrl, n, 1))
    print(f"## {spec}: {n} random points\n\n" + table(rows))
    sets = NEAR_POINTS[ctrl.spec.kind]
    for near in sets:
        rows = measure(ctrl, *near(ctrl, n // 10 or 1, 2))
        print(f"\n## {spec}: {n // 10} near-manifold points ({near.__name__})\n\n" + table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
