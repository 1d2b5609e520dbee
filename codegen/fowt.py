"""The FOWT adapter of the RBFNN-HOSMC (paper Sec. IV-B) as one op list with the chain law.

Measured signals in, blade-pitch command out; the choices the paper leaves open are the
ones of sim_python/hosmc_prototype.py (its docstring is the step-by-step description), so
the generated C, the bit-true reference and the float64 prototype compute the same law:

1. e = w_r - w_rd (1 - k_y w_y)                                  [rpm]
2. Levant's robust exact differentiator of order 2 (forward Euler, step Ts) for
   z ~ (e, e', e''); first sample: z = (e, 0, 0); estimates clamped to +-estimate_max;
3. sigma = (c z0, c T z1, c T^2 z2), the chain in time t/T;
4. Hong's HOSMC r = 3 and the RBFNN (codegen.lower.chain_law);
5. input map: the pitch-reference acceleration a = u / (c T^3 g_sn) (g_sn < 0: the sign
   that makes it negative feedback), double integration with the rate limit and the stops as
   a rate window (the reference lands on a stop and stays there), a_eff the realised
   acceleration;
6. actuator compensation: beta* = beta_ref + (2 xi / w0) rho + a_eff / w0^2, clamped;
7. adaptation frozen while the reference is clamped (anti-windup).
"""

from __future__ import annotations

import mpmath
import sympy as sp

from .derive import SignedPow, derive
from .ir import Builder, Program
from .lower import ExprLowering, chain_law, checked_inputs, spec_param
from .spec import Spec


def levant_order2() -> tuple[tuple[sp.Symbol, ...], tuple[sp.Expr, sp.Expr, sp.Expr]]:
    """Right-hand side of Levant's differentiator n = 2 in its recursive form (SymPy):
    v0 = -k0 [z0 - f]^(2/3) + z1, v1 = -k1 [z1 - v0]^(1/2) + z2, v2 = -k2 sgn(z2 - v1)."""
    z0, z1, z2, f = sp.symbols("z0 z1 z2 f", real=True)
    k0, k1, k2 = sp.symbols("k0 k1 k2", positive=True)
    v0 = -k0 * SignedPow(z0 - f, sp.Rational(2, 3)) + z1
    v1 = -k1 * SignedPow(z1 - v0, sp.Rational(1, 2)) + z2
    v2 = -k2 * sp.sign(z2 - v1)
    return (z0, z1, z2, f, k0, k1, k2), (v0, v1, v2)


def fowt_program(spec: Spec) -> Program:
    fw = spec.fowt
    assert fw is not None
    c = spec.controller
    ts = c.sample_time
    b = Builder(c.name)
    # the inputs as the spec's I/O contract declares them (their Q formats are the CAN signals'
    # scaling, so the raw integers on the bus are exactly what the fixed-point controller consumes)
    w_r, w_y, beta_m = checked_inputs(b, spec)

    def prm(name: str, value: object, desc: str, unit: str = "-", lo: float | None = None, hi: float | None = None) -> int:
        v = float(mpmath.mpf(value))  # type: ignore[arg-type]
        lo_ = lo if lo is not None else (min(0.0, 2 * v))
        hi_ = hi if hi is not None else (max(0.0, 2 * v))
        return b.param(name, value, lo_, hi_, unit, desc)

    def one_m(x: float) -> mpmath.mpf:
        return mpmath.mpf(x)

    # 1. error: e = w_r - w_rd + (w_rd k_y) w_y
    wrd = spec_param(b, spec, "w_rd", "fowt.rated_rotor_speed")
    wrd_ky = prm("w_rd_k_y", one_m(fw.rated_rotor_speed) * one_m(fw.k_y), "w_rd k_y", "rpm s/deg")
    e = b.add(b.sub(w_r, wrd), b.mul(wrd_ky, w_y))

    # 2. differentiator, started flag selects the first-sample initialisation
    started = b.state("started", 0.0, 0.0, 1.0, "-", "1 after the first sample")
    run = b.gt(started, b.const(0.5))
    zmax = fw.estimate_max
    z = [b.state(f"z{i}", 0.0, -zmax[i], zmax[i], u, f"differentiator estimate of {n}")
         for i, (u, n) in enumerate((("rpm", "e"), ("rpm/s", "de/dt"), ("rpm/s^2", "d2e/dt2")))]
    syms, rhs = levant_order2()
    L = one_m(fw.diff_lipschitz)
    lam = [one_m(x) for x in fw.diff_lambda]
    kvals = {syms[4]: lam[2] * mpmath.cbrt(L), syms[5]: lam[1] * mpmath.sqrt(L), syms[6]: lam[0] * L}
    kops = {s: prm(n, v, d, u) for (s, v), (n, d, u) in zip(kvals.items(), (
        ("diff_k0", "lambda2 L^(1/3)", "rpm^(1/3)/s"), ("diff_k1", "lambda1 L^(1/2)", "rpm^(1/2)/s"),
        ("diff_k2", "lambda0 L", "rpm/s^3")))}
    low = ExprLowering(b, {syms[0]: z[0], syms[1]: z[1], syms[2]: z[2], syms[3]: e}, {}, lambda v: (0.0, 0.0))
    low.memo.update({s: kops[s] for s in kops})
    low.inputs.update(kops)  # k0..k2 are runtime parameters, treated as leaves
    v = [low(r) for r in rhs]
    tsp = spec_param(b, spec, "ts", "controller.sample_time")
    b.flag("EST_SAT", "a differentiator estimate hit +-estimate_max")
    zn = []
    for i in range(3):
        step = b.add(z[i], b.mul(tsp, v[i]))
        zlim = spec_param(b, spec, f"z{i}_max", "fowt.estimate_max", index=i, lo=0.0, hi=zmax[i])
        clamped = b.clamp(step, b.neg(zlim), zlim, "EST_SAT")
        zn.append(b.select(run, clamped, e if i == 0 else b.const(0)))

    # 3. scaling into the chain's units
    cg, T = one_m(fw.sigma_gain), one_m(fw.time_scale)
    sig = [b.mul(prm(f"sigma_gain{i + 1}", cg * T**i, f"c T^{i}", f"1/rpm s^{i}"), zn[i]) for i in range(3)]

    # 5. input map (computed before the law's adaptation, which it gates)
    d = derive(3)
    # the chain law is built in two halves: u first, then the gated adaptation
    law = _ChainWithGate(b, d, spec, sig)
    u = law.u
    # the rate step of one sample in one product: Ts a = u Ts / (c T^3 g_sn) (as two products,
    # Ts and 1/(c T^3 g_sn) each at twice its value, its range put the rate in Q26; issue 12)
    k_step = prm("rate_step_per_u", one_m(ts) / (cg * T**3 * one_m(fw.input_gain)),
                 "Ts/(c T^3 g_sn): pitch-reference rate step of one sample per chain input", "deg/s")
    rho = b.state("rho", 0.0, -fw.pitch_rate_max, fw.pitch_rate_max, "deg/s", "pitch-reference rate")
    beta = b.state("beta_ref", max(fw.pitch_min, 0.0), fw.pitch_min, fw.pitch_max, "deg", "pitch reference")
    zero = b.const(0)
    b.flag("PITCH_SAT", "the pitch reference (or the first measured pitch) hit a position limit")
    rho_old = b.select(run, rho, zero)
    pmin = spec_param(b, spec, "pitch_min", "fowt.pitch_min", lo=fw.pitch_min, hi=fw.pitch_max)
    pmax = spec_param(b, spec, "pitch_max", "fowt.pitch_max", lo=fw.pitch_min, hi=fw.pitch_max)
    beta_old = b.select(run, beta, b.clamp(beta_m, pmin, pmax, "PITCH_SAT"))
    rmax = spec_param(b, spec, "rate_max", "fowt.pitch_rate_max", lo=0.0, hi=fw.pitch_rate_max)
    b.flag("RATE_SAT", "the pitch-reference rate hit +-rate_max (adaptation frozen)")
    b.flag("CMD_SAT", "the pitch command was clamped to the position limits")
    rho1 = b.add(rho_old, b.mul(u, k_step))
    nrmax = b.neg(rmax)
    rho2 = b.clamp(rho1, nrmax, rmax, "RATE_SAT")
    inv_ts = prm("inv_ts", 1 / mpmath.mpf(ts), "1/Ts", "1/s")
    # The reference is beta_ref + beta_lo: beta_lo keeps what the rounding of beta_ref to its
    # format dropped (q: Q24, 6e-8 deg; float: the sum's rounding error), so the integral is
    # exact to the step's format (Q33 in q).
    lo_max = float(mpmath.mpf(2) ** -16)  # > half an LSB of beta_ref in q (2^-25), half an ulp of 90 in f32 (2^-18)
    beta_lo = b.state("beta_lo", 0.0, -lo_max, lo_max, "deg", "pitch reference: the part of it beta_ref's "
                      "rounding dropped")
    lo_old = b.select(run, beta_lo, zero)
    # The stops as a rate window, continuous in the reference: rho in [max(-R, (b_min - beta)/Ts),
    # min(R, (b_max - beta)/Ts)], so the reference lands on a stop and stays there (the rate is 0 at
    # it). Zeroing the rate once beta + Ts rho passed a stop made the command depend on a
    # comparison: the actuator inverse's a_eff / w0^2 jumped by up to 5 deg with it, and a
    # bang-bang reference returns to a stop along equal steps, so its margins were ties
    # (1e-10 deg): q took two stops one sample after f64 in the 600 s paper scenario (issue 12)
    r_lo = b.mulclamp(b.sub(b.sub(pmin, beta_old), lo_old), inv_ts, nrmax, zero)
    r_hi = b.mulclamp(b.sub(b.sub(pmax, beta_old), lo_old), inv_ts, zero, rmax)
    rho3 = b.clamp(rho2, r_lo, r_hi, "PITCH_SAT")
    dbeta = b.add(b.mul(tsp, rho3), lo_old)
    beta1 = b.add(beta_old, dbeta)
    beta2 = b.clamp(beta1, pmin, pmax, "")  # absorbs rounding only: the window keeps beta1 in the stops
    # the residual (beta_old + dbeta) - beta2: |beta2 - beta_old| <= |dbeta| + half an LSB and the
    # residual is below half an LSB of beta_ref's format by construction; the clamps declare it
    step_max = b.const(mpmath.mpf(2) * fw.pitch_rate_max * ts + lo_max)
    taken = b.clamp(b.sub(beta2, beta_old), b.neg(step_max), step_max, "")
    lo_c = b.const(lo_max)
    beta_lo_n = b.clamp(b.sub(dbeta, taken), b.neg(lo_c), lo_c, "")
    sat = b.or_(b.or_(b.gt(rho1, rmax), b.gt(nrmax, rho1)), b.or_(b.gt(r_lo, rho2), b.gt(rho2, r_hi)))
    a_eff = b.mul(b.sub(rho3, rho_old), inv_ts)
    w0, xi = one_m(fw.actuator_freq), one_m(fw.actuator_damping)
    k_rate = prm("act_k_rate", 2 * xi / w0, "2 xi / w0 (actuator inverse)", "s")
    k_acc = prm("act_k_acc", 1 / w0**2, "1 / w0^2 (actuator inverse)", "s^2")
    cmd0 = b.add(b.add(beta2, b.mul(k_rate, rho3)), b.mul(a_eff, k_acc))
    cmd = b.clamp(cmd0, pmin, pmax, "CMD_SAT")
    law.freeze_when(sat)

    out = spec.io.output("pitch_cmd")
    b.output("pitch_cmd", cmd, out.unit, out.description)
    b.output("u", u, "chain units", "u = u0 - uNN")
    b.output("u0", law.u0, "chain units", "u0 = -l3 sgn(sw)")
    b.output("unn", law.unn, "chain units", "uNN = w^T h")
    b.output("e", e, "rpm", "composite error e = w_r - w_rd (1 - k_y w_y)")
    for i in range(3):
        b.output(f"sigma{i + 1}", sig[i], "chain units", f"sigma_{i + 1}")
    b.output("psi_r", law.psi, "psi units", "psi_3 = dV0/dsigma_3 as the adaptation uses it (sigma_3 and v_2 clipped "
             "to +-sigma_clip, then +-psi_limit)")
    b.output("beta_ref", beta2, "deg", "pitch reference after the limits")
    b.update("started", b.const(1))
    for i in range(3):
        b.update(f"z{i}", zn[i])
    b.update("rho", rho3)
    b.update("beta_ref", beta2)
    b.update("beta_lo", beta_lo_n)
    for name, op in law.updates.items():
        b.update(name, op)
    return b.p


class _ChainWithGate:
    """chain_law with the adaptation gate supplied after u is formed (it depends on u)."""

    def __init__(self, b: Builder, d: object, spec: Spec, sigma: list[int]) -> None:
        self.b, self.d, self.spec, self.sigma = b, d, spec, sigma
        # build u without the adaptation: a throwaway gate is not possible in a hash-consed
        # list, so the law is built once now, and the weight updates once the gate is known
        r = chain_law(b, d, spec, sigma, adapt=None, build_updates=False)  # type: ignore[arg-type]
        self.u, self.u0, self.unn, self.psi, self.h, self.g = r["u"], r["u0"], r["unn"], r["psi"], r["h"], r["g"]
        self.weight_limit = r["weight_limit"]
        self.updates: dict[str, int] = {}

    def freeze_when(self, sat: int) -> None:
        b = self.b
        g = b.select(sat, b.const(0), self.g)
        self.updates = {f"w{j}": b.acc_add(f"w{j}", g, hj, self.weight_limit, "W_SAT")
                        for j, hj in enumerate(self.h, 1)}
