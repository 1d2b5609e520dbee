"""``codegen/runtime/hosmc_q.h``'s helpers called from C, held to exact values computed here.

The expected values are not the Python twin's (``codegen.fixedpoint``): each helper's documented
meaning is evaluated exactly with ``fractions.Fraction`` and integer roots (``math.isqrt``, an
integer n-th root by bisection): v 2^-sh rounded half up (floor(x + 1/2)), saturated to int32,
and the saturation flag the controller header promises (``<P>_FLAG_Q_SAT``, read from
``codegen/templates/controller.h.jinja``) OR-ed into a flags word that already holds other bits.
So a rounding rule, a saturation bound or a flag bit changed in the header, and in its twin
alike, fails here. The cases are the edges: ties (x.5 of both signs), negatives, the int32 and
int64 limits, inputs that saturate by one LSB and inputs one LSB inside.

One C program prints every case's value and flags word; it is compiled with the project's flags
(``-Werror``) by gcc, and by clang with ``-fsanitize=address,undefined`` (UB aborts), and both
builds must print exactly the expected lines.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import pytest

from codegen.toolchain import C_FLAGS

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ROOT / "codegen" / "runtime"
I32_MIN, I32_MAX = -(2**31), 2**31 - 1
I64_MIN, I64_MAX = -(2**63), 2**63 - 1
FLAGS_IN = 0x5  # other bits already set: a helper ORs its flag in, it never clears


def documented_sat_flag() -> int:
    """The bit the controller header documents for a saturated narrowing (<P>_FLAG_Q_SAT)."""
    text = (ROOT / "codegen" / "templates" / "controller.h.jinja").read_text()
    m = re.search(r"_FLAG_Q_SAT \(1u << (\d+)\)", text)
    assert m, "controller.h.jinja no longer defines <P>_FLAG_Q_SAT"
    return 1 << int(m.group(1))


SAT = documented_sat_flag()


# ---- the exact meaning of each helper ------------------------------------------------------

def rhu(x: Fraction) -> int:
    """Round half up: floor(x + 1/2), exactly."""
    return math.floor(x + Fraction(1, 2))


def scaled(v: int, sh: int) -> int:
    """v 2^-sh, rounded half up (exact for sh <= 0)."""
    return rhu(Fraction(v) / Fraction(2) ** sh)


def sat32(v: int) -> tuple[int, int]:
    """(v saturated to int32, the flag word after it)."""
    if v > I32_MAX:
        return I32_MAX, FLAGS_IN | SAT
    if v < I32_MIN:
        return I32_MIN, FLAGS_IN | SAT
    return v, FLAGS_IN


def clamp(v: int, lo: int, hi: int, bit: int) -> tuple[int, int]:
    if v < lo:
        return lo, FLAGS_IN | bit
    if v > hi:
        return hi, FLAGS_IN | bit
    return v, FLAGS_IN


def div(num: int, den: int) -> tuple[int, int]:
    """round(num / den) half up, saturated; den = 0 saturates by the sign of num (0 / 0 = 0)."""
    if den == 0:
        return (0, FLAGS_IN) if num == 0 else ((I32_MAX if num > 0 else I32_MIN), FLAGS_IN | SAT)
    return sat32(rhu(Fraction(num, den)))


def ratio(a: int, b: int, sa: int, sb: int) -> int:
    """a / b in [0, 1] as Q1.30, as documented: 0 for a = 0, b = 0 or opposite signs; 2^30 where
    |a| 2^sa >= |b| 2^sb; else both shifted right together until the divisor is below 2^32, then
    (floor(A 2^31 / B) + 1) / 2 (floor)."""
    if a == 0 or b == 0 or (a < 0) != (b < 0):
        return 0
    big_a, big_b = abs(a) << sa, abs(b) << sb
    if big_a >= big_b:
        return 1 << 30
    while big_b >= 1 << 32:
        big_a, big_b = big_a >> 1, big_b >> 1
    return ((big_a << 31) // big_b + 1) >> 1


def iroot(x: int, n: int) -> int:
    """floor(x^(1/n)) for an integer x >= 0, by bisection on integers."""
    lo, hi = 0, 1 << (x.bit_length() // n + 1)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if mid**n <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


def round_root(x: Fraction, n: int) -> int:
    """floor(x^(1/n) + 1/2) for x >= 0: the largest y with (y - 1/2)^n <= x, exactly."""
    y = iroot(math.floor(x), n) + 1
    while y > 0 and Fraction(2 * y - 1, 2) ** n > x:
        y -= 1
    return y


# ---- the cases: C call and expected (value, flags) -----------------------------------------

def lit(v: int, ctype: str) -> str:
    if ctype == "int64_t":
        return "INT64_MIN" if v == I64_MIN else f"INT64_C({v})"
    if ctype == "int32_t":
        return "INT32_MIN" if v == I32_MIN else f"(int32_t){v}"
    if ctype == "uint32_t":
        return f"(uint32_t){v}u"
    return str(v)


@dataclass(frozen=True)
class Case:
    call: str  #: C expression, flags in `f`
    value: int
    flags: int = FLAGS_IN

    def expected(self) -> str:
        return f"{self.value} {self.flags}"


def cases() -> list[Case]:
    out: list[Case] = []
    # saturation to int32, one LSB either side of each limit
    for v in (0, -1, 1, I32_MAX, I32_MAX + 1, I32_MIN, I32_MIN - 1, 2**62, -(2**62), I64_MAX, I64_MIN):
        out.append(Case(f"hosmc_q_sat({lit(v, 'int64_t')}, &f)", *sat32(v)))
    # v * 2^k with the range check |v| < 2^(31-k) before the multiplication
    for k in (1, 5, 30):
        lim = 1 << (31 - k)
        for v in (lim - 1, lim, -lim, -lim - 1, 0, -3, 2**40, -(2**40)):
            out.append(Case(f"hosmc_q_sat_up({lit(v, 'int64_t')}, INT64_C({lim}), INT64_C({1 << k}), &f)",
                            *sat32(v * (1 << k))))
    # accumulator projection to [-lim, lim] with its own bit
    for v in (0, 100, 101, -100, -101, 2**61, -(2**61)):
        out.append(Case(f"hosmc_q_acc_clamp({lit(v, 'int64_t')}, INT64_C(100), 1u << 3, &f)",
                        *clamp(v, -100, 100, 1 << 3)))
    # shifts: ties of both signs, exact left shifts
    for v in (0, 1, -1, 2, 3, -3, 5, -5, 6, -6, 7, -7, 2**61 + 2**20, -(2**61) - 2**20, I32_MIN, I32_MAX):
        for sh in (1, 2, 3, 21, 40, 0, -1, -3):
            if abs(v) * 2 ** max(-sh, 0) >= 2**62:
                continue
            out.append(Case(f"hosmc_q_shift64({lit(v, 'int64_t')}, {sh})", scaled(v, sh)))
    # narrowing with a shift either way: saturation by one LSB, ties at the boundary
    for v, sh in [(2**31, 0), (2**31 - 1, 0), (2**32 - 1, 1), (2**32 - 2, 1), (2**32, 1), (-(2**32) - 1, 1),
                  (-(2**32) - 2, 1), (-(2**32), 1), (-(2**32) + 1, 1), (2**30, -1), (2**30 - 1, -1),
                  (-(2**30), -1), (-(2**30) - 1, -1), (1, -31), (0, -31), (-1, -40), (3, 1), (-3, 1),
                  (-5, 2), (-6, 2), (-7, 2), (2**45 + 2**13, 14), (-(2**45) - 2**13, 14), (2**46 + 2**15 - 1, 15)]:
        out.append(Case(f"hosmc_q_rescale({lit(v, 'int64_t')}, {sh}, &f)", *sat32(scaled(v, sh))))
    # add / sub: each operand aligned (rounded if sa > 0), the sum narrowed
    for a, sa, b, sb, sh in [(3, 0, 0, 0, 1), (-3, 0, 0, 0, 1), (I32_MAX, 0, I32_MAX, 0, 1), (I32_MAX, 0, 1, 0, 0),
                             (I32_MIN, 0, -1, 0, 0), (I32_MIN, 0, I32_MIN, 0, 1), (5, 1, 5, 1, 0),
                             (-5, 1, -5, 1, 0), (1, -20, -3, 0, 4), (7, -3, -9, 2, -2), (I32_MAX, -31, 0, 0, 31)]:
        s = scaled(a, sa) + scaled(b, sb)
        d = scaled(a, sa) - scaled(b, sb)
        args = f"{lit(a, 'int32_t')}, {sa}, {lit(b, 'int32_t')}, {sb}, {sh}"
        out.append(Case(f"hosmc_q_add({args}, &f)", *sat32(scaled(s, sh))))
        out.append(Case(f"hosmc_q_sub({args}, &f)", *sat32(scaled(d, sh))))
    # products: rounded once, ties, the most negative square
    for a, b, sh in [(3, 1, 1), (-3, 1, 1), (3, -1, 1), (I32_MIN, I32_MIN, 31), (I32_MIN, I32_MIN, 32),
                     (I32_MIN, I32_MAX, 31), (I32_MAX, I32_MAX, 31), (I32_MAX, I32_MAX, 32), (46341, 46341, 0),
                     (46340, 46340, 0), (-46341, 46341, 0), (12345, -6789, 7), (-7, 7, 3), (2, 3, -2)]:
        out.append(Case(f"hosmc_q_mul({lit(a, 'int32_t')}, {lit(b, 'int32_t')}, {sh}, &f)",
                        *sat32(scaled(a * b, sh))))
    # negation and absolute value: INT32_MIN saturates unless it is shifted down
    for a in (I32_MIN, I32_MAX, -1, 0, 1, -3, 3):
        for sh in (0, 1, -1):
            out.append(Case(f"hosmc_q_neg({lit(a, 'int32_t')}, {sh}, &f)", *sat32(scaled(-a, sh))))
            out.append(Case(f"hosmc_q_abs({lit(a, 'int32_t')}, {sh}, &f)", *sat32(scaled(abs(a), sh))))
    for a in (I32_MIN, -1, 0, 1, I32_MAX):
        out.append(Case(f"hosmc_q_sgn({lit(a, 'int32_t')}, (int32_t){1 << 20})",
                        (a > 0) * (1 << 20) - (a < 0) * (1 << 20)))
    for x, sh in [(0, 0), (1, 63), (3, 62), (2**62, 1), (12345, -3), (I64_MAX, -62), (7, 0)]:
        u = (x << sh) % 2**64 if sh >= 0 else x >> -sh  # uint64 result, printed as long long
        out.append(Case(f"hosmc_q_upshift({lit(x, 'int64_t')}, {sh})", u - 2**64 if u >= 2**63 else u))
    # roots: round(root(a 2^s)) exactly; ties are impossible (the root of an integer is never k + 1/2)
    for a in (I32_MIN, -1, 0, 1, 2, 3, 4, 5, 6, 1000, 2**30, I32_MAX):
        for s in (0, 1, 8, 29):
            want = round_root(Fraction(a) * 2**s, 2) if a > 0 else 0
            out.append(Case(f"hosmc_q_sqrt({lit(a, 'int32_t')}, {s})", want))
        for s in (0, 2, 29):
            c = round_root(Fraction(abs(a)) * 2**s, 3)
            out.append(Case(f"hosmc_q_cbrt({lit(a, 'int32_t')}, {s})", -c if a < 0 else c))
        for n, s in ((4, 0), (5, 25), (7, 20), (16, 0)):
            want = round_root(Fraction(a) * 2**s, n) if a > 0 else 0
            out.append(Case(f"hosmc_q_root({lit(a, 'int32_t')}, {n}u, {s})", want))
    # the whole input domain (issue 12: hosmc_q_cbrt(INT32_MIN, 30) gave 0, the argument 2^64
    # wrapped): exact while 2^n |a| 2^s < 2^64, INT32_MIN at s = 30 included (2^64 is no
    # cube); beyond, the argument saturates at 2^64 - 1 and so does the result
    for a, s in DOMAIN_ROOTS:
        out.append(Case(f"hosmc_q_cbrt({lit(a, 'int32_t')}, {s})", domain_root(a, s, 3)))
        out.append(Case(f"hosmc_q_sqrt({lit(a, 'int32_t')}, {s})", domain_root(a, s, 2)))
        out.append(Case(f"hosmc_q_root({lit(a, 'int32_t')}, 5u, {s})", domain_root(a, s, 5)))
    for x, sh in [(1, 64), (1, 200), (3, 63), (I64_MAX, 1), (0, 100), (I64_MAX, -63), (I64_MAX, -100)]:
        u = min(x << sh, 2**64 - 1) if sh >= 0 else x >> min(-sh, 63)
        out.append(Case(f"hosmc_q_upshift({lit(x, 'int64_t')}, {sh})", u - 2**64 if u >= 2**63 else u))
    # a bound moved into another format: saturated, never flagged
    for v, sh in [(I32_MAX, -1), (I32_MIN, -1), (5, 1), (-5, 1), (-6, 2), (1 << 29, -1)]:
        out.append(Case(f"hosmc_q_bound({lit(v, 'int32_t')}, {sh})", sat32(scaled(v, sh))[0]))
    for v in (0, 1, -1, (1 << 24) - 1, 1 << 24, -(1 << 24), -(1 << 24) - 1, I32_MAX, I32_MIN):
        for k in (1, 7, 30):
            out.append(Case(f"hosmc_q_bound_up({lit(v, 'int32_t')}, {1 << (31 - k)}, {1 << k})",
                            sat32(scaled(v, -k))[0]))
    for a in (-11, -10, 0, 10, 11, I32_MIN, I32_MAX):
        out.append(Case(f"hosmc_q_clamp({lit(a, 'int32_t')}, (int32_t)-10, (int32_t)10, 1u << 4, &f)",
                        *clamp(a, -10, 10, 1 << 4)))
    # accumulator step: acc + round(g h 2^-sh), clamped
    for acc, g, h, sh, lim in [(0, 3, 1, 1, 100), (0, -3, 1, 1, 100), (99, 3, 1, 1, 100), (99, 2, 1, 1, 100),
                               (-99, -3, 1, 1, 100), (-100, -1, 1, 1, 100), (2**60, I32_MAX, I32_MAX, 0, 2**61),
                               (-(2**60), I32_MIN, I32_MAX, 0, 2**61), (7, 5, -7, 3, 2**40)]:
        out.append(Case(f"hosmc_q_acc_add({lit(acc, 'int64_t')}, {lit(g, 'int32_t')}, {lit(h, 'int32_t')}, "
                        f"{sh}, {lit(lim, 'int64_t')}, 1u << 2, &f)",
                        *clamp(acc + scaled(g * h, sh), -lim, lim, 1 << 2)))
    # division: ties of both signs, the int32 ends by one LSB, the int64 ends, a zero divisor
    for num, den in [(7, 2), (-7, 2), (5, -2), (-5, -2), (1, 3), (2, 3), (-2, 3), (0, 5), (0, 0), (3, 0),
                     (-3, 0), (2**31 - 1, 1), (2**31, 1), (-(2**31), 1), (-(2**31) - 1, 1),
                     (4294967295, 2), (-4294967297, 2), (-4294967295, 2), (2**62, 2**31),
                     (-(2**62), 2**31), (I64_MAX, 1), (I64_MIN, 1), (I64_MIN, -1), (I64_MAX, I64_MIN)]:
        out.append(Case(f"hosmc_q_div({lit(num, 'int64_t')}, {lit(den, 'int64_t')}, &f)", *div(num, den)))
    # ratio: halves and thirds, signs, zeros, equal and larger numerators, the shift ends
    for a, b, sa, sb in [(1, 2, 0, 0), (1, 3, 0, 0), (2, 3, 0, 0), (-1, -2, 0, 0), (1, -2, 0, 0), (0, 5, 0, 0),
                         (5, 0, 0, 0), (3, 3, 0, 0), (4, 3, 0, 0), (I32_MIN, I32_MIN, 0, 0), (I32_MAX, I32_MIN, 0, 0),
                         (1, I32_MIN, 31, 0), (1, I32_MAX, 31, 31), (I32_MAX - 1, I32_MAX, 0, 0),
                         (12345, I32_MAX, 0, 31), (-7, -(2**20), 20, 3), (I32_MAX, I32_MAX, 30, 31)]:
        out.append(Case(f"hosmc_q_ratio({lit(a, 'int32_t')}, {lit(b, 'int32_t')}, {sa}, {sb})",
                        ratio(a, b, sa, sb)))
    return out


#: (a, s) at and beyond the end of the roots' exact domain
DOMAIN_ROOTS = [(I32_MIN, 30), (I32_MAX, 30), (I32_MAX, 31), (I32_MIN, 31), (I32_MIN, 40), (1, 61), (1, 62),
                (I32_MAX, 61), (5, 90), (I32_MIN, 200)]


def domain_root(a: int, s: int, n: int) -> int:
    """hosmc_q_cbrt (n = 3, signed), _sqrt (2) or _root (n), as hosmc_q.h documents them for
    every a and s: round(root(|a| 2^s)) where 2^n |a| 2^s < 2^64, else the argument saturated."""
    if n != 3 and a <= 0:
        return 0
    x = abs(a) << (s + n)
    if x >= 2**64:
        x = 2**64 - 1
    r = iroot(x, n)
    r = (r + 1) >> 1
    r = min(r, I32_MAX) if n == 2 else r
    return -r if a < 0 else r


CASES = cases()


def program(cs: list[Case]) -> str:
    body = "\n".join(f"    f = {FLAGS_IN}u; r = (long long)({c.call}); "
                     f"printf(\"%lld %lu\\n\", r, (unsigned long)f);" for c in cs)
    return ("#include <stdint.h>\n#include <stdio.h>\n#include \"hosmc_q.h\"\n\n"
            "int main(void)\n{\n    uint32_t f;\n    long long r;\n" + body +
            "\n    (void)f;\n    return 0;\n}\n")


def expected_lines() -> list[str]:
    return [c.expected() for c in CASES]


BUILDS = {
    "gcc": ("gcc", [*C_FLAGS]),
    "clang-asan-ubsan": ("clang", [*C_FLAGS, "-O1", "-g", "-fsanitize=address,undefined",
                                   "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]),
}


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("hosmc_q_c")
    src = d / "hosmc_q_cases.c"
    src.write_text(program(CASES))
    return src


def test_the_cases_cover_every_helper() -> None:
    text = (RUNTIME / "hosmc_q.h").read_text()
    helpers = set(re.findall(r"static inline \w+ (hosmc_q_\w+)\(", text))
    called = {m for c in CASES for m in re.findall(r"(hosmc_q_\w+)\(", c.call)}
    assert helpers and helpers <= called, f"helpers without a case: {sorted(helpers - called)}"
    assert any(c.flags & SAT for c in CASES) and any(c.flags == FLAGS_IN for c in CASES)


@pytest.mark.parametrize("build", sorted(BUILDS))
def test_helpers_give_the_exact_values_and_flags(build: str, source: Path) -> None:
    cc, flags = BUILDS[build]
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed (make setup installs it)")
    exe = source.with_name(f"cases_{build}")
    res = subprocess.run([cc, *flags, f"-I{RUNTIME}", str(source), "-o", str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, f"{build}: the helpers do not compile cleanly:\n{res.stderr[-3000:]}"
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and not run.stderr, f"{build}: exit {run.returncode}\n{run.stderr[-3000:]}"
    got = run.stdout.splitlines()
    want = expected_lines()
    assert len(got) == len(want)
    bad = [(c.call, w, g) for c, w, g in zip(CASES, want, got) if w != g]
    assert not bad, f"{build}: {len(bad)} of {len(CASES)} cases differ, first: {bad[:5]}"


def test_roots_exact_at_the_domain_end_and_twin_agrees() -> None:
    """cbrt(INT32_MIN, 30) is the exact rounded root (it was 0), and codegen.fixedpoint, the
    reference's twin of these helpers, gives what hosmc_q.h documents on the domain cases."""
    import numpy as np

    from codegen import fixedpoint as fx

    assert domain_root(I32_MIN, 30, 3) == -round_root(Fraction(2**61), 3) != 0
    assert domain_root(I32_MAX, 31, 2) == round_root(Fraction(I32_MAX) * 2**31, 2)
    for a, s in DOMAIN_ROOTS:
        x = np.array([a], dtype=np.int64)
        assert int(fx.cbrt(x, s)[0]) == domain_root(a, s, 3), (a, s)
        assert int(fx.sqrt(x, s)[0]) == domain_root(a, s, 2), (a, s)
        assert int(fx.root(x, 5, s)[0]) == domain_root(a, s, 5), (a, s)
