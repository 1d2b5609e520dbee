"""Why float32 weights are Kahan-compensated sums and float64 ones are plain: measured drift.

Run: ``python -m tools.weight_drift [--steps 1000000] [--spec chain_r3_stable.toml]``.

The weight update w <- clamp(w + g h, +-weight_limit) adds an increment that depends on the
inputs only (g = Ts eta psi_r and h_j come from sigma, never from a weight), so each weight is
a clamped running sum of a sequence the reference can compute for every sample at once: one
step from a zero state per lane, on the bench trajectory (``bench.run.chain_inputs``, sigma in
[-2, 2]), gives the increment of each sample as the format computes it. The tool then sums
that sequence four ways and compares with the exact clamped sum (Python integers on the
increments' common binary scale, the clamp applied exactly): plain and Kahan-compensated, in
float64 and in float32, each rounding as the C does (``codegen.reference``'s two rules).
It prints, per format and rule, the largest |w - exact| over the run in units of the ulp of
the weight's bound (``weight_limit``) and relative to the largest |w|.
"""

from __future__ import annotations

import argparse
import sys
from fractions import Fraction

import numpy as np

RULES = ("plain", "kahan")


def increments(spec: str, fmt: str, steps: int) -> tuple[np.ndarray, float]:
    """(steps, m) increments g h per sample and weight as `fmt` computes them, and the limit."""
    from bench.run import chain_inputs
    from codegen.controller import shipped

    ctrl = shipped(spec)
    ref = ctrl.reference(fmt)
    dt = np.float64 if fmt == "f64" else np.float32
    data = chain_inputs(steps)
    ins = {v.name: data[:, j].astype(dt) for j, v in enumerate(ctrl.program.inputs)}
    _, st = ref.step(ref.default_params(), ref.init_state(steps), ins)
    weights = [v.name for v in ctrl.program.states if v.wide]
    lim = float(ref.default_params()["weight_limit"])
    # from w = 0 (and c = 0) the new weight is the increment exactly (unless it is clamped)
    return np.stack([st[w] for w in weights], axis=1), lim


def _exact(inc: np.ndarray, lim: float) -> np.ndarray:
    """The exact clamped running sum of each column, as floats (rounded at the end only)."""
    scale = max(1 - int(np.frexp(np.min(np.abs(inc[inc != 0])))[1]) + 60, 0)  # every increment an integer
    k = 1 << scale
    L = int(Fraction(lim) * k)
    out = np.empty(inc.shape, dtype=np.float64)
    for j in range(inc.shape[1]):
        s = 0
        col = [int(Fraction(float(x)) * k) for x in inc[:, j]]
        for i, x in enumerate(col):
            s = min(max(s + x, -L), L)
            out[i, j] = s / k
    return out


def _run(inc: np.ndarray, lim: float, dt: type, rule: str) -> np.ndarray:
    """The C's accumulation (codegen.reference, acc_add), per sample, all weights at once."""
    w = np.zeros(inc.shape[1], dtype=dt)
    c = np.zeros_like(w)
    lim_, out = dt(lim), np.empty(inc.shape, dtype=np.float64)
    for i in range(inc.shape[0]):
        y = inc[i] - c
        t = w + y
        if rule == "kahan":
            c = (t - w) - y
        hit = (t > lim_) | (t < -lim_)
        t = np.where(t > lim_, lim_, np.where(t < -lim_, -lim_, t))
        c = np.where(hit, dt(0), c)
        w = t
        out[i] = w
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tools.weight_drift", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--spec", default="chain_r3_stable.toml")
    args = ap.parse_args(argv)
    print(f"{args.spec}, {args.steps} samples of the bench trajectory; |w - exact| over the run")
    print("| format | sum | max |w - exact| | in ulp of weight_limit | / max |w| | max |w| | median |g h| |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for fmt, dt in (("f64", np.float64), ("f32", np.float32)):
        inc, lim = increments(args.spec, fmt, args.steps)
        ex = _exact(inc, lim)
        ulp = float(np.spacing(dt(lim)))
        for rule in RULES:
            got = _run(inc, lim, dt, rule)
            err = float(np.max(np.abs(got - ex)))
            top = float(np.max(np.abs(ex)))
            med = float(np.median(np.abs(inc)))
            print(f"| {fmt} | {rule} | {err:.3g} | {err / ulp:.3g} | {err / top:.3g} | {top:.4g} | {med:.3g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
