"""The region-3 blade-pitch controller a turbine engineer would load: the float64 design prototype.

Issue 11 (design phase). Hong's HOSMC (any order r, default 3) on the composite speed error of
the paper (eq. 35), discretised without numerical chattering (sim_python.implicit_hosm,
docs/discretization.md), with a pitch reference that obeys the rate and position limits at
every sample, the input gain scheduled over region 3, ROSCO-style measurement filters, and an
optional RBFNN with normalised inputs. Registered as controller ``hosmc-design``.

One sample (every Ts), in this order (the op list's; docs/region3_design.md has the default
set written out):

1. Measurement path: w_f = notch(lowpass(w)) [rpm], w = generator speed / gear ratio (or the
   rotor speed, ``speed_signal``) (each stage optional; Tustin forms of
   ROSCO's Filters.f90: first- or second-order low-pass, notch (s^2 + 2 b_n w s + w^2) /
   (s^2 + 2 b_d w s + w^2)); w_yf = lowpass_y(w_y) [deg/s]. Filters start at the first sample.
2. Error: e = w_f - w_rd (1 - k_y w_yf) [rpm].
3. Differentiator of order r - 1 on e (explicit or implicit, implicit_hosm.Differentiator):
   x = (e, e', ..., e^(r-1)). First sample: state (e, 0, ..).
4. Chain coordinates: sigma_i = c T^(i-1) x_{i-1} (gain c [1/rpm], time scale T [s]).
5. Input gain: the tabulated g_sn on a uniform pitch grid, times gain_scale, floored at the
   nodes (g_j = min(g_j, -g_min)); k_u = c T^r g and 1/k_u are tabulated at the nodes and
   both interpolated linearly at beta_ref (clamped at both ends): no run-time division by a
   scheduled gain (the op list's form, codegen.region3).
6. Admissible chain inputs. The chain input is the (r-1)-th derivative v of the pitch
   reference (r = 2: the rate rho, r = 3: the acceleration a), u = k_u v, k_u = c T^r g < 0.
   Rate window [r_lo, r_hi] = [max(-R, (b_min - beta)/Ts), min(R, (b_max - beta)/Ts)];
   r = 2: v in [max(r_lo, rho - a_max Ts), min(r_hi, rho + a_max Ts)];
   r = 3: v in [max(-a_max, (r_lo - rho)/Ts), min(a_max, (r_hi - rho)/Ts)];
   [u_lo, u_hi] = [k_u v_hi, k_u v_lo].
7. Network (if on): u_nn = w . h(x_n), x_n = sigma / s_n (normalised), h_j Gaussian.
8. Chain law: the chain is sigma^(r) = u + phi with u_nn the estimate of phi, so the law
   solves its inclusion for u0 = u + u_nn on [u_lo + u_nn, u_hi + u_nn] (ChainLaw, backward-Euler
   step H = `horizon`), and u = u0 - u_nn.
9. Pitch reference: v = u (1/k_u); r = 2: rho' = v; r = 3: rho' = rho + Ts v; rho' clamped to the
   rate window (rounding only); beta' = beta + Ts rho' (inside [b_min, b_max] by construction;
   clamped again against rounding).
10. Output stage: beta_cmd = beta' (actuator "none", the default: hosts that apply the command
   directly, OpenFAST's ElastoDyn among them); actuator "second_order": beta_cmd = beta' +
   (2 xi / w0) rho' + a_eff / w0^2 (a_eff = (rho' - rho) / Ts), clamped to [b_min, b_max], the
   exact inverse of beta'' = w0^2 (beta* - beta) - 2 xi w0 beta' (our plant's actuator).
11. Adaptation (if on, and not while u0 sits on a bound of step 8): w_j += Ts (eta a_s h_j -
   leak w_j), clamped to +-w_max, a_s = sw (degree 1, default) or psi_r (the paper's
   dV0/dsigma_r), both clamped to +-a_s_max.

Bumpless start: beta_ref = measured pitch, rho = 0 at the first sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from sim_python.controller import Command, Measurement
from sim_python.implicit_hosm import SCHEMES, ChainLaw, Differentiator, hong_exponents, sig

SQRT_2PI = math.sqrt(2.0 * math.pi)


# ---------------------------------------------------------------------------------------------
# Filters (Tustin, as ROSCO's Filters.f90 LPFilter / SecLPFilter / NotchFilter)


def _clip(y: float, rng: tuple[float, float] | None) -> float:
    if rng is None:
        return y
    return rng[0] if y < rng[0] else (rng[1] if y > rng[1] else y)


class Lowpass1:
    """y/u = w / (s + w), Tustin: a1 y = -a0 y_1 + b (u + u_1), a1 = 2 + w h, a0 = w h - 2;
    the output clamped to ``rng`` when given (the op list's state bounds)."""

    def __init__(self, w: float, h: float, rng: tuple[float, float] | None = None) -> None:
        self.a1, self.a0, self.b = 2.0 + w * h, w * h - 2.0, w * h
        self.y = self.u = math.nan
        self.rng = rng

    def __call__(self, u: float) -> float:
        if self.y != self.y:  # first sample: steady state
            self.y = self.u = u
            return u
        y = _clip((-self.a0 * self.y + self.b * (u + self.u)) / self.a1, self.rng)
        self.y, self.u = y, u
        return y


class Biquad:
    """y = (b2 u + b1 u_1 + b0 u_2 - a1 y_1 - a0 y_2) / a2, started in steady state (unit DC);
    the output clamped to ``rng`` when given."""

    def __init__(self, b2: float, b1: float, b0: float, a2: float, a1: float, a0: float,
                 rng: tuple[float, float] | None = None) -> None:
        self.c = (b2 / a2, b1 / a2, b0 / a2, a1 / a2, a0 / a2)
        self.u1 = self.u2 = self.y1 = self.y2 = math.nan
        self.rng = rng

    def __call__(self, u: float) -> float:
        if self.y1 != self.y1:
            self.u1 = self.u2 = self.y1 = self.y2 = u
            return u
        b2, b1, b0, a1, a0 = self.c
        y = _clip(b2 * u + b1 * self.u1 + b0 * self.u2 - a1 * self.y1 - a0 * self.y2, self.rng)
        self.u2, self.u1, self.y2, self.y1 = self.u1, u, self.y1, y
        return y


def lowpass2(w: float, zeta: float, h: float, rng: tuple[float, float] | None = None) -> Biquad:
    """w^2 / (s^2 + 2 zeta w s + w^2), Tustin (ROSCO SecLPFilter)."""
    w2h2 = h * h * w * w
    return Biquad(w2h2, 2.0 * w2h2, w2h2, w2h2 + 4.0 + 4.0 * zeta * w * h,
                  2.0 * w2h2 - 8.0, w2h2 + 4.0 - 4.0 * zeta * w * h, rng)


def notch(w: float, beta_num: float, beta_den: float, h: float, rng: tuple[float, float] | None = None) -> Biquad:
    """(s^2 + 2 b_n w s + w^2) / (s^2 + 2 b_d w s + w^2), Tustin K = 2/h (ROSCO NotchFilter)."""
    k = 2.0 / h
    return Biquad(k * k + 2.0 * w * beta_num * k + w * w, 2.0 * w * w - 2.0 * k * k,
                  k * k - 2.0 * w * beta_num * k + w * w, k * k + 2.0 * w * beta_den * k + w * w,
                  2.0 * w * w - 2.0 * k * k, k * k - 2.0 * w * beta_den * k + w * w, rng)


# ---------------------------------------------------------------------------------------------
# Input-gain schedule

#: g_sn [rpm/s per deg] of our plant (k_y = 0.02 s/deg, w_rd = 12.1 rpm) at the trims whose
#: pitch is 0 (evaluated at 0.5), 2, 4, ..., 24 deg (cut-out, 25 m/s, trims at 22.8 deg);
#: :func:`input_gain_table` recomputes it (a test compares).
GAIN_GRID = (0.0, 2.0)
GAIN_TABLE = (-0.01933, -0.03756, -0.06258, -0.08768, -0.11317, -0.13872, -0.16455, -0.19142,
              -0.21867, -0.24616, -0.27491, -0.30545, -0.33733)


def input_gain_table(k_y: float = 0.02, w_rd: float = 12.1, grid: tuple[float, float] = GAIN_GRID,
                     n: int = len(GAIN_TABLE), dbeta_deg: float = 0.5) -> tuple[float, ...]:
    """g_sn at the plant trims with pitch beta_0 + j dbeta (j < n) [rpm/s per deg].

    The wind of each trim is found by bisection on the rated-pitch curve (rated speed and
    torque); the slope is a central difference of +-dbeta_deg (wider than a table cell, so it
    is not the slope of one bilinear patch); the 0 deg node is evaluated at 0.5 deg (below 0
    there is no trim)."""
    from sim_python.hosmc_prototype import input_gain_from_plant
    from sim_python.plant import Plant

    plant = Plant()
    out = []
    for j in range(n):
        beta = max(grid[0] + j * grid[1], 0.5)
        lo, hi = 5.0, 60.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if math.degrees(plant.trim(mid).pitch) < beta:
                lo = mid
            else:
                hi = mid
        g, _, _ = input_gain_from_plant(hi, k_y=k_y, w_rd=w_rd, dbeta_deg=min(dbeta_deg, beta))
        out.append(round(g, 5))
    return tuple(out)


def schedule(table: tuple[float, ...], grid: tuple[float, float], beta: float) -> float:
    """Linear interpolation on the uniform grid, clamped at both ends."""
    f = (beta - grid[0]) / grid[1]
    last = len(table) - 1
    if f <= 0.0:
        return table[0]
    if f >= last:
        return table[last]
    i = int(f)
    t = f - i
    return table[i] + t * (table[i + 1] - table[i])


# ---------------------------------------------------------------------------------------------
# Parameters


@dataclass(frozen=True)
class DesignParams:
    """All constants of the design (units in the docstrings)."""

    ts: float = 0.01
    """controller sample time [s]"""
    order: int = 2
    """chain order r: 2 (chain input = pitch rate) or 3 (= pitch acceleration, the paper's)"""
    scheme: str = "implicit"
    """'implicit' (backward-Euler inclusion, differentiator too) or 'explicit' (the paper's)"""
    solver_iterations: int = 24
    """Illinois steps of the implicit chain law"""
    horizon: float = 1.3
    """backward-Euler step H of the implicit law [s] (0: the sample time, the consistent
    scheme of the bare chain; small-signal poles at (-0.75 +- 0.66 j)/H for r = 2)"""
    w_rd: float = 12.1
    """rated rotor speed [rpm]"""
    speed_signal: str = "generator"
    """'generator' (generator speed / gear_ratio, what turbine controllers measure; it shows the
    drivetrain mode) or 'rotor' (the rotor speed)"""
    gear_ratio: float = 97.0
    """gearbox ratio [-] (generator speed / rotor speed)"""
    k_y: float = 0.0
    """platform-pitch-rate weight in the reference [s/deg] (the paper's k_y; 0.02 before)"""
    lpf_freq: float = 3.0
    """speed low-pass corner [rad/s] (ROSCO's NREL-5MW deck: 1.5708); 0: off"""
    lpf_order: int = 2
    """1 or 2 (ROSCO F_LPFType); 2 keeps encoder quantisation out of the command"""
    lpf_damping: float = 0.7
    """second-order low-pass damping [-]"""
    notch_freq: float = 0.0
    """speed notch centre [rad/s]; 0: off"""
    notch_beta_num: float = 0.0
    """notch numerator damping [-] (depth)"""
    notch_beta_den: float = 0.25
    """notch denominator damping [-] (width)"""
    ptfm_lpf_freq: float = 0.0
    """platform-pitch-rate low-pass corner [rad/s]; 0: off"""
    diff_scheme: str = ""
    """differentiator scheme ('explicit' or 'implicit'; empty: the law's ``scheme``)"""
    diff_zmax: tuple[float, ...] = ()
    """bounds of the differentiator's state (one per order; empty: none), the op list's clamps"""
    filter_range: tuple[float, ...] = ()
    """(lo, hi) clamp of the speed filters' outputs (empty: none), the op list's state bounds"""
    diff_l: float = 5.0
    """differentiator Lipschitz constant L of e^(r) [rpm/s^r]"""
    diff_kappa: tuple[float, ...] = (1.5, 1.1)
    """differentiator gains kappa_0..kappa_(r-1), k_i = kappa_i L^((i+1)/r) (r = 3: Levant's
    (1.1, 1.5, 2) of the recursive form are (2, 2.1213, 1.1))"""
    sigma_gain: float = 1.0
    """c [1/rpm]"""
    time_scale: float = 1.0
    """T [s]"""
    gains: tuple[float, ...] = (1.0, 8.0)
    """Hong's l_1..l_r (l_r = max |u| in chain units)"""
    gain_table: tuple[float, ...] = GAIN_TABLE
    """g_sn on the pitch grid [rpm/s per deg] (< 0)"""
    gain_grid: tuple[float, float] = GAIN_GRID
    """(first pitch, step) of the table [deg]"""
    gain_min: float = 0.04
    """|g| floor [rpm/s per deg]"""
    gain_scale: float = 1.0
    """factor on the table (mis-modelling studies: the law believes g * gain_scale)"""
    rate_max: float = 8.0
    """pitch-reference rate limit [deg/s]"""
    accel_max: float = 1e9
    """pitch-reference acceleration limit [deg/s^2] (the law's own bound l_r/|k_u| applies too)"""
    pitch_min: float = 0.0
    """[deg]"""
    pitch_max: float = 90.0
    """[deg]"""
    actuator: str = "none"
    """output stage: 'none' (command = reference) or 'second_order' (inverse of the host's
    actuator with act_w0, act_xi)"""
    act_w0: float = 2.0 * math.pi
    """[rad/s]"""
    act_xi: float = 0.7
    """[-]"""
    nn: bool = False
    """RBFNN on"""
    nn_scales: tuple[float, ...] = ()
    """s_n: sigma / s_n is the network input (one per chain coordinate; empty: all 1)"""
    nn_centres: tuple[float, ...] = (-1.0, 0.0, 1.0)
    """centre coordinates per axis (the centres are their grid, len^r of them) [normalised]"""
    nn_centre_list: tuple[tuple[float, ...], ...] = ()
    """explicit centres (overrides the grid of nn_centres) [normalised]"""
    nn_width: float = 1.0
    """Gaussian width [normalised]"""
    nn_eta: float = 1.0
    """adaptation rate [chain units per (adaptation signal) per s]"""
    nn_leak: float = 0.0
    """leakage (sigma-modification) [1/s]"""
    nn_wmax: float = 100.0
    """weight bound [chain units]"""
    nn_signal: str = "sw"
    """'sw' (degree-1 switching argument) or 'psi' (the paper's dV0/dsigma_r = psi_r)"""
    nn_signal_max: float = 10.0
    """clamp of the adaptation signal"""

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme: must be one of {SCHEMES}")
        if self.actuator not in ("none", "second_order"):
            raise ValueError("actuator: must be 'none' or 'second_order'")
        if self.speed_signal not in ("generator", "rotor"):
            raise ValueError("speed_signal: must be 'generator' or 'rotor'")
        if self.nn_signal not in ("sw", "psi"):
            raise ValueError("nn_signal: must be 'sw' or 'psi'")
        if self.order not in (2, 3):
            raise ValueError("order: 2 (input: pitch rate) or 3 (input: pitch acceleration)")
        if len(self.gains) != self.order or len(self.diff_kappa) != self.order:
            raise ValueError("gains and diff_kappa: one value per chain coordinate (order)")
        if self.nn_scales and len(self.nn_scales) != self.order:
            raise ValueError("nn_scales: one value per chain coordinate (order)")
        if any(g >= 0.0 for g in self.gain_table):
            raise ValueError("gain_table: every entry must be < 0 (pitch to feather slows the rotor)")
        for f in ("ts", "diff_l", "sigma_gain", "time_scale", "rate_max", "accel_max",
                  "gain_min", "gain_scale"):
            if not getattr(self, f) > 0.0:
                raise ValueError(f"{f}: must be > 0")
        if self.lpf_order not in (1, 2):
            raise ValueError("lpf_order: must be 1 or 2")

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


DEFAULT = DesignParams()
#: the same philosophy at the paper's order (chain input = pitch acceleration)
R3 = replace(DEFAULT, order=3, gains=(0.75, 3.0, 24.66), diff_kappa=(2.0, 2.1213203435596424, 1.1),
             diff_l=30.0, horizon=1.5, solver_iterations=12)
#: today's law (sim_python.hosmc_prototype DEFAULT_PARAMS with the network off): explicit, r = 3,
#: one input gain, no filter, the actuator inverse
TODAY = replace(R3, scheme="explicit", speed_signal="rotor", sigma_gain=5.0, k_y=0.02, lpf_freq=0.0, horizon=0.0,
                gain_table=(-0.19935,) * len(GAIN_TABLE), gain_min=0.01, actuator="second_order")
#: the first-order 3 rad/s low-pass: better without sensor noise, chatters with the encoders
LPF1 = replace(DEFAULT, lpf_order=1)
#: the network on, its inputs on the scale the law sees: sigma / s_n with s_n the RMS of sigma_1,
#: sigma_2 of the network-off law (paper scenario, 18 m/s, seed 1, our plant, 60..300 s), centres
#: (-1, 0, 1)^2 and width 1 on that scale, eta 0.1 (of 0.1, 0.3, 1 the least harm in the nominal
#: case), leakage 0.01 /s (docs/campaigns.md, the ablation). The paper's adaptation signal stays
#: reachable: nn,nn_signal=psi
NN = replace(DEFAULT, nn=True, nn_scales=(0.48, 0.418), nn_eta=0.1, nn_leak=0.01)
PARAM_SETS: dict[str, DesignParams] = {"default": DEFAULT, "lpf1": LPF1, "r3": R3, "today": TODAY, "nn": NN}


def params_from_spec(spec: Any) -> DesignParams:
    """The design parameters of a region-3 controller spec (codegen.spec.Spec with [region3]):
    the twin's reading of the same numbers, for the op list against this prototype."""
    from codegen.region3 import FILTER_MARGIN

    c, r3, sch, fl, act, df, rb = (spec.controller, spec.region3, spec.schedule, spec.filters, spec.actuator,
                                   spec.differentiator, spec.rbfnn)
    if r3 is None:
        raise ValueError(f"{spec.source}: not a region-3 controller (no [region3] section)")
    row = spec.io.inputs[0]
    div = fl.gear_ratio if fl.speed == "generator" else 1.0
    span = (row.max - row.min) / div
    widths = set(rb.widths)
    if rb.enabled and len(widths) != 1:
        raise ValueError("hosmc-design: one network width for every centre")
    return replace(
        DEFAULT, ts=c.sample_time, order=c.order, scheme=c.scheme, diff_scheme=df.scheme,
        solver_iterations=c.solver_iterations, horizon=c.horizon, w_rd=r3.rated_rotor_speed,
        speed_signal=fl.speed, gear_ratio=fl.gear_ratio, k_y=fl.k_y,
        lpf_freq=fl.lowpass_freq if fl.lowpass_order else 0.0, lpf_order=fl.lowpass_order or 2,
        lpf_damping=fl.lowpass_damping, notch_freq=fl.notch_freq, notch_beta_num=fl.notch_beta_num,
        notch_beta_den=fl.notch_beta_den, ptfm_lpf_freq=0.0, diff_l=df.lipschitz, diff_kappa=df.kappa,
        diff_zmax=df.estimate_max,
        filter_range=(row.min / div - FILTER_MARGIN * span, row.max / div + FILTER_MARGIN * span),
        sigma_gain=r3.sigma_gain, time_scale=r3.time_scale, gains=c.gains, gain_table=sch.input_gain,
        gain_grid=(sch.grid[0], sch.grid[1]), gain_min=sch.gain_min, gain_scale=1.0, rate_max=r3.rate_max,
        accel_max=r3.accel_max if r3.accel_max > 0 else 1e9, pitch_min=r3.pitch_min, pitch_max=r3.pitch_max,
        actuator=act.stage, act_w0=act.w0, act_xi=act.xi, nn=rb.enabled,
        nn_scales=rb.scales if rb.enabled else (), nn_centre_list=rb.centers if rb.enabled else (),
        nn_width=min(widths) if rb.enabled else 1.0, nn_eta=rb.eta if rb.enabled else 1.0,
        nn_leak=rb.leak, nn_wmax=rb.weight_limit, nn_signal=rb.signal, nn_signal_max=rb.psi_limit)


def params_by_name(spec: str) -> DesignParams:
    """``default`` or ``name,key=value,...`` (floats; tuples as a:b:c; strings as is)."""
    base, *overrides = spec.split(",") if spec else ["default"]
    if base not in PARAM_SETS:
        raise ValueError(f"unknown hosmc-design parameter set {base!r} (known: {', '.join(PARAM_SETS)})")
    p = PARAM_SETS[base]
    kinds = {f.name: type(getattr(p, f.name)) for f in fields(p)}
    kw: dict[str, Any] = {}
    for item in overrides:
        key, _, val = item.partition("=")
        if key not in kinds or not val:
            raise ValueError(f"hosmc-design: bad override {item!r} (key=value, keys: {', '.join(kinds)})")
        kind = kinds[key]
        try:
            if kind is tuple:
                kw[key] = tuple(float(x) for x in val.split(":"))
            elif kind is bool:
                kw[key] = val.lower() in ("1", "true", "yes", "on")
            elif kind is int:
                kw[key] = int(val)
            elif kind is str:
                kw[key] = val
            else:
                kw[key] = float(val)
        except ValueError:
            raise ValueError(f"hosmc-design: {key}: cannot read {val!r} as {kind.__name__}") from None
    return replace(p, **kw)


# ---------------------------------------------------------------------------------------------
# The controller


@dataclass
class _NetState:
    centres: list[tuple[float, ...]] = field(default_factory=list)
    w: list[float] = field(default_factory=list)


class HosmcDesign:
    """The controller (state + step) behind the Controller interface."""

    def __init__(self, params: DesignParams | None = None, ts: float | None = None,
                 name: str = "hosmc-design") -> None:
        p = params or DEFAULT
        if ts is not None and abs(ts - p.ts) > 1e-15:
            p = replace(p, ts=ts)
        self.p = p
        self.ts = p.ts
        self.name = name
        r = p.order
        self._ku_base = p.sigma_gain * p.time_scale ** r
        self._sig_scale = [p.sigma_gain * p.time_scale ** i for i in range(r)]
        beta, _ = hong_exponents(r)
        self._beta_last = float(beta[r - 1])
        self.reset()

    def reset(self) -> None:
        p = self.p
        r = p.order
        h_chain = (p.horizon if p.horizon > 0.0 else p.ts) / p.time_scale
        self.law = ChainLaw(p.gains, h_chain, p.scheme, p.solver_iterations)
        self.diff = Differentiator(r - 1, p.diff_l, p.diff_kappa, p.ts, p.diff_scheme or p.scheme,
                                   bounds=p.diff_zmax or None)
        self.lpf: Any = None
        rng = (p.filter_range[0], p.filter_range[1]) if p.filter_range else None
        if p.lpf_freq > 0.0:
            self.lpf = (Lowpass1(p.lpf_freq, p.ts, rng) if p.lpf_order == 1
                        else lowpass2(p.lpf_freq, p.lpf_damping, p.ts, rng))
        self.notch = notch(p.notch_freq, p.notch_beta_num, p.notch_beta_den, p.ts, rng) if p.notch_freq > 0 else None
        # the schedule's nodes: g floored, then k_u and 1/k_u tabulated
        nodes = [min(g * p.gain_scale, -p.gain_min) for g in p.gain_table]
        self._ku_tab = tuple(self._ku_base * g for g in nodes)
        self._inv_tab = tuple(1.0 / k for k in self._ku_tab)
        self.lpf_y = Lowpass1(p.ptfm_lpf_freq, p.ts) if p.ptfm_lpf_freq > 0 else None
        self.net = _NetState()
        if p.nn:
            axes = [p.nn_centres] * r
            cents: list[tuple[float, ...]] = [()]
            for ax in axes:
                cents = [c + (v,) for c in cents for v in ax]
            if p.nn_centre_list:
                cents = [tuple(c) for c in p.nn_centre_list]
            self.net.centres = cents
            self.net.w = [0.0] * len(cents)
        self.started = False
        self.beta_ref = 0.0
        self.rho = 0.0

    def step(self, m: Measurement) -> Command:
        p = self.p
        ts = p.ts
        r = p.order
        # 1-2. measurement path and error
        w = m.gen_speed_rpm / p.gear_ratio if p.speed_signal == "generator" else m.rotor_speed_rpm
        if self.lpf is not None:
            w = self.lpf(w)
        if self.notch is not None:
            w = self.notch(w)
        wy = m.platform_pitch_rate_deg_s
        if self.lpf_y is not None:
            wy = self.lpf_y(wy)
        e = w - p.w_rd * (1.0 - p.k_y * wy)
        if not self.started:
            self.started = True
            self.beta_ref = min(max(m.blade_pitch_deg, p.pitch_min), p.pitch_max)
            self.rho = 0.0
        # 3-4. derivatives and chain coordinates
        x = self.diff.update(e)
        sigma = [self._sig_scale[i] * x[i] for i in range(r)]
        # 5. scheduled input gain (the law's belief): u = ku * v, ku < 0
        ku = schedule(self._ku_tab, p.gain_grid, self.beta_ref)
        inv_ku = schedule(self._inv_tab, p.gain_grid, self.beta_ref)
        g = ku / self._ku_base
        # 6. admissible inputs: the pitch reference's (r-1)-th derivative v (r = 2: rate,
        # r = 3: acceleration) keeps rho in the rate window and beta in the stops
        beta, rho = self.beta_ref, self.rho
        r_lo = max(-p.rate_max, (p.pitch_min - beta) / ts)
        r_hi = min(p.rate_max, (p.pitch_max - beta) / ts)
        if r_lo > r_hi:
            r_lo = r_hi = r_lo if abs(r_lo) < abs(r_hi) else r_hi
        if r == 2:
            v_lo = max(r_lo, rho - p.accel_max * ts)
            v_hi = min(r_hi, rho + p.accel_max * ts)
        else:
            v_lo = max(-p.accel_max, (r_lo - rho) / ts)
            v_hi = min(p.accel_max, (r_hi - rho) / ts)
        if v_lo > v_hi:
            v_lo = v_hi = v_lo if abs(v_lo) < abs(v_hi) else v_hi
        u_lo, u_hi = ku * v_hi, ku * v_lo
        # 7. network
        unn, hs = 0.0, []
        if p.nn:
            xn = [sigma[i] / sc for i, sc in enumerate(p.nn_scales or (1.0,) * r)]
            k = -0.5 / (p.nn_width * p.nn_width)
            norm = 1.0 / (SQRT_2PI * p.nn_width)
            for cj, wj in zip(self.net.centres, self.net.w):
                d2 = 0.0
                for xi, ci in zip(xn, cj):
                    d2 += (xi - ci) * (xi - ci)
                hj = math.exp(k * d2) * norm
                hs.append(hj)
                unn += wj * hj
        # 8. chain law
        lr = p.gains[-1]
        lo0, hi0 = u_lo + unn, u_hi + unn
        u0 = self.law(sigma, lo0, hi0)
        u = u0 - unn
        clamped = u0 <= max(lo0, -lr) or u0 >= min(hi0, lr)
        # 9. pitch reference
        v = u * inv_ku
        if r == 2:
            rho_n = v
        else:
            rho_n = rho + ts * v
        rho_n = r_lo if rho_n < r_lo else (r_hi if rho_n > r_hi else rho_n)
        beta_n = beta + ts * rho_n
        beta_n = p.pitch_min if beta_n < p.pitch_min else (p.pitch_max if beta_n > p.pitch_max else beta_n)
        a_eff = (rho_n - rho) / ts
        self.rho, self.beta_ref = rho_n, beta_n
        # 10. output stage
        cmd = beta_n
        if p.actuator == "second_order":
            cmd = beta_n + (2.0 * p.act_xi / p.act_w0) * rho_n + a_eff / (p.act_w0 * p.act_w0)
            cmd = min(max(cmd, p.pitch_min), p.pitch_max)
        # 11. adaptation
        sw = self.law.sw(sigma)
        if p.nn and not clamped:
            if p.nn_signal == "sw":
                s_ad = sw
            else:
                v_prev = sigma[r - 1] - sw
                s_ad = sig(sigma[r - 1], self._beta_last) - sig(v_prev, self._beta_last)
            s_ad = min(max(s_ad, -p.nn_signal_max), p.nn_signal_max)
            wm = p.nn_wmax
            self.net.w = [min(max(wj + ts * (p.nn_eta * s_ad * hj - p.nn_leak * wj), -wm), wm)
                          for wj, hj in zip(self.net.w, hs)]
        diag = {"e": e, "u0": u0, "uNN": unn, "u": u, "sw": sw, "g": g, "a": a_eff,
                "beta_ref": beta_n, "rho": rho_n, "clamped": float(clamped)}
        for i in range(r):
            diag[f"sigma{i + 1}"] = sigma[i]
        return Command(pitch_deg=cmd, gen_torque_nm=None, diag=diag)

    def close(self) -> None:
        pass
