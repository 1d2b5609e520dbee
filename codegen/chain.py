"""The bare chain controller as one op list: inputs sigma_1..sigma_r (checked), Hong's law
explicit or implicit (codegen.implicit), optionally the RBFNN term and its adaptation
(codegen.lower.chain_law). Its own module so that codegen.lower and codegen.implicit import
one way (implicit -> lower)."""

from __future__ import annotations

from .derive import derive
from .implicit import ChainLawOps
from .ir import Builder, Program
from .lower import chain_law, checked_inputs
from .spec import Spec


def chain_program(spec: Spec) -> Program:
    """The bare chain controller: inputs sigma_1..sigma_r, outputs u, u0, uNN, psi_r, sw."""
    d = derive(spec.order)
    c = spec.controller
    b = Builder(c.name)
    sig = checked_inputs(b, spec)
    u0 = None
    if c.scheme == "implicit":
        u0 = ChainLawOps(b, d, c.gains, "implicit", c.step(), c.solver_iterations)(sig)
    if not spec.rbfnn.enabled:
        law = ChainLawOps(b, d, c.gains, c.scheme, c.step(), c.solver_iterations)
        u0 = law(sig) if u0 is None else u0
        b.output("u", u0, "control units", "u = u0, the chain input (no network)")
        b.output("u0", u0, "control units", f"u0: Hong's HOSMC ({c.scheme})")
        b.output("sw", law.sw(sig), "sigma units", "degree-1 switching argument sigma_r - v_(r-1), sign of psi_r")
        return b.p
    r = chain_law(b, d, spec, sig, u0=u0)
    b.output("u", r["u"], "control units", "u = u0 - uNN, the chain input")
    b.output("u0", r["u0"], "control units", "u0 = -l_r sgn(psi_r), Hong's HOSMC" if c.scheme == "explicit"
             else "u0: Hong's HOSMC, the implicit (backward-Euler) inclusion solved")
    b.output("unn", r["unn"], "control units", "uNN = w^T h(sigma), the RBFNN term")
    b.output("psi_r", r["psi"], "psi units", "dV0/dsigma_r = psi_r as the adaptation uses it (sigma_r and v_(r-1) "
             "clipped to +-sigma_clip, then +-psi_limit)")
    b.output("sw", r["sw"], "sigma units", "degree-1 switching argument sigma_r - v_(r-1), sign of psi_r")
    for j in range(1, spec.m + 1):
        b.update(f"w{j}", r[f"upd_w{j}"])
    return b.p
