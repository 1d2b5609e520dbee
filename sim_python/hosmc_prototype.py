"""RBFNN-HOSMC blade-pitch controller for the FOWT: the float64 design/tuning prototype.

Paper Sec. IV-B (eqs. 35-39) with the choices the paper leaves open made explicit (see
shared/reference/hosmc_review.md section 4.1). Scalar float operations only, deterministic, no
library functions beyond exp, sqrt, cbrt and abs, so that generated C can reproduce it exactly.

One sample (every Ts), in this order:

1. Error (eq. 35): e = w_r - w_rd (1 - k_y w_y) [rpm]; w_r rotor speed [rpm], w_y platform
   pitch rate [deg/s], w_rd = 12.1 rpm, k_y >= 0 [s/deg].
2. Levant's robust exact differentiator of order 2 (Levant 2003), forward Euler with step Ts,
   Lipschitz constant L [rpm/s^3] of e''', parameters (lam0, lam1, lam2) = (1.1, 1.5, 2.0):
       first sample: z0 = e, z1 = z2 = 0 (no update);
       d0 = z0 - e;           v0 = -lam2 L^(1/3) sig(d0, 2/3) + z1
       d1 = z1 - v0;          v1 = -lam1 L^(1/2) sig(d1, 1/2) + z2
       d2 = z2 - v1;          v2 = -lam0 L sgn(d2)
       z0 += Ts v0;  z1 += Ts v1;  z2 += Ts v2        (all three from the old z)
   with sig(x, 2/3) = sgn(x) cbrt(x^2) and sig(x, 1/2) = sgn(x) sqrt|x|, sgn(0) = 0.
   The estimates used below are the updated z0, z1, z2 ~ (e, e', e'').
3. Scaling into the chain's units (constant factors; a gain c [1/rpm] and a time scale T [s],
   so that the scaled chain is again a chain of integrators, in time t/T):
       s1 = c z0,  s2 = c T z1,  s3 = c T^2 z2;   the chain input u maps to e''' = u / (c T^3).
   c = 1, T = 1 is the paper's rpm, rpm/s, rpm/s^2.
4. Hong's homogeneous HOSMC, r = 3, kappa = -1/3 (DESIGN.md):
       psi2 = s2 sqrt|s2| + l1^(3/2) s1
       psi3 = sig(s3, 4) + l2^4 sig(psi2, 4/3),   sig(x, 4) = x^3 |x|, sig(x, 4/3) = x cbrt|x|
       sw   = s3 + l2 cbrt(psi2)     (degree-1 switching argument, same sign as psi3)
       u0   = -l3 sgn(sw)
5. RBF network: h_j = exp(-|s - c_j|^2 / (2 r^2)) / (sqrt(2 pi) r), j = 1..5,
   c_j = (-1, -0.5, 0, 0.5, 1) (1, 1, 1), r = 1; uNN = w . h (w before its update);
   u = u0 - uNN.
6. Input map (the sign of g_sn makes it negative feedback): e''' ~ g_sn beta'', with
   g_sn = g_rn + k_s g_yn < 0 [rpm/s per deg], k_s = k_y w_rd. The pitch-reference acceleration
   is a = u / (c T^3 g_sn) [deg/s^2]. Double integration (semi-implicit Euler):
       rho_new = clamp(rho + Ts a, -rate_max, rate_max), then clamped to the stops' rate window
       [max(-rate_max, (pitch_min - beta_ref)/Ts), min(rate_max, (pitch_max - beta_ref)/Ts)]
       (the reference lands on a stop and stays there: continuous in beta_ref, issue 12);
       beta_new = beta_ref + Ts rho_new. saturated = any clamp was active (anti-windup).
       a_eff = (rho_new - rho) / Ts (the acceleration actually realised).
   Bumpless start: beta_ref = measured blade pitch, rho = 0 at the first sample.
7. Actuator compensation, exact inverse of beta'' = w0^2 (beta* - beta) - 2 xi w0 beta':
       beta* = clamp(beta_new + (2 xi / w0) rho_new + a_eff / w0^2, pitch_min, pitch_max).
8. Adaptation (forward Euler, after u was formed): unless saturated,
       w_j += Ts eta psi3 h_j.
   Frozen while the reference is clamped (anti-windup).

The plant-side generator torque is the baseline's OC3 constant torque law (runner).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any
from dataclasses import dataclass, fields, replace

from sim_python.controller import Command, Measurement

SQRT_2PI = math.sqrt(2.0 * math.pi)
LO_MAX = 2.0**-16  # the bound of beta_lo (codegen/fowt.py)


@dataclass(frozen=True)
class HosmcFowtParams:
    """All tunable constants of the FOWT RBFNN-HOSMC (units in the docstrings)."""

    ts: float = 0.01
    """controller sample time [s]"""
    w_rd: float = 12.1
    """rated rotor speed reference [rpm]"""
    k_y: float = 0.02
    """platform-pitch-rate weight in the reference [s/deg] (paper: positive constant)"""
    diff_l: float = 30.0
    """differentiator Lipschitz constant L of e''' [rpm/s^3]"""
    diff_lam: tuple[float, float, float] = (1.1, 1.5, 2.0)
    """differentiator parameters (lam0, lam1, lam2) [-] (Levant's standard set)"""
    sigma_gain: float = 5.0
    """c: chain units per rpm [1/rpm]"""
    time_scale: float = 1.0
    """T: chain time scale [s] (s2 = c T e', s3 = c T^2 e'', u = c T^3 e''')"""
    l1: float = 0.75
    """HOSMC gain l1 [-]"""
    l2: float = 3.0
    """HOSMC gain l2 [-]"""
    l3: float = 24.66
    """HOSMC gain l3 (chain input amplitude) [chain units]"""
    eta: float = 0.01
    """RBFNN adaptation rate [-]"""
    rbf_centres: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)
    """RBF centres c_j (each times (1, 1, 1)) [chain units]"""
    rbf_width: float = 1.0
    """RBF width r_j [chain units]"""
    g_sn: float = -0.19935
    """input gain de'/dbeta at 18 m/s [rpm/s per deg]; must be < 0 for negative feedback"""
    act_w0: float = 2.0 * math.pi
    """actuator model natural frequency [rad/s]"""
    act_xi: float = 0.7
    """actuator model damping ratio [-]"""
    rate_max: float = 8.0
    """pitch-reference rate limit [deg/s]"""
    pitch_min: float = 0.0
    """pitch lower limit [deg]"""
    pitch_max: float = 90.0
    """pitch upper limit [deg]"""
    input_map: str = "inverse"
    """'inverse' (a = u/(c T^3 g_sn), double integration, actuator inverse) or 'literal'
    (beta* = u directly, the paper read literally; for the sign demonstration only)"""

    def __post_init__(self) -> None:
        if self.input_map not in ("inverse", "literal"):
            raise ValueError("input_map must be 'inverse' or 'literal'")
        for f in ("ts", "diff_l", "sigma_gain", "time_scale", "l1", "l2", "rbf_width",
                  "act_w0", "rate_max"):
            if not getattr(self, f) > 0.0:
                raise ValueError(f"HosmcFowtParams.{f} must be > 0")
        if self.k_y < 0.0 or self.l3 < 0.0 or self.eta < 0.0:
            raise ValueError("k_y, l3 and eta must be >= 0")
        if self.g_sn == 0.0:
            raise ValueError("g_sn must be non-zero")

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: The paper's gains (l1, l2, l3) = (1.5, 1.5, 0.5), eta = 0.01, chain in rpm units, with the
#: prototype's differentiator and input map.
PAPER_PARAMS = HosmcFowtParams(k_y=0.02, diff_l=30.0, sigma_gain=1.0, time_scale=1.0,
                               l1=1.5, l2=1.5, l3=0.5, eta=0.01)

#: Tuned defaults for this plant (paper scenario, seed 1; see the lead's report for numbers).
DEFAULT_PARAMS = HosmcFowtParams()

PARAM_SETS: dict[str, HosmcFowtParams] = {"default": DEFAULT_PARAMS, "paper": PAPER_PARAMS}


def params_by_name(spec: str) -> HosmcFowtParams:
    """``default``, ``paper``, or ``name,key=value,...`` overrides (floats)."""
    base, *overrides = spec.split(",")
    if base not in PARAM_SETS:
        raise ValueError(f"unknown rbfnn-hosmc parameter set {base!r} "
                         f"(known: {', '.join(PARAM_SETS)})")
    p = PARAM_SETS[base]
    kw: dict[str, Any] = {}
    names = {f.name for f in fields(p)}
    for item in overrides:
        key, _, val = item.partition("=")
        if key not in names or not val:
            raise ValueError(f"bad rbfnn-hosmc override {item!r}")
        kw[key] = val if key == "input_map" else float(val)
    return replace(p, **kw)


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class HosmcFowt:
    """The controller (state + step), behind the Controller interface."""

    def __init__(self, params: HosmcFowtParams | None = None, ts: float | None = None,
                 name: str = "rbfnn-hosmc"):
        p = params or DEFAULT_PARAMS
        if ts is not None and abs(ts - p.ts) > 1e-15:
            p = replace(p, ts=ts)
        self.p = p
        self.ts = p.ts
        self.name = name
        lam0, lam1, lam2 = p.diff_lam
        self._k0 = lam2 * math.cbrt(p.diff_l)
        self._k1 = lam1 * math.sqrt(p.diff_l)
        self._k2 = lam0 * p.diff_l
        self._l1_32 = p.l1 * math.sqrt(p.l1)
        self._l2_4 = p.l2 ** 4
        self._c2 = p.sigma_gain * p.time_scale
        self._c3 = self._c2 * p.time_scale
        self._cu = self._c3 * p.time_scale
        # Ts / (c T^3 g_sn) correctly rounded (exact rationals), the op list's rate_step_per_u
        self._k_step = float(Fraction(p.ts) / (Fraction(p.sigma_gain) * Fraction(p.time_scale) ** 3 * Fraction(p.g_sn)))
        self._rbf_k = 1.0 / (2.0 * p.rbf_width * p.rbf_width)
        self._rbf_n = 1.0 / (SQRT_2PI * p.rbf_width)
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.z0 = self.z1 = self.z2 = 0.0
        self.w = [0.0] * len(self.p.rbf_centres)
        self.beta_ref = 0.0
        self.beta_lo = 0.0
        self.rho = 0.0

    def step(self, m: Measurement) -> Command:
        p = self.p
        ts = p.ts
        # 1. error
        e = m.rotor_speed_rpm - p.w_rd * (1.0 - p.k_y * m.platform_pitch_rate_deg_s)
        # 2. differentiator
        if not self.started:
            self.started = True
            self.z0, self.z1, self.z2 = e, 0.0, 0.0
            self.beta_ref = m.blade_pitch_deg
            self.beta_lo = 0.0
            self.rho = 0.0
        else:
            z0, z1, z2 = self.z0, self.z1, self.z2
            d0 = z0 - e
            v0 = -self._k0 * _sgn(d0) * math.cbrt(d0 * d0) + z1
            d1 = z1 - v0
            v1 = -self._k1 * _sgn(d1) * math.sqrt(abs(d1)) + z2
            v2 = -self._k2 * _sgn(z2 - v1)
            self.z0 = z0 + ts * v0
            self.z1 = z1 + ts * v1
            self.z2 = z2 + ts * v2
        # 3. scaling
        s1 = p.sigma_gain * self.z0
        s2 = self._c2 * self.z1
        s3 = self._c3 * self.z2
        # 4. HOSMC
        psi2 = s2 * math.sqrt(abs(s2)) + self._l1_32 * s1
        psi3 = s3 * s3 * s3 * abs(s3) + self._l2_4 * psi2 * math.cbrt(abs(psi2))
        sw = s3 + p.l2 * math.cbrt(psi2)
        u0 = -p.l3 * _sgn(sw)
        # 5. RBF network (weights before the update)
        hs = []
        unn = 0.0
        for cj, wj in zip(p.rbf_centres, self.w):
            d1_, d2_, d3_ = s1 - cj, s2 - cj, s3 - cj
            hj = math.exp(-(d1_ * d1_ + d2_ * d2_ + d3_ * d3_) * self._rbf_k) * self._rbf_n
            hs.append(hj)
            unn += wj * hj
        u = u0 - unn
        # 6. input map
        if p.input_map == "literal":
            cmd = min(max(u, p.pitch_min), p.pitch_max)
            sat = cmd != u
            a_eff = 0.0
        else:
            rho_old = self.rho
            rho = rho_old + u * self._k_step  # Ts a as one product, as the op list
            sat = False
            if rho > p.rate_max:
                rho, sat = p.rate_max, True
            elif rho < -p.rate_max:
                rho, sat = -p.rate_max, True
            # the stops as a rate window: the reference lands on a stop and stays there; the
            # reference is beta_ref + beta_lo (beta_lo: the sum's rounding error, as the op list)
            inv_ts = 1.0 / ts
            lo = self.beta_lo
            r_lo = min(max((p.pitch_min - self.beta_ref - lo) * inv_ts, -p.rate_max), 0.0)
            r_hi = max(min((p.pitch_max - self.beta_ref - lo) * inv_ts, p.rate_max), 0.0)
            if rho > r_hi:
                rho, sat = r_hi, True
            elif rho < r_lo:
                rho, sat = r_lo, True
            dbeta = ts * rho + lo
            beta = min(max(self.beta_ref + dbeta, p.pitch_min), p.pitch_max)
            self.beta_lo = min(max(dbeta - (beta - self.beta_ref), -LO_MAX), LO_MAX)
            a_eff = (rho - rho_old) * inv_ts
            self.rho = rho
            self.beta_ref = beta
            # 7. actuator compensation
            cmd = (beta + (2.0 * p.act_xi / p.act_w0) * rho
                   + a_eff / (p.act_w0 * p.act_w0))
            cmd = min(max(cmd, p.pitch_min), p.pitch_max)
        # 8. adaptation, frozen while saturated
        if not sat and p.eta > 0.0:
            g = ts * p.eta * psi3
            self.w = [wj + g * hj for wj, hj in zip(self.w, hs)]
        return Command(pitch_deg=cmd, gen_torque_nm=None,
                       diag={"u0": u0, "uNN": unn, "u": u, "e": e, "sigma1": s1,
                             "sigma2": s2, "sigma3": s3, "psi3": psi3,
                             "beta_ref": self.beta_ref, "a": a_eff, "sat": float(sat)})

    def close(self) -> None:
        pass


def input_gain_from_plant(wind: float = 18.0, k_y: float = 0.0, w_rd: float = 12.1,
                          dbeta_deg: float = 0.05) -> tuple[float, float, float]:
    """(g_sn, g_rn, g_yn) from the plant linearised at the trim of ``wind``.

    g_rn = dQ_a/dbeta / J in rpm/s per deg (rotor acceleration per pitch);
    g_yn = d(theta'')/dbeta in deg/s^2 per deg from dF_T/dbeta through (M_RB + A)^-1 with the
    thrust in surge and its moment h F_T in pitch; g_sn = g_rn + k_y w_rd g_yn.
    Central differences of +-dbeta_deg on the table (bilinear, so the result is a local slope).
    """
    import numpy as np

    from sim_python.plant import Plant

    plant = Plant()
    tr = plant.trim(wind)
    db = math.radians(dbeta_deg)
    t_hi, p_hi = plant.aero(wind, tr.omega, tr.pitch + db)
    t_lo, p_lo = plant.aero(wind, tr.omega, tr.pitch - db)
    dq = (p_hi - p_lo) / tr.omega / (2.0 * db)  # N m per rad
    dt_ = (t_hi - t_lo) / (2.0 * db)  # N per rad
    g_rn = dq / plant.p.j_lss * (60.0 / (2.0 * math.pi)) * (math.pi / 180.0)
    minv = np.linalg.inv(plant.p.mass_matrix())
    thdd = float(minv[2, 0] * dt_ + minv[2, 2] * dt_ * plant.p.hub_height)  # rad/s^2 per rad
    g_yn = thdd  # deg/s^2 per deg equals rad/s^2 per rad
    return g_rn + k_y * w_rd * g_yn, g_rn, g_yn
