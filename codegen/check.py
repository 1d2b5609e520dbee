"""`hosmc check`: does a spec stabilise the undisturbed normalised chain sigma_r' = u?

Closed loop at the spec's sample time: the law (u0 - w^T h, with the spec's adaptation) is
evaluated once per sample and held (zero-order hold); the chain is integrated by RK4 substeps.
Initial states are spread over the homogeneous unit sphere sum |sigma_i|^(2/w_i) = 1
(weights w_i = r - i + 1). A sampled check of Hong's V0 along the nominal vector field is
reported beside it: V0 is a conservative certificate (review 2.5), so it informs, the
simulation decides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from .derive import AdaptiveLaw, Derivation, adaptive_law, derive, numpy_function, substitute_gains
from .spec import Spec


@dataclass(frozen=True)
class Run:
    sigma0: tuple[float, ...]
    final_norm: float
    tail_max_norm: float
    converged: bool


@dataclass(frozen=True)
class CheckResult:
    runs: tuple[Run, ...]
    threshold: float
    duration: float
    v0_max_rate: float  # max over samples of (dV0/dt) / V0 off the switching surface
    v0_positive_fraction: float

    @property
    def converged(self) -> bool:
        return all(r.converged for r in self.runs)


def homogeneous_norm(sigma: np.ndarray, weights: tuple[int, ...]) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    return np.sqrt(np.sum(np.abs(sigma) ** (2.0 / w), axis=-1))


def sphere_points(r: int, n: int, weights: tuple[int, ...], seed: int = 0) -> np.ndarray:
    """n points with homogeneous norm 1: the 2r axis points first, then seeded random ones."""
    rng = np.random.default_rng(seed)
    axes = np.vstack([np.eye(r), -np.eye(r)])
    d = rng.normal(size=(max(n - len(axes), 0), r))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = np.vstack([axes, d])[:n]
    return np.sign(d) * np.abs(d) ** np.asarray(weights, dtype=float)


class ChainLaw:
    """float64 evaluation of the derived law for a batch of states (independent path: lambdify)."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.d: Derivation = derive(spec.order)
        self.law: AdaptiveLaw = adaptive_law(self.d, spec.rbfnn.centers, spec.rbfnn.widths, spec.controller.dv_form)
        g = spec.controller.gains
        sub = lambda e: substitute_gains(self.d, e, g)  # noqa: E731
        args = list(self.d.sigma)
        self.sw = numpy_function(args, sub(self.d.switching_argument))
        dv = self.d.psi_r if spec.controller.dv_form == "psi" else self.d.dV0_dsigma_r
        self.dv = numpy_function(args, sub(dv))
        self.h = [numpy_function(args, hj) for hj in self.law.h]
        self.lr = g[-1]

    def basis(self, sigma: np.ndarray) -> np.ndarray:
        cols = [np.broadcast_to(hj(*sigma.T), sigma.shape[:1]) for hj in self.h]
        return np.stack(cols, axis=-1)

    def step(self, sigma: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u for each state and the updated weights (forward Euler, u uses the old w)."""
        sw = np.asarray(self.sw(*sigma.T), dtype=float)
        u0 = -self.lr * np.sign(sw)
        h = self.basis(sigma)
        u = u0 - np.sum(w * h, axis=-1)
        dv = np.clip(np.asarray(self.dv(*sigma.T), dtype=float), -self.spec.rbfnn.psi_limit, self.spec.rbfnn.psi_limit)
        ts = self.spec.controller.sample_time
        wl = self.spec.rbfnn.weight_limit
        w_new = np.clip(w + ts * self.spec.rbfnn.eta * dv[:, None] * h, -wl, wl)
        return u, w_new


def simulate_chain(law: ChainLaw, sigma0: np.ndarray, duration: float, substeps: int = 4) -> np.ndarray:
    """Homogeneous norm trajectory, one row per sample (states that blow past 1e6 are frozen)."""
    r = law.spec.order
    ts = law.spec.controller.sample_time
    steps = int(round(duration / ts))
    sigma = sigma0.astype(float).copy()
    w = np.zeros((len(sigma), law.spec.m))
    norms = np.empty((steps + 1, len(sigma)))
    norms[0] = homogeneous_norm(sigma, law.d.weights)
    alive = np.ones(len(sigma), dtype=bool)
    h = ts / substeps

    def f(s: np.ndarray, u: np.ndarray) -> np.ndarray:
        ds = np.empty_like(s)
        ds[:, : r - 1] = s[:, 1:]
        ds[:, r - 1] = u
        return ds

    for k in range(steps):
        u, w_new = law.step(sigma, w)
        s = sigma
        for _ in range(substeps):
            k1 = f(s, u)
            k2 = f(s + 0.5 * h * k1, u)
            k3 = f(s + 0.5 * h * k2, u)
            k4 = f(s + h * k3, u)
            s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        sigma = np.where(alive[:, None], s, sigma)
        w = np.where(alive[:, None], w_new, w)
        n = homogeneous_norm(sigma, law.d.weights)
        alive &= n < 1e6
        norms[k + 1] = n
    return norms


def v0_rate(spec: Spec, n: int = 4000, seed: int = 1) -> tuple[float, float]:
    """max (dV0/dt)/V0 and the fraction of positive samples, off the switching surface."""
    d = derive(spec.order)
    g = spec.controller.gains
    args = list(d.sigma)
    V = substitute_gains(d, d.V0, g)
    grads = [numpy_function(args, sp.diff(V, s)) for s in d.sigma]
    Vf = numpy_function(args, V)
    swf = numpy_function(args, substitute_gains(d, d.switching_argument, g))
    pts = sphere_points(spec.order, n, d.weights, seed)
    pts = pts[np.all(pts != 0, axis=1)]
    cols = pts.T
    u0 = -g[-1] * np.sign(np.asarray(swf(*cols), dtype=float))
    vdot = np.zeros(len(pts))
    for i, gi in enumerate(grads):
        flow = cols[i + 1] if i + 1 < spec.order else u0
        vdot += np.asarray(gi(*cols), dtype=float) * flow
    ratio = vdot / np.asarray(Vf(*cols), dtype=float)
    return float(np.max(ratio)), float(np.mean(ratio > 0))


def check(spec: Spec, duration: float = 30.0, n_states: int = 10, seed: int = 0) -> CheckResult:
    law = ChainLaw(spec)
    pts = sphere_points(spec.order, n_states, law.d.weights, seed)
    norms = simulate_chain(law, pts, duration)
    tail = norms[int(0.8 * (len(norms) - 1)):]
    # sampled HOSM converges to an O(Ts) vicinity (homogeneous norm ~ l_r Ts); demand a clear drop
    threshold = max(0.25, 4.0 * spec.controller.gains[-1] * spec.controller.sample_time)
    runs = tuple(
        Run(tuple(float(x) for x in pts[i]), float(norms[-1, i]), float(tail[:, i].max()),
            bool(np.isfinite(tail[:, i]).all() and tail[:, i].max() <= threshold))
        for i in range(len(pts)))
    vmax, vpos = v0_rate(spec)
    return CheckResult(runs, threshold, duration, vmax, vpos)


def format_result(spec: Spec, res: CheckResult) -> str:
    g = ", ".join(f"{x:g}" for x in spec.controller.gains)
    lines = [f"hosmc check: {spec.source}: r = {spec.order}, gains ({g}), Ts = {spec.controller.sample_time:g} s, "
             f"eta = {spec.rbfnn.eta:g}, chain sigma^({spec.order}) = u, {res.duration:g} s, ZOH + RK4",
             "", "| # | sigma(0) | final |sigma|_h | tail max |sigma|_h | converged |", "|---|---|---|---|---|"]
    for i, r in enumerate(res.runs, 1):
        s0 = ", ".join(f"{x:+.3f}" for x in r.sigma0)
        lines.append(f"| {i} | ({s0}) | {r.final_norm:.3g} | {r.tail_max_norm:.3g} | {'yes' if r.converged else 'NO'} |")
    lines += ["", f"threshold on the tail (last 20 %) homogeneous norm: {res.threshold:.3g}",
              f"Hong's V0 along the nominal loop (sampled, off the surface): max (dV0/dt)/V0 = {res.v0_max_rate:+.3g}, "
              f"positive at {100 * res.v0_positive_fraction:.1f} % of samples"
              + (" (V0 alone does not certify these gains)" if res.v0_max_rate > 0 else " (V0 decreases everywhere sampled)"),
              "", f"verdict: {'CONVERGES' if res.converged else 'DOES NOT CONVERGE'}"]
    return "\n".join(lines)
