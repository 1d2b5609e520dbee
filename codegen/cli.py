"""`hosmc`: derive, check, generate, replay, simulate, sil.

A user's mistake (bad spec, bad option, bad record) is one line on stderr and exit code 2;
tracebacks are for bugs only.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Any, Callable, Sequence

import sympy as sp

from . import __version__
from .errors import UserError
from .spec import SpecError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> Any:  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _rat(x: sp.Expr) -> str:
    return str(sp.Rational(x))


def _expr(e: sp.Expr) -> str:
    from .derive import to_abs_sign

    return str(to_abs_sign(e))


def derive_document(order: int, gains: Sequence[str] | None) -> dict[str, Any]:
    from .derive import derive, homogeneity

    d = derive(order)
    h = homogeneity(d)
    sub: Callable[[sp.Expr], sp.Expr] = lambda e: e  # noqa: E731
    if gains is not None:
        vals = {l: sp.nsimplify(g) for l, g in zip(d.gains, gains)}
        sub = lambda e: e.subs(vals)  # noqa: E731
    ex = d.ex
    v_exp = [_rat(ex.alpha[i] / ex.beta[i]) if ex.beta[i] != 0 else "undefined (0/0)" for i in range(order)]
    return {
        "order": order,
        "kappa": _rat(ex.kappa),
        "p": [_rat(x) for x in ex.p],
        "beta": [_rat(x) for x in ex.beta],
        "alpha": [_rat(x) for x in ex.alpha],
        "v_exponents": v_exp,
        "v": [_expr(sub(x)) for x in d.v],
        "psi": [_expr(sub(x)) for x in d.psi],
        "psi_r": _expr(sub(d.psi_r)),
        "u0": _expr(sub(d.u0)),
        "V0": _expr(sub(d.V0)),
        "dV0_dsigma_r": _expr(sub(d.dV0_dsigma_r)),
        "dV0_dsigma_r_equals_psi_r": bool(sp.expand(d.dV0_dsigma_r - d.psi_r) == 0),
        "switching_argument": _expr(sub(d.switching_argument)),
        "homogeneity": {
            "weights": list(h.weights),
            "degree": {k: (None if v is None else _rat(v)) for k, v in h.degree.items()},
            "sums": [{"expr": s.expr, "term_degrees": [_rat(t) for t in s.term_degrees]} for s in h.sums],
            "homogeneous": h.homogeneous,
        },
        "gains": list(gains) if gains is not None else None,
    }


def _derive_text(doc: dict[str, Any], order: int, gains: Sequence[str] | None, latex: bool) -> str:
    from .derive import derive

    d = derive(order)
    sub = (lambda e: e) if gains is None else (lambda e: e.subs({l: sp.nsimplify(g) for l, g in zip(d.gains, gains)}))
    pr = sp.latex if latex else str
    out = [f"Hong's homogeneous HOSMC, r = {order}, kappa = {doc['kappa']}",
           f"  p     = {', '.join(doc['p'])}", f"  beta  = {', '.join(doc['beta'])}",
           f"  alpha = {', '.join(doc['alpha'])}",
           f"  exponents alpha_(i+1)/beta_i in v_(i+1): {', '.join(doc['v_exponents'])}"]
    if order == 1:
        out.append("  r = 1: eq. (3) is 0/0 (beta_0 = 0); u0 = -l1 sgn(sigma1) from eq. (4)")
    for i, v in enumerate(d.v, 1):
        out.append(f"v{i} = {pr(sub(v))}")
    out += [f"psi_r = {pr(sub(d.psi_r))}", f"u0 = {pr(sub(d.u0))}",
            f"switching argument (degree 1, sign of psi_r) = {pr(sub(d.switching_argument))}",
            f"V0 = {pr(sub(d.V0))}", f"dV0/dsigma_r = {pr(sub(d.dV0_dsigma_r))}",
            f"dV0/dsigma_r == psi_r: {doc['dV0_dsigma_r_equals_psi_r']}",
            f"weights {doc['homogeneity']['weights']}, degrees "
            + ", ".join(f"{k} {v}" for k, v in doc["homogeneity"]["degree"].items()),
            f"homogeneous: {doc['homogeneity']['homogeneous']}",
            "notation: [x]^(a) = |x|^a sgn(x), |x|^(a) = |x|^a"]
    return "\n".join(out)


def cmd_derive(args: argparse.Namespace) -> int:
    if not 1 <= args.order <= 8:
        raise UserError(f"--order: must be in 1..8 (got {args.order})")
    gains = None
    if args.gains is not None:
        gains = [g.strip() for g in args.gains.split(",")]
        if len(gains) != args.order:
            raise UserError(f"--gains: must have r = {args.order} comma-separated values (got {len(gains)})")
        for i, g in enumerate(gains):
            try:
                val = float(g)
            except ValueError:
                raise UserError(f"--gains: entry {i + 1} is not a number ({g!r})") from None
            if not val > 0 or val == float("inf"):
                raise UserError(f"--gains: entry {i + 1} must be finite and > 0 (got {g})")
    doc = derive_document(args.order, gains)
    if args.format == "json":
        print(json.dumps(doc, indent=2))
    else:
        print(_derive_text(doc, args.order, gains, args.format == "latex"))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from .check import check, format_result
    from .spec import load

    spec = load(args.spec)
    if not args.duration > 0:
        raise UserError(f"--duration: must be > 0 (got {args.duration})")
    res = check(spec, duration=args.duration, n_states=args.states)
    print(format_result(spec, res))
    return 0 if res.converged else 1


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hosmc", description="RBFNN-HOSMC: derive, check, generate C, replay, simulate, SIL")
    p.add_argument("--version", action="version", version=f"hosmc {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    d = sub.add_parser("derive", help="Hong's HOSMC, psi_r, V0 and dV0/dsigma_r for order r, exact")
    d.add_argument("--order", type=int, required=True, help="relative degree r, 1..8")
    d.add_argument("--gains", help="l1,...,lr (substituted exactly)")
    d.add_argument("--format", choices=["text", "latex", "json"], default="text")
    d.set_defaults(func=cmd_derive)

    c = sub.add_parser("check", help="does the spec stabilise the undisturbed chain sigma_r' = u?")
    c.add_argument("--spec", required=True)
    c.add_argument("--duration", type=float, default=30.0, help="simulated time, s")
    c.add_argument("--states", type=int, default=10, help="initial states on the homogeneous unit sphere")
    c.set_defaults(func=cmd_check)

    for name, mod, fn, run in (("generate", "codegen.generate", "add_arguments", "run"),
                               ("replay", "codegen.replay", "add_arguments", "run"),
                               ("simulate", "sim_python.cli", "add_simulate_arguments", "run_simulate"),
                               ("sil", "can_bridge.cli", "add_sil_arguments", "run_sil")):
        _add_optional(sub, name, mod, fn, run)
    return p


def _add_optional(sub: Any, name: str, module: str, fn: str, run: str) -> None:
    """Subcommands whose rooms provide their own arguments and runner."""
    import importlib

    try:
        m = importlib.import_module(module)
    except ImportError:
        return
    if not (hasattr(m, fn) and hasattr(m, run)):
        return
    first = (m.__doc__ or "").strip().splitlines()[0] if m.__doc__ else ""
    help_ = re.sub(r"^`+hosmc \w+`+:\s*", "", first)  # the docstring's "`hosmc x`: " prefix
    sp_ = sub.add_parser(name, help=help_ or None)
    getattr(m, fn)(sp_)
    sp_.set_defaults(func=getattr(m, run))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (SpecError, UserError) as e:
        sys.stderr.write(f"hosmc {args.command}: error: {e}\n")
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
