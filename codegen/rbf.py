"""Factorised Gaussians: an op-list pass for the float formats (f64, f32).

The lowering builds each Gaussian of the network as h_j = s exp(k |x - c_j|^2) (k < 0, one
exp per neuron). Where the centres lie on a line at integer steps of one vector d from a
centre c_0 of the network (c_j = c_0 + n_j d, equal widths, so one k and one s), as the
shipped specs' c_j = a_j (1, 1, 1) do, the generator knows what a hand coder would use:

    k |x - c_j|^2 = k |x - c_0|^2 - 2 k n_j d.(x - c_0) + k n_j^2 |d|^2, so
    h_j = (s exp(k n_j^2 |d|^2)) e_0 E^n_j,  e_0 = exp(k |x - c_0|^2),  E = exp(-2 k d.(x - c_0)),

two exps (and one division for 1/E where some n_j < 0) instead of one per neuron; powers of E
by multiplication. c_0 is the centre nearest the origin among those with n = 0 possible (the
middle of the grid), so that e_0 <= 1 and |n_j| is smallest.

Only for the float formats: E spans exp(+-2 k |d| |x - c_0|) (e^+-12 for the chain), which the
fixed-point format cannot hold with the Gaussians' resolution; the q format keeps one exp per
neuron. The new product op carries the bound the original Gaussian had (`attr` ("rbf", hi,
dist)): exact arithmetic gives the same value, so codegen.ranges keeps h_j in [0, hi], and
codegen.qerror bounds it by relative errors (and by the flush of e_0 to 0 below the format's
smallest normal, where h_j is below s exp(k (r - dist)^2)). The reference executes this op
list, the C prints it: bit for bit as any other op list.
"""

from __future__ import annotations

from typing import Any

import mpmath

from .ir import Op, Program, prune
from .ranges import analyse


def _const(p: Program, i: int) -> mpmath.mpf | None:
    o = p.ops[i]
    return mpmath.mpf(o.attr[0]) if o.kind == "const" else None


def _gaussian(p: Program, h: int) -> tuple[int, mpmath.mpf, mpmath.mpf, list[tuple[int, mpmath.mpf]]] | None:
    """(exp op, k, s, [(x_i, c_i)]) where op h is mul(exp(mul(sum_i (x_i - c_i)^2, k)), s)
    with k < 0, s > 0 constants (c_i = 0 where the square is of x_i itself)."""
    o = p.ops[h]
    if o.kind != "mul" or o.attr:
        return None
    e, sc = o.args
    s = _const(p, sc)
    if s is None or p.ops[e].kind != "exp" or s <= 0:
        return None
    a = p.ops[p.ops[e].args[0]]
    if a.kind != "mul":
        return None
    k = _const(p, a.args[1])
    if k is None or k >= 0:
        return None
    terms: list[tuple[int, mpmath.mpf]] = []

    def squares(i: int) -> bool:
        t = p.ops[i]
        if t.kind == "add":
            return squares(t.args[0]) and squares(t.args[1])
        if t.kind == "mul" and t.args[0] == t.args[1]:
            b = p.ops[t.args[0]]
            c = _const(p, b.args[1]) if b.kind == "sub" else None
            terms.append((b.args[0], c) if c is not None else (t.args[0], mpmath.mpf(0)))
            return True
        return False

    if not squares(a.args[0]):
        return None
    return e, k, s, terms


def _grid(cs: list[list[mpmath.mpf]]) -> tuple[int, list[mpmath.mpf], list[int]] | None:
    """(index of c_0, d, n_j) with c_j = c_0 + n_j d, n_j integers, c_0 the centre nearest
    the origin; None if the centres are not on such a line."""
    m = len(cs)
    if m < 3:
        return None
    j0 = min(range(m), key=lambda j: (sum(c * c for c in cs[j]), j))
    diffs = [[a - b for a, b in zip(cs[j], cs[j0])] for j in range(m)]
    nz = [j for j in range(m) if any(x != 0 for x in diffs[j])]
    if len(nz) != m - 1:
        return None  # two equal centres
    jd = min(nz, key=lambda j: (sum(x * x for x in diffs[j]), j))
    d = diffs[jd]
    ns: list[int] = []
    for j in range(m):
        ratios = {diffs[j][i] / d[i] for i in range(len(d)) if d[i] != 0}
        if any(diffs[j][i] != 0 for i in range(len(d)) if d[i] == 0) or len(ratios) > 1:
            return None
        r = ratios.pop() if ratios else mpmath.mpf(0)
        if r != int(r) or abs(int(r)) > 4:
            return None
        ns.append(int(r))
    return j0, d, ns


def factorise_gaussians(p: Program) -> Program:
    """The program with its Gaussians factorised (see the module doc); unchanged when they do
    not share k, s and the inputs x_i, or their centres are not on an integer grid of a line."""
    users: dict[int, int] = {}
    for o in p.ops:
        for a in o.args:
            users[a] = users.get(a, 0) + 1
    found = [(o.id, g) for o in p.ops if (g := _gaussian(p, o.id)) is not None]
    if len(found) < 3:
        return p
    ks = {g[1] for _, g in found}
    ss = {g[2] for _, g in found}
    xs = {tuple(x for x, _ in g[3]) for _, g in found}
    if len(ks) != 1 or len(ss) != 1 or len(xs) != 1:
        return p
    k, s = ks.pop(), ss.pop()
    x = list(xs.pop())
    grid = _grid([[c for _, c in g[3]] for _, g in found])
    if grid is None:
        return p
    j0, d, ns = grid
    c0 = [c for _, c in found[j0][1][3]]
    iv = analyse(p)
    e0 = found[j0][1][0]  # the middle Gaussian's exp: e_0

    ops: list[Op] = []
    memo: dict[tuple[Any, ...], int] = {}
    new_id: dict[int, int] = {}

    def op(kind: str, *args: int, attr: tuple[Any, ...] = ()) -> int:
        key = (kind, args, attr)
        if key not in memo:
            memo[key] = len(ops)
            ops.append(Op(len(ops), kind, tuple(args), attr))
        return memo[key]

    def const(v: mpmath.mpf) -> int:
        return op("const", attr=(mpmath.nstr(v, 60),))

    def old(i: int) -> int:  # an op of p in the new list (its arguments first)
        if i not in new_id:
            o = p.ops[i]
            if i in recipe:
                new_id[i] = recipe[i]()
            else:
                new_id[i] = op(o.kind, *[old(a) for a in o.args], attr=o.attr)
        return new_id[i]

    shared: dict[str, int] = {}

    def powers(n: int) -> int:
        if "E" not in shared:
            # -2 k d.(x - c_0): sum_i (x_i - c_0i) (-2 k d_i), the coefficient once where the
            # d_i are equal
            terms = [(old(xi) if ci == 0 else op("sub", old(xi), const(ci)), -2 * k * di)
                     for xi, ci, di in zip(x, c0, d) if di != 0]
            lin: int | None = None
            if len({w for _, w in terms}) == 1:
                for t, _ in terms:
                    lin = t if lin is None else op("add", lin, t)
                assert lin is not None
                lin = op("mul", lin, const(terms[0][1]))
            else:
                for t, w in terms:
                    t = op("mul", t, const(w))
                    lin = t if lin is None else op("add", lin, t)
            assert lin is not None
            shared["E"] = op("exp", lin)
        b = shared["E"]
        if n < 0:
            if "Ei" not in shared:
                shared["Ei"] = op("div", const(mpmath.mpf(1)), b)
            b, n = shared["Ei"], -n
        acc = b
        for _ in range(n - 1):
            acc = op("mul", acc, b)
        return acc

    def make(j: int, h: int) -> Any:
        n = ns[j]
        dist = mpmath.sqrt(sum((n * di) ** 2 for di in d))
        hi = iv[h].hi

        def build() -> int:
            coef = s * mpmath.exp(k * n * n * sum(di * di for di in d))
            a = op("mul", old(e0), const(coef))
            return op("mul", a, powers(n), attr=("rbf", mpmath.nstr(mpmath.mpf(hi), 17), mpmath.nstr(dist, 17)))
        return build

    recipe: dict[int, Any] = {h: make(j, h) for j, (h, _) in enumerate(found) if ns[j] != 0}
    for o in p.ops:
        old(o.id)
    q = Program(p.name, p.inputs, p.params, p.states, [(v, new_id[i]) for v, i in p.outputs],
                [(nm, new_id[i]) for nm, i in p.updates], ops, p.flags, [new_id[i] for i in p.effects])
    return prune(q)
