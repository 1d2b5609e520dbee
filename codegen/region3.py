"""The region-3 blade-pitch controller (docs/region3_design.md) as one op list.

Measured signals in, blade-pitch reference (or actuator-compensated command) out. The order
of operations is the float64 design twin's (sim_python/hosmc_design.py, controller
`hosmc-design`; a test shows the two equal to 1e-9 in closed loop):

1. speed path: w (the speed signal in rotor rpm: the rotor speed, or the generator speed
   times 1 / gear ratio, `[filters] speed`), low-pass (first or second order, Tustin, ROSCO's
   LPFilter / SecLPFilter) and notch (ROSCO's NotchFilter), each started in steady state at
   the first sample, outputs clamped to the input range widened by FILTER_MARGIN of its span;
2. e = w_f - w_rd (1 - k_y w_y);
3. Levant's differentiator of order r - 1 on e (explicit or implicit, codegen.implicit);
4. sigma_i = c T^i x_i;
5. the input gain from the schedule: k_u = c T^r g(beta) and 1/k_u, both tabulated at the
   grid nodes (g floored at -gain_min) and interpolated (no run-time division by a scheduled
   gain); beta is the pitch reference of the last sample (the measured pitch at the first);
6. the admissible chain inputs from the rate window and the position stops (and the
   acceleration bound when declared): [u_lo, u_hi] = k_u [v_hi, v_lo];
7. the network (if enabled): u_nn = w . h(sigma / scales);
8. Hong's law (explicit, or implicit with the step H / T) solves for u0 on
   [u_lo + u_nn, u_hi + u_nn]; u = u0 - u_nn;
9. the reference: v = u / k_u; r = 2: rho' = v, r = 3: rho' = rho + Ts v; rho' clamped to the
   rate window, beta' = beta + Ts rho' clamped to the stops (both only absorb rounding);
10. the output stage: beta' ([actuator] stage = "none"), or the inverse of a second-order
    actuator beta' + (2 xi / w0) rho' + a / w0^2 (clamped, flag CMD_SAT);
11. the adaptation (if enabled and u0 is not on a bound): w_j += Ts (eta s h_j - leak w_j),
    s = sw or psi_r clamped to +-psi_limit, weights clamped to +-weight_limit.
"""

from __future__ import annotations

from typing import Any

import mpmath

from .derive import derive
from .implicit import ChainLawOps, differentiator
from .ir import Builder, Program
from .lower import checked_inputs, spec_param
from .spec import Spec

FILTER_MARGIN = 0.25  # filter states may leave the input's range by this fraction of its span


def _mp(x: float) -> mpmath.mpf:
    return mpmath.mpf(x)


def region3_program(spec: Spec) -> Program:
    c, r3, sch, fl, act, df = spec.controller, spec.region3, spec.schedule, spec.filters, spec.actuator, spec.differentiator
    assert r3 is not None and sch is not None and fl is not None and act is not None and df is not None
    r = c.order
    ts = _mp(c.sample_time)
    b = Builder(c.name)

    def prm(name: str, value: Any, desc: str, unit: str = "-", lo: float | None = None, hi: float | None = None) -> int:
        v = float(mpmath.mpf(value))
        return b.param(name, value, min(0.0, 2 * v) if lo is None else lo, max(0.0, 2 * v) if hi is None else hi,
                       unit, desc)

    w_in, w_y, beta_m = checked_inputs(b, spec)
    speed_row = spec.io.inputs[0]
    zero = b.const(0)
    started = b.state("started", 0.0, 0.0, 1.0, "-", "1 after the first sample")
    run = b.gt(started, b.const(mpmath.mpf(1) / 2))
    tsp = spec_param(b, spec, "ts", "controller.sample_time")
    inv_ts = prm("inv_ts", 1 / ts, "1/Ts", "1/s")

    # 1. speed path ------------------------------------------------------------------------
    w = w_in
    s_lo, s_hi = speed_row.min, speed_row.max  # the speed signal's range in rotor rpm
    if fl.speed == "generator":
        gr = _mp(fl.gear_ratio)
        w = b.mul(w_in, prm("inv_gear_ratio", 1 / gr, "1 / gear_ratio (spec filters.gear_ratio)"))
        s_lo, s_hi = speed_row.min / fl.gear_ratio, speed_row.max / fl.gear_ratio
    span = s_hi - s_lo
    flo, fhi = s_lo - FILTER_MARGIN * span, s_hi + FILTER_MARGIN * span
    b.flag("FILT_SAT", "a speed-filter output left the speed input's range (widened by a quarter of its span)")
    ulo_p, uhi_p = b.const(flo), b.const(fhi)
    updates: list[tuple[str, int]] = []

    def state(name: str, desc: str, lo: float, hi: float, unit: str) -> int:
        return b.state(name, 0.0, lo, hi, unit, desc)

    def biquad(tag: str, u: int, coef: tuple[mpmath.mpf, ...], ulo: float, uhi: float, what: str) -> int:
        s_u1 = state(f"{tag}_u1", f"{what}: input one sample ago", ulo, uhi, "rpm")
        s_u2 = state(f"{tag}_u2", f"{what}: input two samples ago", ulo, uhi, "rpm")
        s_y1 = state(f"{tag}_y1", f"{what}: output one sample ago", flo, fhi, "rpm")
        s_y2 = state(f"{tag}_y2", f"{what}: output two samples ago", flo, fhi, "rpm")
        names = ("b2", "b1", "b0", "a1", "a0")
        k = [prm(f"{tag}_{n}", v, f"{what}: {n} / a2 (Tustin)") for n, v in zip(names, coef)]
        y = b.add(b.add(b.mul(k[0], u), b.mul(k[1], s_u1)), b.mul(k[2], s_u2))
        y = b.sub(b.sub(y, b.mul(k[3], s_y1)), b.mul(k[4], s_y2))
        y = b.select(run, b.clamp(y, ulo_p, uhi_p, "FILT_SAT"), u)
        updates.extend([(f"{tag}_u2", b.select(run, s_u1, u)), (f"{tag}_u1", u),
                        (f"{tag}_y2", b.select(run, s_y1, u)), (f"{tag}_y1", y)])
        return y

    h = ts
    if fl.lowpass_order == 1:
        W = _mp(fl.lowpass_freq)
        a1, a0, bb = 2 + W * h, W * h - 2, W * h
        s_u1 = state("lpf_u1", "speed low-pass: input one sample ago", s_lo, s_hi, "rpm")
        s_y1 = state("lpf_y1", "speed low-pass: output one sample ago", flo, fhi, "rpm")
        k_y1 = prm("lpf_k_y", -a0 / a1, "speed low-pass (first order, Tustin): -a0 / a1")
        k_u = prm("lpf_k_u", bb / a1, "speed low-pass (first order, Tustin): b / a1")
        y = b.add(b.mul(k_y1, s_y1), b.mul(k_u, b.add(w, s_u1)))
        y = b.select(run, b.clamp(y, ulo_p, uhi_p, "FILT_SAT"), w)
        updates.extend([("lpf_u1", w), ("lpf_y1", y)])
        w = y
    elif fl.lowpass_order == 2:
        W, z = _mp(fl.lowpass_freq), _mp(fl.lowpass_damping)
        w2h2 = h * h * W * W
        a2 = w2h2 + 4 + 4 * z * W * h
        coef = (w2h2 / a2, 2 * w2h2 / a2, w2h2 / a2, (2 * w2h2 - 8) / a2, (w2h2 + 4 - 4 * z * W * h) / a2)
        w = biquad("lpf", w, coef, s_lo, s_hi, "speed low-pass (second order)")
    if fl.notch_freq > 0:
        W, bn, bd = _mp(fl.notch_freq), _mp(fl.notch_beta_num), _mp(fl.notch_beta_den)
        k = 2 / h
        a2 = k * k + 2 * W * bd * k + W * W
        coef = ((k * k + 2 * W * bn * k + W * W) / a2, (2 * W * W - 2 * k * k) / a2, (k * k - 2 * W * bn * k + W * W) / a2,
                (2 * W * W - 2 * k * k) / a2, (k * k - 2 * W * bd * k + W * W) / a2)
        lo_n, hi_n = (flo, fhi) if fl.lowpass_order else (s_lo, s_hi)
        w = biquad("notch", w, coef, lo_n, hi_n, "speed notch")

    # 2. error --------------------------------------------------------------------------------
    wrd = spec_param(b, spec, "w_rd", "region3.rated_rotor_speed")
    e = b.sub(w, wrd)
    if fl.k_y > 0:
        wrd_ky = prm("w_rd_k_y", _mp(r3.rated_rotor_speed) * _mp(fl.k_y), "w_rd k_y", "rpm s/deg")
        e = b.add(e, b.mul(wrd_ky, w_y))

    # 3. differentiator ----------------------------------------------------------------------
    units = [spec.doc("differentiator.estimate_max", i)[0] for i in range(r)]
    zs = [b.state(f"z{i}", 0.0, -df.estimate_max[i], df.estimate_max[i], units[i],
                  f"differentiator state {i} ({df.scheme}): estimate of d^{i}e/dt^{i}") for i in range(r)]
    zmax = [spec_param(b, spec, f"z{i}_max", "differentiator.estimate_max", index=i, lo=0.0,
                       hi=df.estimate_max[i]) for i in range(r)]
    b.flag("EST_SAT", "a differentiator state hit +-estimate_max")
    d = differentiator(b, e, zs, df.scheme, df.lipschitz, df.kappa, c.sample_time, df.newton_steps, zmax)
    z_next = [b.select(run, d.state_next[i], e if i == 0 else zero) for i in range(r)]
    x = [b.select(run, d.outputs[i], e if i == 0 else zero) for i in range(r)]
    updates.extend((f"z{i}", z_next[i]) for i in range(r))

    # 4. chain coordinates -------------------------------------------------------------------
    cg, T = _mp(r3.sigma_gain), _mp(r3.time_scale)
    sigma = [b.mul(prm(f"sigma_gain{i + 1}", cg * T**i, f"c T^{i}", f"1/rpm s^{i}"), x[i]) for i in range(r)]

    # 5. schedule ----------------------------------------------------------------------------
    rmax_v, pmin_v, pmax_v = r3.rate_max, r3.pitch_min, r3.pitch_max
    rho = b.state("rho", 0.0, -rmax_v, rmax_v, "deg/s", "pitch-reference rate")
    beta = b.state("beta_ref", max(pmin_v, 0.0), pmin_v, pmax_v, "deg", "pitch reference")
    pmin = spec_param(b, spec, "pitch_min", "region3.pitch_min", lo=pmin_v, hi=pmax_v)
    pmax = spec_param(b, spec, "pitch_max", "region3.pitch_max", lo=pmin_v, hi=pmax_v)
    b.flag("PITCH_SAT", "the measured pitch at the first sample lay outside the position limits")
    beta_old = b.select(run, beta, b.clamp(beta_m, pmin, pmax, "PITCH_SAT"))
    rho_old = b.select(run, rho, zero)
    ku_base = cg * T**r
    nodes = [min(_mp(g), -_mp(sch.gain_min)) for g in sch.input_gain]
    ku_v = [ku_base * g for g in nodes]
    inv_v = [1 / k for k in ku_v]
    ku_lo, inv_lo = 2 * float(min(ku_v)), 2 * float(min(inv_v))
    unit_g = spec.doc("schedule.input_gain")[0]
    ku_tab = [b.param(f"sched_ku{j}", v, ku_lo, 0.0, f"chain units per ({unit_g} s^{r - 1})",
                      f"k_u = c T^{r} g at node {j} (pitch {sch.grid[0] + j * sch.grid[1]:g} deg; "
                      f"g = min(spec schedule.input_gain[{j}], -gain_min))") for j, v in enumerate(ku_v)]
    inv_tab = [b.param(f"sched_inv{j}", v, inv_lo, 0.0, "pitch units per chain unit",
                       f"1 / k_u at node {j} (pitch {sch.grid[0] + j * sch.grid[1]:g} deg)") for j, v in enumerate(inv_v)]
    ku = b.interp(beta_old, ku_tab, sch.grid[0], sch.grid[1])
    inv_ku = b.interp(beta_old, inv_tab, sch.grid[0], sch.grid[1])

    # 6. admissible chain inputs -------------------------------------------------------------
    rmax = spec_param(b, spec, "rate_max", "region3.rate_max", lo=0.0, hi=rmax_v)
    nrmax = b.neg(rmax)

    def guard(lo: int, hi: int) -> tuple[int, int]:
        """lo > hi (only a restored state can do it): both become the one nearer to zero."""
        pick = b.select(b.gt(b.abs(hi), b.abs(lo)), lo, hi)
        bad = b.gt(lo, hi)
        return b.select(bad, pick, lo), b.select(bad, pick, hi)

    # max(-R, (b_min - beta)/Ts), min(R, (b_max - beta)/Ts) as clamps (beta lies in the stops)
    r_lo = b.mulclamp(b.sub(pmin, beta_old), inv_ts, nrmax, zero)
    r_hi = b.mulclamp(b.sub(pmax, beta_old), inv_ts, zero, rmax)
    r_lo, r_hi = guard(r_lo, r_hi)
    amax = None
    if r3.accel_max > 0:
        amax = spec_param(b, spec, "accel_max", "region3.accel_max", lo=0.0, hi=r3.accel_max)
    if r == 2:
        v_lo, v_hi = r_lo, r_hi
        if amax is not None:
            step = b.mul(amax, tsp)
            v_lo, v_hi = b.max_(r_lo, b.sub(rho_old, step)), b.min_(r_hi, b.add(rho_old, step))
    else:
        v_lo, v_hi = b.mul(b.sub(r_lo, rho_old), inv_ts), b.mul(b.sub(r_hi, rho_old), inv_ts)
        if amax is not None:
            v_lo, v_hi = b.max_(b.neg(amax), v_lo), b.min_(amax, v_hi)
    v_lo, v_hi = guard(v_lo, v_hi)
    u_lo, u_hi = b.mul(ku, v_hi), b.mul(ku, v_lo)

    # 7-8. network and law ---------------------------------------------------------------------
    dv = derive(r)
    law = ChainLawOps(b, dv, c.gains, c.scheme, _mp(c.step()) / T, c.solver_iterations)
    rb = spec.rbfnn
    hs: list[int] = []
    ws: list[int] = []
    if rb.enabled:
        scales = rb.scales or (1.0,) * r
        xn = [b.mul(sigma[i], prm(f"nn_inv_scale{i + 1}", 1 / _mp(scales[i]), f"1 / scales[{i}]")) for i in range(r)]
        unn: int | None = None
        for j, (cen, wd) in enumerate(zip(rb.centers, rb.widths), 1):
            d2: int | None = None
            for i, ci in enumerate(cen):
                cp = b.param(f"c{j}_{i + 1}", ci, ci - abs(ci) - 1.0, ci + abs(ci) + 1.0, "normalised",
                             f"centre c_{j}, component {i + 1} (spec rbfnn.centers[{j - 1}][{i}])")
                dd = b.sub(xn[i], cp)
                sq = b.mul(dd, dd)
                d2 = sq if d2 is None else b.add(d2, sq)
            assert d2 is not None
            kq = -1 / (2 * _mp(wd) ** 2)
            kp = b.param(f"k{j}", kq, 2.0 * float(kq), 0.0, "1/normalised^2", f"-1/(2 r_{j}^2), r_{j} = {wd:g}")
            sc = 1 / (mpmath.sqrt(2 * mpmath.pi) * _mp(wd))
            sp_ = b.param(f"s{j}", sc, 0.0, 2.0 * float(sc), "-", f"1/(sqrt(2 pi) r_{j})")
            hj = b.mul(b.exp(b.mul(d2, kp)), sp_)
            wl = rb.weight_limit
            wj = b.state(f"w{j}", 0.0, -wl, wl, "chain units", f"network weight w_{j}")
            hs.append(hj)
            ws.append(wj)
            t = b.mul(wj, hj)
            unn = t if unn is None else b.add(unn, t)
        assert unn is not None
        lo0, hi0 = b.add(u_lo, unn), b.add(u_hi, unn)
        u0 = law(sigma, lo0, hi0)
        u = b.sub(u0, unn)
        clamped = b.or_(b.not_(b.gt(u0, b.max_(lo0, b.neg(law.lr)))), b.not_(b.gt(b.min_(hi0, law.lr), u0)))
    else:
        unn = zero
        u0 = law(sigma, u_lo, u_hi)
        u = u0

    # 9. reference ---------------------------------------------------------------------------
    if r == 2:  # v = u / k_u is the rate itself
        rho_n = b.mulclamp(u, inv_ku, r_lo, r_hi)
    else:
        rho_n = b.clamp(b.add(rho_old, b.mul(tsp, b.mul(u, inv_ku))), r_lo, r_hi, "")
    beta_n = b.clamp(b.add(beta_old, b.mul(tsp, rho_n)), pmin, pmax, "")
    updates.extend([("rho", rho_n), ("beta_ref", beta_n)])

    # 10. output stage -----------------------------------------------------------------------
    if act.stage == "second_order":
        w0, xi = _mp(act.w0), _mp(act.xi)
        a_eff = b.mul(b.sub(rho_n, rho_old), inv_ts)
        k_rate = prm("act_k_rate", 2 * xi / w0, "2 xi / w0 (actuator inverse)", "s")
        k_acc = prm("act_k_acc", 1 / w0**2, "1 / w0^2 (actuator inverse)", "s^2")
        b.flag("CMD_SAT", "the actuator-compensated command was clamped to the position limits")
        cmd = b.clamp(b.add(b.add(beta_n, b.mul(k_rate, rho_n)), b.mul(a_eff, k_acc)), pmin, pmax, "CMD_SAT")
    else:
        cmd = beta_n

    # 11. adaptation -------------------------------------------------------------------------
    sw = law.sw(sigma)
    if rb.enabled:
        if rb.signal == "sw":
            s_ad = sw
        else:
            beta_r = int(dv.ex.beta[r - 1])
            v_prev = b.sub(sigma[r - 1], sw)
            s_ad = b.sub(b.spow(sigma[r - 1], beta_r, 1), b.spow(v_prev, beta_r, 1))
        pl = spec_param(b, spec, "psi_limit", "rbfnn.psi_limit", lo=0.0, hi=2.0 * rb.psi_limit)
        s_ad = b.clamp(s_ad, b.neg(pl), pl, "")
        g = b.mul(prm("eta_ts", _mp(rb.eta) * ts, "eta Ts", "-", lo=0.0,
                      hi=max(2.0 * rb.eta * c.sample_time, 1e-3 * c.sample_time)), s_ad)
        wlp = spec_param(b, spec, "weight_limit", "rbfnn.weight_limit", lo=0.0, hi=rb.weight_limit)
        b.flag("W_SAT", "a network weight hit +-weight_limit")
        kl = prm("leak_ts", _mp(rb.leak) * ts, "leak Ts", "-", lo=0.0, hi=max(2.0 * rb.leak * c.sample_time, 1e-6)) \
            if rb.leak > 0 else None
        for j, (wj, hj) in enumerate(zip(ws, hs), 1):
            nw = b.add(wj, b.mul(g, hj))
            if kl is not None:
                nw = b.sub(nw, b.mul(kl, wj))
            nw = b.clamp(nw, b.neg(wlp), wlp, "W_SAT")
            updates.append((f"w{j}", b.select(clamped, wj, nw)))

    out = spec.io.output("pitch_cmd")
    b.output("pitch_cmd", cmd, out.unit, out.description)
    b.output("u", u, "chain units", "u = u0 - uNN, the chain input")
    b.output("u0", u0, "chain units", "u0: Hong's law on the admissible interval")
    b.output("unn", unn, "chain units", "uNN = w^T h (0 with the network off)")
    b.output("e", e, "rpm", "composite error e = w_f - w_rd (1 - k_y w_y)")
    for i in range(r):
        b.output(f"sigma{i + 1}", sigma[i], "chain units", f"sigma_{i + 1}")
    b.output("sw", sw, "chain units", "degree-1 switching argument sigma_r - v_(r-1)")
    b.output("ku", ku, "chain units per pitch unit", "k_u = c T^r g(beta), the scheduled input gain")
    b.output("beta_ref", beta_n, "deg", "pitch reference after the limits")
    b.output("rho", rho_n, "deg/s", "pitch-reference rate")
    b.update("started", b.const(1))
    for name, op in updates:
        b.update(name, op)
    return b.p
