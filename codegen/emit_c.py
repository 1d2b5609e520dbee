"""C emitters: print the op list as C99 for f64, f32 and q (fixed point).

Templates hold the file skeleton only; every statement and literal comes from here, from the
same op list and the same fixed-point layout the Python reference executes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from importlib.resources import files
from typing import Any

import jinja2
import sympy

from . import __version__
from .formats import QLayout, c_float, float_literal, q_layout, q_literal
from .ir import Program, Var
from .qbounds import fits32, shift
from .qerror import ErrorPlan, error_line, error_plan
from .ranges import analyse, signs
from .records import C_TYPE, companion, compensated, kahan_bound, state_bounds, state_members
from .spec import Spec

SUFFIX = {"f64": "f64", "f32": "f32", "q": "q"}
#: the largest argument hosmc_rt_exp_le0_* takes (its 2^k fits the exponent field)
EXP_NO_OVERFLOW = {"f32": 88.0, "f64": 709.0}


def template_env() -> jinja2.Environment:
    """The one Jinja2 environment of the generator (StrictUndefined: a missing field is an error)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(files("codegen") / "templates")),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
        keep_trailing_newline=True, autoescape=False)


def _qfmt(frac: int) -> str:
    return f"Q{31 - frac}.{frac}"


def _neg(e: str) -> str:
    """-e as C text: a negative literal in parentheses (so that - -1 does not print as --1)."""
    return f"-({e})" if e.startswith("-") else f"-{e}"


def _int_lit(v: int) -> str:
    if v == -(2**31):
        return "INT32_MIN"
    return str(v)


@dataclass
class Member:
    ctype: str
    name: str
    doc: str


class FormatEmitter:
    """Prints one format of a program. `layout`: the program's Q layout (its range analysis
    documents the outputs of every format; the q format prints its shifts and literals)."""

    def __init__(self, prog: Program, fmt: str, layout: QLayout | None = None) -> None:
        self.p = prog
        self.fmt = fmt
        # q: the program's Q layout; the floats need only its range analysis (their op list
        # may differ from the q one: codegen.controller.Controller.program_for)
        self.q: QLayout | None = (layout or q_layout(prog)) if fmt == "q" else None
        self._intervals = self.q.plan.intervals if self.q is not None else analyse(prog)
        self.T = C_TYPE[fmt]
        self.P = prog.name
        self.sfx = SUFFIX[fmt]
        self.zero = "0" if fmt == "q" else c_float(0.0, fmt)
        self._signs = signs(prog)
        self._state_var = {v.name: v for v in prog.states}
        self._negated: set[int] = set()
        self._ktok: list[int] | None = None  # q: constants collected while a kernel is printed
        self._rename: dict[int, str] = {}  # q: op -> its name inside a kernel

    # ---------------------------------------------------------------- docs and members
    def _range_doc(self, v: Var) -> str:
        return f"[{v.lo:.6g}, {v.hi:.6g}]"

    def _frac(self, name: str) -> int:
        assert self.q is not None
        return self.q.plan.var_frac[name]

    def _member_doc(self, v: Var, extra: str = "") -> str:
        d = f"{v.description} [{v.unit}], range {self._range_doc(v)}"
        if self.q is not None and v.name in self.q.plan.var_frac:
            f = self._frac(v.name)
            d += f", {'int64 Q' + str(63 - f) + '.' + str(f) if v.wide else _qfmt(f)} (raw = value * 2^{f})"
        return d + extra

    def param_members(self) -> list[Member]:
        return [Member(self.T, v.name, self._member_doc(v)) for v in self.p.params]

    def state_members(self) -> list[Member]:
        return [Member(m.ctype, m.name, self._companion_doc(m.var) if m.is_companion else self._member_doc(m.var))
                for m in state_members(self.p, self.fmt)]

    def _companion_doc(self, v: Var) -> str:
        c = kahan_bound(float_literal(v.lo, self.fmt), float_literal(v.hi, self.fmt), self.fmt)
        return (f"Kahan compensation of {v.name} [{v.unit}], |value| <= {c:.6g} (1.5 ulp of the weight's bound; "
                "keeps increments far below the weight's ulp)")

    def state_checks(self) -> list[tuple[str, str]]:
        """check_state's test per state member in header order: (member, C condition that holds
        when it is valid). A NaN fails every comparison; a side at the type's limit is omitted."""
        out = []
        for m, lo, hi in state_bounds(self.p, self.fmt, self.q):
            x = f"s->{m.name}"
            if self.q is None:
                out.append((m.name, f"{x} >= {c_float(lo, self.fmt)} && {x} <= {c_float(hi, self.fmt)}"))
                continue
            tmin, tmax = (-(2**63), 2**63 - 1) if m.ctype == "int64_t" else (-(2**31), 2**31 - 1)
            lit = (lambda v: f"-INT64_C({-v})" if v < 0 else f"INT64_C({v})") if m.ctype == "int64_t" else _int_lit
            conds = ([f"{x} >= {lit(lo)}"] if lo > tmin else []) + ([f"{x} <= {lit(hi)}"] if hi < tmax else [])
            out.append((m.name, " && ".join(conds) or "1"))
        return out

    def input_members(self) -> list[Member]:
        return [Member(self.T, v.name, self._member_doc(v)) for v in self.p.inputs]

    def output_members(self) -> list[Member]:
        out = []
        iv = self._intervals
        for v, i in self.p.outputs:
            d = f"{v.description} [{v.unit}], range [{iv[i].lo:.6g}, {iv[i].hi:.6g}]"
            if self.q is not None:
                f = self.q.plan.op_frac[i]
                d += f", {_qfmt(f)} (raw = value * 2^{f})"
            d += f"; {error_line(self.p, self.errors, v.name)}"
            out.append(Member(self.T, v.name, d))
        out.append(Member("uint32_t", "flags", f"limits hit in this step [bits]: {self.P.upper()}_FLAG_*"))
        return out

    @cached_property
    def errors(self) -> ErrorPlan:
        """This format's error bounds against the exact law (codegen.qerror)."""
        return error_plan(self.p, self.q, self.fmt)

    def output_frac(self) -> dict[str, int]:
        assert self.q is not None
        return {v.name: self.q.plan.op_frac[i] for v, i in self.p.outputs}

    # ---------------------------------------------------------------- literals
    def param_default(self, v: Var) -> str:
        if self.q is not None:
            return _int_lit(self.q.param_raw[v.name])
        return c_float(float_literal(v.default, self.fmt), self.fmt)

    def param_bounds(self, v: Var) -> tuple[str, str]:
        if self.q is not None:
            f = self._frac(v.name)
            return _int_lit(q_literal(v.lo, f)), _int_lit(q_literal(v.hi, f))
        return c_float(float_literal(v.lo, self.fmt), self.fmt), c_float(float_literal(v.hi, self.fmt), self.fmt)

    def state_init(self) -> list[tuple[str, str]]:
        out = []
        for v in self.p.states:
            if self.q is not None:
                f = self._frac(v.name)
                raw = int(v.default * 2**f) if v.wide else q_literal(v.default, f)
                out.append((v.name, f"{raw}" if v.wide else _int_lit(raw)))
            else:
                out.append((v.name, c_float(float_literal(v.default, self.fmt), self.fmt)))
                if compensated(self.fmt, v):
                    out.append((companion(v.name), self.zero))
        return out

    # ---------------------------------------------------------------- statements
    def ref(self, i: int) -> str:
        o = self.p.ops[i]
        if i in self._rename:
            return self._rename[i]
        if o.kind == "input":
            return f"i_{o.attr[0]}" if self.q is not None else f"in->{o.attr[0]}"
        if o.kind == "param":
            return f"p->{o.attr[0]}"
        if o.kind == "state":
            return f"s->{o.attr[0]}"
        if o.kind == "acc_read" and self.q is None:
            return f"s->{o.attr[0]}"
        if o.kind == "const":
            if self.q is not None:
                return _int_lit(self.q.op[i]["raw"]) if self._ktok is None else self._klit(self.q.op[i]["raw"])
            return c_float(float_literal(o.attr[0], self.fmt), self.fmt)
        return f"t{i}"

    def flag_macro(self, name: str) -> str:
        return f"{self.P.upper()}_FLAG_{name}"

    def _printed(self, i: int) -> bool:
        o = self.p.ops[i]
        return not (o.kind in ("input", "param", "state", "const") or (o.kind == "acc_read" and self.q is None))

    def statements(self) -> list[str]:
        lines: list[str] = self.q_input_guards()
        if self.q is None:
            self._negated = set()  # float acc_add limits whose negation is printed
            return lines + [x for o in self.p.ops if self._printed(o.id) for x in self._float_stmt(o)]
        _, calls, inner = self.q_kernels
        for i in self.q_order():
            if i in calls:
                lines.append(f"const {self._q_ctype(i)} t{i} = {calls[i]};")
            elif i not in inner:
                lines += self._q_stmt(self.p.ops[i])
        return lines

    def _q_ctype(self, i: int) -> str:
        o = self.p.ops[i]
        if o.kind in ("gt", "or", "and", "not", "inrange"):
            return "bool"
        if o.kind == "acc_add" or (o.kind == "state" and any(v.wide for v in self.p.states if v.name == o.attr[0])):
            return "int64_t"
        return "int32_t"

    @cached_property
    def q_kernels(self) -> tuple[list[str], dict[int, str], set[int]]:
        """Code repeated in the step as one static kernel per shape: a tree of ops (each used
        once, by its parent) whose statements print the same but for constants of the op list
        (a Gaussian's centre) becomes a function of its outside operands and those constants,
        called once per tree. The shifts stay literals in the kernel's body; it is inlined when
        optimising for speed (HOSMC_RT_P_SPEED_INLINE) and one copy at -Os. Returns (the kernels'
        C lines, root op -> call, ops printed inside a kernel)."""
        p = self.p
        users: dict[int, set[int]] = {}
        ext = {i for _, i in p.outputs} | {i for _, i in p.updates}
        for o in p.ops:
            for x in o.args:
                users.setdefault(x, set()).add(o.id)

        def inner_of(x: int) -> bool:  # printed inside its single user's tree
            us = users.get(x, set())
            return (self._printed(x) and x not in ext and len(us) == 1 and p.ops[x].kind != "const"
                    and p.ops[next(iter(us))].kind != "setflag" and any(self._printed(y) for y in p.ops[x].args))

        rank = {j: n for n, j in enumerate(self.q_order())}
        groups: dict[str, list[tuple[int, list[int], list[int], list[str], list[int]]]] = {}
        for o in p.ops:
            if not self._printed(o.id) or inner_of(o.id) or o.kind == "setflag":
                continue
            tree: list[int] = []
            todo = [o.id]
            while todo:
                j = todo.pop()
                if j not in tree:
                    tree.append(j)
                    todo += [x for x in p.ops[j].args if inner_of(x)]
            if len(tree) < 6:  # smaller code is not worth a call
                continue
            tree.sort(key=lambda j: rank[j])
            outside = list(dict.fromkeys(x for j in tree for x in p.ops[j].args
                                         if x not in tree and p.ops[x].kind != "const"))
            self._rename = {x: f"a{n}" for n, x in enumerate(outside)} | {j: f"v{n}" for n, j in enumerate(tree)}
            self._ktok = []
            body = [x for j in tree for x in self._q_stmt(p.ops[j])]
            ks, self._ktok, self._rename = self._ktok, None, {}
            if any("flags" in x for x in body):  # flag-setting code stays in the step
                continue
            sig = "|".join(["\n".join(body), ",".join(self._q_ctype(x) for x in outside), self._q_ctype(o.id), str(len(ks))])
            groups.setdefault(sig, []).append((o.id, tree, outside, body, ks))
        lines: list[str] = []
        calls: dict[int, str] = {}
        inner: set[int] = set()
        for members in groups.values():
            if len(members) < 2:
                continue
            name = f"{self.P}_kernel{sum(1 for x in lines if x == '{')}_q"
            r0, tree0, outside0, body, ks0 = members[0]
            text = "\n".join(body)
            # a constant that differs between the trees is an argument (equal columns: one)
            cols: dict[tuple[int, ...], str] = {}
            for k, v in enumerate(ks0):
                col = tuple(m[4][k] for m in members)
                if len(set(col)) > 1 and f"@K{k}@" in text:
                    sub = cols.setdefault(col, f"k{len(cols)}")
                else:
                    sub = f"({_int_lit(v)})" if v < 0 else _int_lit(v)
                text = text.replace(f"@K{k}@", sub)
            params = ([f"{self._q_ctype(x)} a{n}" for n, x in enumerate(outside0)]
                      + [f"int32_t {k}" for k in cols.values()])
            proto = f"static inline {self._q_ctype(r0)} {name}({', '.join(params)})"
            lines += [f"{proto} HOSMC_RT_P_SPEED_INLINE;", proto, "{", *[f"    {x}" for x in text.split("\n")],
                      f"    return v{len(tree0) - 1};", "}"]
            for n, (r, tree, outside, _, _) in enumerate(members):
                args = [self.ref(x) for x in outside] + [_int_lit(col[n]) for col in cols]
                calls[r] = f"{name}({', '.join(args)})"
                inner |= set(tree) - {r}
        return lines, calls, inner

    def q_order(self) -> list[int]:
        """The q statements in op-list order, except that an op whose operands are all op-list
        inputs (a state read, a negated parameter) comes just before its first user, and a
        user follows its operand at once where every other operand is ready (a Gaussian's
        weight product follows its exp): fewer values live at once, fewer spills on a
        16-register core. Any topological order gives the same values (the ops are pure;
        flags |= commutes)."""
        p = self.p
        users: dict[int, list[int]] = {}
        for o in p.ops:
            for x in o.args:
                users.setdefault(x, []).append(o.id)
        leaf = {o.id for o in p.ops if self._printed(o.id) and not any(self._printed(x) for x in o.args)}
        out: list[int] = []
        done: set[int] = set()

        def ready(j: int) -> bool:
            return all(x in done or x in leaf or not self._printed(x) for x in p.ops[j].args)

        def frees(u: int) -> bool:  # the last user of one of its operands
            return any(self._printed(x) and x not in leaf and all(v == u or v in done for v in users[x])
                       for x in p.ops[u].args)

        def emit(j: int) -> None:
            todo = [j]
            while todo:
                k = todo.pop()
                if k in done:
                    continue
                for x in p.ops[k].args:
                    if x in leaf and x not in done:
                        done.add(x)
                        out.append(x)
                done.add(k)
                out.append(k)
                todo += [u for u in reversed(users.get(k, [])) if u not in done and u not in leaf and ready(u)
                         and frees(u)]

        for o in p.ops:
            if self._printed(o.id) and o.id not in leaf and o.id not in done:
                emit(o.id)
        return out + [j for j in sorted(leaf) if j not in done]

    def _float_stmt(self, o: Any) -> list[str]:
        T, K, t = self.T, self.fmt, f"t{o.id}"
        a = [self.ref(i) for i in o.args]
        z = self.zero
        k = o.kind
        infix = {"add": "+", "sub": "-", "mul": "*"}
        if k in infix:
            return [f"const {T} {t} = {a[0]} {infix[k]} {a[1]};"]
        if k == "neg":
            return [f"const {T} {t} = -{a[0]};"]
        if k == "abs":  # the sign bit cleared: one AND, not a compare and a branch
            return [f"const {T} {t} = hosmc_rt_abs_{K}({a[0]});"]
        if k == "sgn":
            # two selects of literals, not an int difference converted: no int -> float
            # conversion (VCVT and a core-FPU move on a Cortex-M4F); the same value, NaN -> 0
            one, mone = c_float(1.0, self.fmt), c_float(-1.0, self.fmt)
            return [f"const {T} {t} = ({a[0]} > {z}) ? {one} : (({a[0]} < {z}) ? {mone} : {z});"]
        if k == "exp" and (self._signs[o.args[0]] < 0 or self._intervals[o.args[0]].hi <= EXP_NO_OVERFLOW[K]):
            # proven <= 0, or below where k = round(x / ln 2) reaches the top exponent (with
            # validated parameters: the factorised Gaussians' exp(-sum/2) is within +-12)
            return [f"const {T} {t} = hosmc_rt_exp_le0_{K}({a[0]});"]
        if k in ("sqrt", "cbrt", "exp"):
            return [f"const {T} {t} = hosmc_rt_{k}_{K}({a[0]});"]
        if k == "root":
            return [f"const {T} {t} = hosmc_rt_root_{K}({a[0]}, {o.attr[0]}u);"]
        if k == "clamp":
            if not o.attr[0]:
                return [f"const {T} {t} = ({a[0]} < {a[1]}) ? {a[1]} : (({a[0]} > {a[2]}) ? {a[2]} : {a[0]});"]
            f = self.flag_macro(o.attr[0])
            return [f"{T} {t};",
                    f"if ({a[0]} < {a[1]}) {{ {t} = {a[1]}; flags |= {f}; }}",
                    f"else if ({a[0]} > {a[2]}) {{ {t} = {a[2]}; flags |= {f}; }}",
                    f"else {{ {t} = {a[0]}; }}"]
        if k == "mulclamp":
            return [f"const {T} {t}_p = {a[0]} * {a[1]};",
                    f"const {T} {t} = ({t}_p < {a[2]}) ? {a[2]} : (({t}_p > {a[3]}) ? {a[3]} : {t}_p);"]
        if k == "div":
            return [f"const {T} {t} = {a[0]} / {a[1]};"]
        if k == "ratio":
            one = c_float(1.0, K)
            return [f"{T} {t} = {z};",
                    f"if ({a[1]} != {z}) {{",
                    f"    {t} = {a[0]} / {a[1]};",
                    f"    if (!({t} > {z})) {{ {t} = {z}; }} else if ({t} > {one}) {{ {t} = {one}; }}",
                    "}"]
        if k == "interp":
            import mpmath

            n = len(o.args) - 1
            x0 = c_float(float_literal(o.attr[0], K), K)
            inv = c_float(float_literal(1 / mpmath.mpf(o.attr[1]), K), K)
            last = c_float(float(n - 1), K)
            return [f"{T} {t}_f = ({a[0]} - {x0}) * {inv};",
                    f"if (!({t}_f > {z})) {{ {t}_f = {z}; }} else if ({t}_f > {last}) {{ {t}_f = {last}; }}",
                    f"int32_t {t}_i = (int32_t){t}_f;",
                    f"if ({t}_i > {n - 2}) {{ {t}_i = {n - 2}; }}",
                    f"const {T} {t}_t = {t}_f - ({T}){t}_i;",
                    f"const {T} {t}_tab[{n}] = {{{', '.join(a[1:])}}};",
                    f"const {T} {t} = {t}_tab[{t}_i] + {t}_t * ({t}_tab[{t}_i + 1] - {t}_tab[{t}_i]);"]
        if k == "gt":
            return [f"const bool {t} = {a[0]} > {a[1]};"]
        if k == "or":
            return [f"const bool {t} = {a[0]} || {a[1]};"]
        if k == "and":
            return [f"const bool {t} = {a[0]} && {a[1]};"]
        if k == "not":
            return [f"const bool {t} = !{a[0]};"]
        if k == "inrange":
            return [f"const bool {t} = ({a[0]} >= {a[1]}) && ({a[0]} <= {a[2]});"]
        if k == "setflag":
            return [f"if ({a[0]}) {{ flags |= {self.flag_macro(o.attr[0])}; }}"]
        if k == "select":
            return [f"const {T} {t} = {a[0]} ? {a[1]} : {a[2]};"]
        if k == "acc_add":  # a (Kahan where compensated) step of the accumulator in place, then the clamp
            w, f = o.attr[0], self.flag_macro(o.attr[1])
            self._check_in_place(o)
            # the bounds once for every weight, as locals: the compiler keeps them in registers
            # (a parameter read after a store into the state would be read again)
            lo, hi, pre = f"t{o.args[2]}_lo", f"t{o.args[2]}_hi", []
            if o.args[2] not in self._negated:
                self._negated.add(o.args[2])
                pre = [f"const {T} {lo} = {_neg(a[2])};", f"const {T} {hi} = {a[2]};"]
            ptrs = f"&s->{w}, &s->{companion(w)}" if compensated(K, self._state_var[w]) else f"&s->{w}"
            return [*pre, f"if (hosmc_rt_acc_add_{self.sfx}({ptrs}, {a[0]}, {a[1]}, {lo}, {hi})) {{ flags |= {f}; }}"]
        raise ValueError(f"no float printer for {k}")

    def _check_in_place(self, o: Any) -> None:
        """A float acc_add writes its state in place: nothing may read the state after it, nor
        its result except the update (true of every program the lowering builds)."""
        w = o.attr[0]
        later = [x for x in self.p.ops[o.id + 1:]
                 if o.id in x.args or (x.kind in ("acc_read", "state") and x.attr[0] == w)]
        outs = [v.name for v, i in self.p.outputs if i == o.id]
        if later or outs:
            raise ValueError(f"acc_add of {w} is read after its in-place update ({later[:1] or outs})")

    # ---------------------------------------------------------------- fixed point
    # Every shift below is a literal: the layout fixed it when the C was generated. A
    # narrowing keeps its range check only where codegen.qbounds cannot prove that it fits;
    # arithmetic is 32-bit wherever every intermediate provably fits in int32.
    def _qiv(self, i: int) -> tuple[int, int]:
        assert self.q is not None
        iv: tuple[int, int] = self.q.bounds[i]["iv"]
        return iv

    def _q_in(self, v: Var) -> str:
        return f"i_{v.name}"

    def q_input_guards(self) -> list[str]:
        """The raw inputs as received: the op list checks each one (inrange, clamp) before use."""
        if self.q is None:
            return []
        return [f"const int32_t {self._q_in(v)} = in->{v.name};" for v in self.p.inputs]

    def _narrow(self, expr: str, wide: bool, n: Any) -> str:
        """int32 expression of hosmc_q_rescale(expr, n.sh) (range check only if n.sat)."""
        if not n.sat:
            e, w = _shift_c(expr, n.v, n.sh, wide)
            if w and n.sh > 0:
                return _round_narrow(expr if wide else f"(int64_t){expr}", n.sh)
            return f"(int32_t){e}" if w else e
        e64 = expr if wide else f"(int64_t){expr}"
        if n.sh >= 0:
            e, _ = _shift_c(e64, n.v, n.sh, True)
            return f"hosmc_q_sat({e}, &flags)"
        if 31 + n.sh <= 0:
            return f"hosmc_q_rescale({e64}, {n.sh}, &flags)"
        return f"hosmc_q_sat_up({e64}, (int64_t){1 << (31 + n.sh)}, (int64_t){1 << -n.sh}, &flags)"

    def _q_stmt(self, o: Any) -> list[str]:
        assert self.q is not None
        d = self.q.op[o.id]
        b = self.q.bounds[o.id]
        fy = self.q.plan.op_frac[o.id]
        t = self._rename.get(o.id, f"t{o.id}")
        a = [self.ref(i) for i in o.args]
        A = [self._qiv(i) for i in o.args]
        k = o.kind
        I = "const int32_t"
        if k in ("add", "sub"):
            ea, wa = _shift_c(a[0], A[0], d["sa"], False)
            eb, wb = _shift_c(a[1], A[1], d["sb"], False)
            op = "+" if k == "add" else "-"
            fast = self._q_add_split(k, a, A, d, b, o.args) or self._q_add_half(k, a, d, b)
            if fast is not None:
                return [f"{I} {t} = {fast};"]
            if wa or wb or not fits32(*b["n"].v):
                ea = ea if wa else f"(int64_t){ea}"
                return [f"{I} {t} = {self._narrow(f'({ea} {op} {eb})', True, b['n'])};"]
            return [f"{I} {t} = {self._narrow(f'({ea} {op} {eb})', False, b['n'])};"]
        if k == "mul":
            sg = self._q_mul_sign(o, a, A, d, b) or self._q_mul_pow2(o, a, A, b)
            if sg is not None:
                return [f"{I} {t} = {sg};"]
            if fits32(*b["n"].v):
                return [f"{I} {t} = {self._narrow(f'({a[0]} * {a[1]})', False, b['n'])};"]
            return [f"{I} {t} = {self._narrow(f'((int64_t){a[0]} * {a[1]})', True, b['n'])};"]
        if k in ("neg", "abs"):
            wide = not fits32(*b["n"].v)
            x = f"(int64_t){a[0]}" if wide else a[0]
            e = f"(-{x})" if k == "neg" else f"({a[0]} < 0 ? -{x} : {x})"
            return [f"{I} {t} = {self._narrow(e, wide, b['n'])};"]
        if k == "sgn":
            return [f"{I} {t} = hosmc_q_sgn({a[0]}, {d['one']});"]
        if k in ("sqrt", "root", "cbrt"):
            n = 2 if k == "sqrt" else 3 if k == "cbrt" else o.attr[0]
            s = d["s"] + n
            fn = {2: "hosmc_rt_isqrt_u64", 3: "hosmc_rt_icbrt_u64"}.get(n, "hosmc_rt_iroot_u64")
            extra = "" if n in (2, 3) else f", {n}u"
            if k == "cbrt":
                m = f"(uint32_t)({a[0]} < 0 ? -(int64_t){a[0]} : (int64_t){a[0]})"
            else:
                m = f"(uint32_t){a[0]}"
            arg = f"(uint64_t){m} << {s}" if s >= 0 else f"(uint64_t)({m} >> {-s})"
            r = f"(int32_t)(({fn}({arg}{extra}) + 1u) >> 1)"
            if k == "cbrt":
                return [f"{I} {t}_m = {r};", f"{I} {t} = {a[0]} < 0 ? -{t}_m : {t}_m;"]
            if A[0][0] < 0:
                return [f"{I} {t} = {a[0]} <= 0 ? 0 : {r};"]
            return [f"{I} {t} = {r};"]
        if k == "exp":
            # hosmc_rt_exp_q unrolled with its formats as literals: x > 0 acts as 0, below
            # -22 the result is 0, else the core on A = -x 2^(56 - fx) and one rounding shift
            x = self._narrow(a[0], False, b["n"]) if d["pre"] else a[0]
            lo, hi = b["x"]
            fx = d["fx"]
            assert 1 <= fy <= 30 and 0 <= fx <= 30
            out = [f"{I} {t}_x = {x};"]
            if hi > 0:
                out = [f"{I} {t}_x = {x} > 0 ? 0 : {x};"]
            lim = 22 << fx
            core = f"hosmc_rt_exp_q_core(-(int64_t){t}_x * ((int64_t)1 << {56 - fx}), {31 - fy})"
            if lo < -lim:
                return out + [f"{I} {t} = {t}_x >= -{lim} ? {core} : 0;"]
            return out + [f"{I} {t} = {core};"]
        if k == "clamp":
            lo = self._bound(a[1], b["L"])
            hi = self._bound(a[2], b["H"])
            if not o.attr[0]:
                return [f"{I} {t}_lo = {lo};", f"{I} {t}_hi = {hi};",
                        f"{I} {t} = ({a[0]} < {t}_lo) ? {t}_lo : (({a[0]} > {t}_hi) ? {t}_hi : {a[0]});"]
            return [f"{I} {t} = hosmc_q_clamp({a[0]}, {lo}, {hi}, {self.flag_macro(o.attr[0])}, &flags);"]
        if k == "mulclamp":
            lo, _ = _shift_c(f"(int64_t){a[2]}", (0, 0), d["slo"], True)
            hi, _ = _shift_c(f"(int64_t){a[3]}", (0, 0), d["shi"], True)
            pr = f"{t}_p"
            return [f"int64_t {pr} = (int64_t){a[0]} * {a[1]};",
                    f"if ({pr} < {lo}) {{ {pr} = {lo}; }} else if ({pr} > {hi}) {{ {pr} = {hi}; }}",
                    f"{I} {t} = {self._narrow(pr, True, b['n'])};"]
        if k == "div":
            s_ = d["s"]
            num = f"(int64_t){a[0]} * ((int64_t)1 << {s_})" if s_ > 0 else f"(int64_t){a[0]}"
            den = f"(int64_t){a[1]} * ((int64_t)1 << {-s_})" if s_ < 0 else f"(int64_t){a[1]}"
            return [f"{I} {t} = hosmc_q_div({num}, {den}, &flags);"]
        if k == "ratio":
            return [f"{I} {t} = hosmc_q_ratio({a[0]}, {a[1]}, {d['sa']}, {d['sb']});"]
        if k == "interp":
            n, kk, kq = d["n"], d["kk"], d["k"]
            maxd = (n - 1) << kq
            out = [f"int64_t {t}_d = (int64_t){a[0]} - {d['x0']};",
                   f"if ({t}_d < 0) {{ {t}_d = 0; }} else if ({t}_d > {maxd}) {{ {t}_d = {maxd}; }}",
                   f"int32_t {t}_i = (int32_t)({t}_d >> {kq});",
                   f"if ({t}_i > {n - 2}) {{ {t}_i = {n - 2}; }}",
                   f"const int64_t {t}_t = ({t}_d - ((int64_t){t}_i << {kq})){f' >> {kq - kk}' if kq > kk else ''};",
                   f"const int32_t {t}_tab[{n}] = {{{', '.join(a[1:])}}};",
                   f"{I} {t} = {t}_tab[{t}_i] + (int32_t)(((int64_t)({t}_tab[{t}_i + 1] - (int64_t){t}_tab[{t}_i]) * {t}_t "
                   f"+ ((int64_t)1 << {kk - 1})) >> {kk});"]
            return out
        if k == "gt":
            # a raw input is any int32, not its declared range: its side aligned in int64
            raw = [self.p.ops[j].kind == "input" for j in o.args]
            ea, wa = _shift_c(f"(int64_t){a[0]}" if raw[0] else a[0], (0, 0) if raw[0] else A[0], d["sa"], raw[0])
            eb, wb = _shift_c(f"(int64_t){a[1]}" if raw[1] else a[1], (0, 0) if raw[1] else A[1], d["sb"], raw[1])
            return [f"const bool {t} = {ea} > {eb};"]
        if k == "or":
            return [f"const bool {t} = {a[0]} || {a[1]};"]
        if k == "and":
            return [f"const bool {t} = {a[0]} && {a[1]};"]
        if k == "not":
            return [f"const bool {t} = !{a[0]};"]
        if k == "inrange":  # the raw input is any int32: every comparison in int64
            x1, _ = _shift_c(f"(int64_t){a[0]}", (0, 0), d["sa"], True)
            lo, _ = _shift_c(f"(int64_t){a[1]}", (0, 0), d["sl"], True)
            x2, _ = _shift_c(f"(int64_t){a[0]}", (0, 0), d["sa2"], True)
            hi, _ = _shift_c(f"(int64_t){a[2]}", (0, 0), d["sh"], True)
            return [f"const bool {t} = ({x1} >= {lo}) && ({x2} <= {hi});"]
        if k == "setflag":
            return [f"if ({a[0]}) {{ flags |= {self.flag_macro(o.attr[0])}; }}"]
        if k == "select":
            return [f"{I} {t} = {a[0]} ? {self._narrow(a[1], False, b['na'])} : {self._narrow(a[2], False, b['nb'])};"]
        if k == "acc_read":
            return [f"{I} {t} = {self._narrow(f's->{o.attr[0]}', True, b['n'])};"]
        if k == "acc_add":
            prod = f"((int64_t){a[0]} * {a[1]})"
            inc = (f"(({prod} >> {d['sh']}) + (({prod} >> {d['sh'] - 1}) & 1))" if d["sh"] > 0
                   else _shift_c(prod, (0, 0), d["sh"], True)[0])
            lim, _ = _shift_c(f"(int64_t){a[2]}", (0, 0), d["slim"], True)
            return [f"const int64_t {t} = hosmc_q_acc_clamp(s->{o.attr[0]} + {inc}, {lim}, "
                    f"{self.flag_macro(o.attr[1])}, &flags);"]
        raise ValueError(f"no Q printer for {k}")

    def _q_add_split(self, k: str, a: list[str], A: list[tuple[int, int]], d: dict[str, int],
                     b: dict[str, Any], args: tuple[int, ...] = ()) -> str | None:
        """(x 2^m +- Y + 2^(s-1)) >> s = x 2^(m-s) + ((+-Y + 2^(s-1)) >> s) exactly when m >= s:
        the operand aligned by a left shift no smaller than the final shift leaves the int64
        sum in 32-bit arithmetic (Y the other operand after its own alignment); for 0 < m < s,
        (x + ((+-Y + 2^(s-1)) >> m)) >> (s - m), exactly (nested floor division), where every
        intermediate fits in int32. A constant Y's term is printed as its value (one literal: the
        same for every format of the constant, so that repeated code can share a kernel)."""
        n = b["n"]
        sh = n.sh
        if n.sat or sh <= 0:
            return None
        for xi, yi, sx, sy in ((0, 1, d["sa"], d["sb"]), (1, 0, d["sb"], d["sa"])):
            m = -sx
            if m <= 0:
                continue
            neg_y = k == "sub" and yi == 1
            neg_x = k == "sub" and xi == 1
            ey, wy = _shift_c(a[yi], A[yi], sy, False)
            Y = shift(A[yi], sy)
            Y = (-Y[1], -Y[0]) if neg_y else Y
            h = 1 << (sh - 1)
            inner = (Y[0] + h, Y[1] + h)
            if m < sh:
                # floor((x 2^m + Y + h) / 2^sh) = floor((x + floor((Y + h) / 2^m)) / 2^(sh - m))
                X = (-A[xi][1], -A[xi][0]) if neg_x else A[xi]
                mid = (X[0] + (inner[0] >> m), X[1] + (inner[1] >> m))
                if wy or not fits32(*X):
                    continue
                if fits32(*inner) and fits32(*mid):
                    if self._is_const(args, yi):
                        return f"(({'-' if neg_x else ''}{a[xi]} + {self._klit(inner[0] >> m)}) >> {sh - m})"
                    return (f"(({'-' if neg_x else ''}{a[xi]} + (({'-' if neg_y else ''}{ey} + {h}) >> {m})) "
                            f">> {sh - m})")
                if X[0] >= 0 and Y[0] >= 0 and not neg_x and not neg_y and mid[1] < 2**32:
                    # both non-negative and the sum below 2^32: the same in uint32 arithmetic
                    return (f"(int32_t)(((uint32_t){a[xi]} + (((uint32_t){ey} + {h}u) >> {m})) "
                            f">> {sh - m})")
                continue
            X = (A[xi][0] << (m - sh), A[xi][1] << (m - sh))
            X = (-X[1], -X[0]) if neg_x else X
            if wy or not fits32(*inner) or not fits32(*X) or not fits32(X[0] + (inner[0] >> sh), X[1] + (inner[1] >> sh)):
                continue
            ex = a[xi] if m == sh else f"{a[xi]} * {1 << (m - sh)}"
            if self._is_const(args, yi):
                return f"({_neg(ex) if neg_x else ex} + {self._klit(inner[0] >> sh)})"
            return f"({_neg(ex) if neg_x else ex} + (({_neg(ey) if neg_y else ey} + {h}) >> {sh}))"
        return None

    def _is_const(self, args: tuple[int, ...], i: int) -> bool:
        return bool(args) and self.p.ops[args[i]].kind == "const"

    def _klit(self, v: int) -> str:
        """A literal that comes from the op list's constants (a kernel argument when outlined)."""
        if self._ktok is None:
            lit = _int_lit(v)
            return f"({lit})" if v < 0 else lit
        self._ktok.append(v)
        return f"@K{len(self._ktok) - 1}@"

    def _q_add_half(self, k: str, a: list[str], d: dict[str, int], b: dict[str, Any]) -> str | None:
        """(x +- y + 1) >> 1 of two unshifted int32 operands without the int64 sum:
        (x >> 1) + (y >> 1) + ((x | y) & 1), and (x >> 1) - (y >> 1) + (x & ~y & 1), exactly."""
        n = b["n"]
        if n.sat or n.sh != 1 or d["sa"] != 0 or d["sb"] != 0:
            return None
        if k == "add":
            return f"(({a[0]} >> 1) + ({a[1]} >> 1) + (({a[0]} | {a[1]}) & 1))"
        return f"(({a[0]} >> 1) - ({a[1]} >> 1) + ({a[0]} & ~{a[1]} & 1))"

    def _q_mul_sign(self, o: Any, a: list[str], A: list[tuple[int, int]], d: dict[str, int],
                    b: dict[str, Any]) -> str | None:
        """sgn(x) 2^k times y, shifted by k: exactly y, -y or 0 (no multiplication)."""
        n = b["n"]
        if n.sat:
            return None
        for si, yi in ((0, 1), (1, 0)):
            so = self.p.ops[o.args[si]]
            if so.kind != "sgn" or o.args[0] == o.args[1]:
                continue
            one = self.q.op[so.id]["one"] if self.q is not None else 0
            if one != 1 << n.sh or A[yi][0] <= -(2**31):
                continue
            return f"({a[si]} > 0 ? {a[yi]} : ({a[si]} < 0 ? -{a[yi]} : 0))"
        return None

    def _q_mul_pow2(self, o: Any, a: list[str], A: list[tuple[int, int]], b: dict[str, Any]) -> str | None:
        """y times a constant +-2^k, narrowed by sh: the product's low k bits are 0, so
        round(+-y 2^(k - sh)) is +-y shifted by the literal sh - k (the half of the rounding
        moves with it exactly), in 32 bits where every intermediate fits."""
        assert self.q is not None
        n = b["n"]
        if n.sat or o.args[0] == o.args[1]:
            return None
        for ci, yi in ((1, 0), (0, 1)):
            if self.p.ops[o.args[ci]].kind != "const":
                continue
            raw = self.q.op[o.args[ci]]["raw"]
            if raw == 0 or abs(raw) & (abs(raw) - 1):
                continue
            neg = raw < 0
            Y = (-A[yi][1], -A[yi][0]) if neg else A[yi]
            if not fits32(*Y):
                continue
            y = f"(-{a[yi]})" if neg else a[yi]
            e, w = _shift_c(y, Y, n.sh - (abs(raw).bit_length() - 1), False)
            return None if w else e
        return None

    def _bound(self, expr: str, n: Any) -> str:
        """A clamp bound in the clamped value's format: saturated silently where it can exceed."""
        if n.sat and 0 < -n.sh <= 30:
            return f"hosmc_q_bound_up({expr}, {1 << (31 + n.sh)}, {1 << -n.sh})"
        if n.sat:
            return f"hosmc_q_bound({expr}, {n.sh})"
        return self._narrow(expr, False, n)

    def updates(self) -> list[str]:
        out = []
        for name, i in self.p.updates:
            o = self.p.ops[i]
            sh = self.q.update_shift.get(name, 0) if self.q is not None else 0
            if sh:  # the update's format differs from the state's: rescale (checked where it can exceed)
                from .qbounds import rescale as q_rescale

                out.append(f"s->{name} = {self._narrow(self.ref(i), False, q_rescale(self._qiv(i), sh))};")
                continue
            if o.kind == "acc_add" and self.q is None:
                continue  # updated in place (the step's statements)
            out.append(f"s->{name} = {self.ref(i)};")
        return out

    def outputs(self) -> list[str]:
        return [f"out->{v.name} = {self.ref(i)};" for v, i in self.p.outputs]

    def n_intermediate(self) -> int:
        return sum(1 for o in self.p.ops if o.kind not in ("input", "param", "state", "const"))


def _round_narrow(x: str, s: int) -> str:
    """C text of (int32_t)((x + 2^(s-1)) >> s) for an int64 x whose result provably fits int32,
    as (x >> s) plus bit s-1 of x (exactly the same value: the half carries into bit s iff bit
    s-1 is set). The rounding constant is not added to the 64-bit product, so a compiler cannot
    fuse it into a multiply-accumulate (SMLAL: 7 cycles on a Cortex-M3, SMULL 5), and the
    rounding bit is read from the low word where s <= 32."""
    return f"((int32_t)({x} >> {s}) + (int32_t)(({x} >> {s - 1}) & 1))"


def _shift_c(x: str, iv: tuple[int, int], s: int, wide: bool) -> tuple[str, bool]:
    """C text of hosmc_q_shift64(x, s) for a literal s (round half up when s > 0), and whether
    it is int64-typed: 32-bit where x and every intermediate provably fit in int32."""
    if s == 0:
        return x, wide
    if s > 0:
        h = 1 << (s - 1)
        if not wide and fits32(iv[0] + h, iv[1] + h) and iv != (0, 0):
            return f"(({x} + {h}) >> {s})", False
        xx = x if wide else f"(int64_t){x}"
        return f"(({xx} + ((int64_t)1 << {s - 1})) >> {s})", True
    k = -s
    out = (iv[0] << k, iv[1] << k)
    if not wide and k <= 30 and fits32(*out) and iv != (0, 0):
        return f"({x} * {1 << k})", False
    xx = x if wide else f"(int64_t){x}"
    return f"({xx} * ((int64_t)1 << {k}))", True


def banner(spec: Spec) -> str:
    return (f"Generated by hosmc-plc codegen {__version__} (SymPy {sympy.__version__}) from spec "
            f"{spec.source}, sha256 {spec.sha256()}.\n * Do not edit: regenerate with `make gen`.")


def render(spec: Spec, prog: Program, formats: list[str], ems: dict[str, FormatEmitter]) -> dict[str, str]:
    """File name -> text of every generated file for these formats (codegen.controller calls it
    with the controller's emitters)."""
    env = template_env()
    P = prog.name
    flags = [(f"{P.upper()}_FLAG_{n}", i, d) for i, (n, d) in enumerate(prog.flags)]
    ctx = dict(P=P, PU=P.upper(), banner=banner(spec), ems=ems, formats=formats, flags=flags,
               spec_hash=spec.sha256(), Ts=spec.controller.sample_time, version=__version__)
    out = {f"{P}.h": env.get_template("controller.h.jinja").render(**ctx)}
    for f in formats:
        out[f"{P}_{f}.c"] = env.get_template("controller.c.jinja").render(em=ems[f], fmt=f, **ctx)
        out[f"{P}_replay_{f}.c"] = env.get_template("replay.c.jinja").render(em=ems[f], fmt=f, **ctx)
    rt = files("codegen") / "runtime"
    out["hosmc_rt.h"] = (rt / "hosmc_rt.h").read_text()
    if "q" in formats:
        out["hosmc_q.h"] = (rt / "hosmc_q.h").read_text()
    return out
