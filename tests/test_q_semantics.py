"""The fixed-point build held to what it means, not only to its twin (issue 14, item 1).

The C and the Python reference of the q format are compared bit for bit elsewhere; a bug made
in both (a rounding rule, a Q format one bit short, a flag bit) passes that comparison. Here
each is checked against an independent statement of the rule:

* every Q format is the widest that fits: f = 31 - e where max|value| = m 2^e, 1/2 <= m < 1
  (``math.frexp``), for every value whose format no kernel caps (``codegen/ranges.py``'s
  docstring: "the largest number of fraction bits f with max|value| 2^f < 2^31");
* every add, sub, mul, neg and abs of the reference, over a random closed-loop-like trajectory,
  equals its exact result rounded half up, floor((2 S + 2^sh) / 2^(sh + 1)) on Python ints,
  saturated to int32 (S the exact sum or product of the operands' raw integers);
* an input one LSB beyond its declared range, in the compiled C and in the reference, is clamped
  and sets the bit the header documents as ``<P>_FLAG_IN_CLAMP`` (the step's input check, issue
  12) and no undocumented bit.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest

from codegen.controller import shipped
from codegen.native import GeneratedLaw
from codegen.ranges import F_MAX, F_MIN

SPECS = ["fowt_r3.toml", "chain_r3_stable.toml"]
I32_MIN, I32_MAX = -(2**31), 2**31 - 1
#: kinds whose format is the widest that fits (kernels and comparisons have their own rules)
WIDEST_KINDS = ("add", "sub", "mul", "neg", "abs", "select", "const")


def widest(mag: float) -> int:
    """The largest f with mag 2^f < 2^31, exactly: mag = m 2^e with 1/2 <= m < 1 gives 31 - e."""
    _, e = math.frexp(mag)
    return 31 - e


@pytest.mark.parametrize("spec", SPECS)
def test_q_formats_are_the_widest_that_fit(spec: str) -> None:
    ctrl = shipped(spec)
    plan, p = ctrl.q.plan, ctrl.program
    checked = 0
    for o, f, iv in zip(p.ops, plan.op_frac, plan.intervals):
        if o.kind not in WIDEST_KINDS or iv.mag == 0 or not F_MIN <= widest(iv.mag) <= F_MAX:
            continue
        assert f == widest(iv.mag), f"{spec} op {o.id} ({o.kind}, |x| <= {iv.mag!r}): Q{f}, the widest is Q{widest(iv.mag)}"
        checked += 1
    for v in p.params + [s for s in p.states if not s.wide] + [i for i in p.inputs if i.frac is None]:
        mag = max(abs(v.lo), abs(v.hi))
        assert plan.var_frac[v.name] == widest(mag), f"{spec} {v.name}: Q{plan.var_frac[v.name]}, widest Q{widest(mag)}"
        checked += 1
    assert checked > 20


def _rhu_shift(S: np.ndarray, sh: int) -> np.ndarray:
    """S 2^-sh rounded half up, on Python ints (object arrays): floor((2S + 2^sh) / 2^(sh+1))."""
    if sh <= 0:
        return S * (1 << -sh)
    return (2 * S + (1 << sh)) // (1 << (sh + 1))


def _sat(v: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(v, I32_MIN), I32_MAX)


@pytest.mark.parametrize("spec", SPECS)
def test_reference_ops_round_half_up_to_the_exact_value(spec: str) -> None:
    ctrl = shipped(spec)
    ref = ctrl.reference("q")
    q, p = ctrl.q, ctrl.program
    rng = np.random.default_rng(14)
    n, steps = 64, 25
    params = ref.default_params()
    state = ref.init_state(n)
    counts = {"checked": 0, "inexact": 0, "roots": 0}
    walk = {v.name: rng.uniform(0, 1, n) for v in p.inputs}
    for _ in range(steps):
        ins = {}
        for v in p.inputs:  # a random walk inside the declared range (a few samples beyond it)
            walk[v.name] = np.clip(walk[v.name] + rng.normal(0, 0.05, n), -0.02, 1.02)
            lo, hi = q.input_raw[v.name]
            ins[v.name] = np.round(lo + walk[v.name] * (hi - lo)).astype(np.int64)
        flags = np.zeros(n, dtype=np.int64)
        val = ref._run_q(params, state, ins, flags, n)
        for o, d in zip(p.ops, q.op):
            if o.kind in ("sqrt", "cbrt", "root"):
                counts["roots"] += _check_root(spec, o, d, val)
                continue
            if o.kind not in ("add", "sub", "mul", "neg", "abs"):
                continue
            a = [np.asarray(val[i], dtype=object) for i in o.args]
            if o.kind in ("add", "sub"):
                if d["sa"] > 0 or d["sb"] > 0:
                    continue  # an operand is itself rounded before the sum: not one exact rounding
                x, y = a[0] * (1 << -d["sa"]), a[1] * (1 << -d["sb"])
                S = x + y if o.kind == "add" else x - y
            elif o.kind == "mul":
                S = a[0] * a[1]
            elif o.kind == "neg":
                S = -a[0]
            else:
                S = np.where(a[0] < 0, -a[0], a[0])
            want = _sat(_rhu_shift(S, d["sh"]))
            got = np.asarray(val[o.id], dtype=object)
            bad = np.nonzero(want != got)[0]
            assert not len(bad), (f"{spec} op {o.id} ({o.kind}, shift {d['sh']}): raw {got[bad[0]]}, "
                                  f"exact rounded half up {want[bad[0]]} (S = {S[bad[0]]})")
            counts["checked"] += n
            if d["sh"] > 0:
                counts["inexact"] += int(np.count_nonzero(S % (1 << d["sh"])))
        _, state = ref.step(params, state, ins)
    assert counts["checked"] > 1000 and counts["inexact"] > 100 and counts["roots"] > 100, counts


def _iroot(x: int, n: int) -> int:
    """floor(x^(1/n)) of an integer x >= 0 (math.isqrt, or bisection on integers)."""
    if n == 2:
        return math.isqrt(x)
    lo, hi = 0, 1 << (x.bit_length() // n + 1)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if mid**n <= x else (lo, mid - 1)
    return lo


def _check_root(spec: str, o: Any, d: dict[str, int], val: list[Any]) -> int:
    """A root op's raws against floor(y + 1/2), y = (a 2^s)^(1/n): (2y)^n = a 2^(s + n) is an
    integer when s + n >= 0, so floor(2y) is its integer root and floor(y + 1/2) = (floor(2y) + 1) // 2."""
    kind, n = o.kind, {"sqrt": 2, "cbrt": 3}.get(o.kind) or o.attr[0]
    sh = d["s"] + n
    if sh < 0:
        return 0  # the argument is truncated first: not one exact rounding
    args, got = val[o.args[0]], val[o.id]
    for a, g in zip(np.asarray(args).tolist(), np.asarray(got).tolist()):
        m = abs(a) if kind == "cbrt" else a
        y = (_iroot(m << sh, n) + 1) // 2 if m > 0 else 0
        want = -y if kind == "cbrt" and a < 0 else y
        assert g == want, f"{spec} op {o.id} ({kind}, s {d['s']}): root of raw {a} is {g}, rounded exactly {want}"
    return len(np.asarray(got).tolist())


def _flag_bit(ctrl_name: str, header: str, flag: str) -> int:
    m = re.search(rf"#define {ctrl_name.upper()}_FLAG_{flag} \(1u << (\d+)\)", header)
    assert m, f"the header no longer documents <P>_FLAG_{flag}"
    return 1 << int(m.group(1))


def _documented_bits(ctrl_name: str, header: str) -> int:
    return sum(1 << int(b) for b in re.findall(rf"#define {ctrl_name.upper()}_FLAG_\w+ \(1u << (\d+)\)", header))


@pytest.mark.parametrize("impl", ["c", "python"])
def test_an_input_beyond_its_range_sets_the_documented_clamp_bit(impl: str) -> None:
    ctrl = shipped("fowt_r3.toml")
    header = ctrl.texts[f"{ctrl.name}.h"]
    clamp_bit, documented = _flag_bit(ctrl.name, header, "IN_CLAMP"), _documented_bits(ctrl.name, header)
    q = ctrl.q
    mid = {v.name: (q.input_raw[v.name][0] + q.input_raw[v.name][1]) // 2 for v in ctrl.program.inputs}
    for v in ctrl.program.inputs:
        lo, hi = q.input_raw[v.name]
        for beyond in (hi + 1, lo - 1):
            if not I32_MIN <= beyond <= I32_MAX:
                continue
            law = GeneratedLaw(ctrl, "q", impl=impl)
            flags = int(law.raw_step({**mid, v.name: beyond})["flags"])
            assert flags & clamp_bit, f"{impl}: {v.name} = {beyond} beyond [{lo}, {hi}]: flags {flags:#x} lack IN_CLAMP {clamp_bit:#x}"
            assert not flags & ~documented, f"{impl}: {v.name}: undocumented flag bits {flags & ~documented:#x}"
