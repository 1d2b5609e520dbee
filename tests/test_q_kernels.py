"""The fixed-point kernels the region-3 law added (codegen/runtime/hosmc_q.h): hosmc_q_div and
hosmc_q_ratio, C (gcc and clang) == Python twin (codegen/fixedpoint.py) bit for bit, flags
included, and both == the exact rational result with the documented rounding (half up: ties
go towards +inf, for negatives too), saturation and zero rules."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codegen import fixedpoint as fx
from codegen.toolchain import C_FLAGS

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ROOT / "codegen" / "runtime"
I32_MIN, I32_MAX = -(2**31), 2**31 - 1
SAT = 1 << 31

WRAPPER = """#include <stddef.h>
#include <stdint.h>
#include "hosmc_q.h"
void w_div(const int32_t *a, const int32_t *b, int s, int32_t *y, uint32_t *fl, size_t n);
void w_div(const int32_t *a, const int32_t *b, int s, int32_t *y, uint32_t *fl, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        /* as codegen.emit_c prints the div op: num = a 2^s (s > 0), den = b 2^-s (s < 0) */
        const int64_t num = s > 0 ? (int64_t)a[i] * ((int64_t)1 << s) : (int64_t)a[i];
        const int64_t den = s < 0 ? (int64_t)b[i] * ((int64_t)1 << -s) : (int64_t)b[i];
        fl[i] = 0u;
        y[i] = hosmc_q_div(num, den, &fl[i]);
    }
}
void w_ratio(const int32_t *a, const int32_t *b, int sa, int sb, int32_t *y, size_t n);
void w_ratio(const int32_t *a, const int32_t *b, int sa, int sb, int32_t *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) { y[i] = hosmc_q_ratio(a[i], b[i], sa, sb); }
}
"""


@pytest.fixture(scope="module", params=["gcc", "clang"])
def lib(request, tmp_path_factory):
    cc = request.param
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed (make setup installs it)")
    d = tmp_path_factory.mktemp(f"qk_{cc}")
    (d / "w.c").write_text(WRAPPER)
    so = d / "w.so"
    res = subprocess.run([cc, *C_FLAGS, "-fPIC", "-shared", "-I", str(RUNTIME), str(d / "w.c"), "-o", str(so)],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr.strip() == "", res.stderr
    h = ctypes.CDLL(str(so))
    p = ctypes.c_void_p
    h.w_div.argtypes = [p, p, ctypes.c_int, p, p, ctypes.c_size_t]
    h.w_ratio.argtypes = [p, p, ctypes.c_int, ctypes.c_int, p, ctypes.c_size_t]
    return h


def c_div(lib, a, b, s):
    a, b = (np.ascontiguousarray(np.asarray(v, dtype=np.int32)) for v in (a, b))
    y = np.empty(a.shape, np.int32)
    fl = np.empty(a.shape, np.uint32)
    lib.w_div(a.ctypes.data, b.ctypes.data, s, y.ctypes.data, fl.ctypes.data, a.size)
    return y.astype(np.int64), fl.astype(np.int64)


def c_ratio(lib, a, b, sa, sb):
    a, b = (np.ascontiguousarray(np.asarray(v, dtype=np.int32)) for v in (a, b))
    y = np.empty(a.shape, np.int32)
    lib.w_ratio(a.ctypes.data, b.ctypes.data, sa, sb, y.ctypes.data, a.size)
    return y.astype(np.int64)


def py_div(a, b, s):
    fl = np.zeros(np.shape(a), dtype=np.int64)
    y = fx.div(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64), s, fl)
    return np.asarray(y, dtype=np.int64), fl


def exact_div(a: int, b: int, s: int) -> tuple[int, int]:
    """round(a 2^s / b) half up (floor(x + 1/2)), saturated; b = 0: by the sign of a (0/0 = 0)."""
    num, den = (a << s, b) if s >= 0 else (a, b << -s)
    if den == 0:
        return (0, 0) if num == 0 else ((I32_MAX if num > 0 else I32_MIN), SAT)
    v = math.floor(Fraction(num, den) + Fraction(1, 2))
    if v > I32_MAX:
        return I32_MAX, SAT
    if v < I32_MIN:
        return I32_MIN, SAT
    return v, 0


def exact_ratio(a: int, b: int, sa: int, sb: int) -> int:
    """The documented result: 0 for a = 0, b = 0 or differing signs; 2^30 when |a| 2^sa >= |b| 2^sb;
    else (floor(A 2^31 / B) + 1) // 2 after the common normalisation of B below 2^32."""
    if a == 0 or b == 0 or (a < 0) != (b < 0):
        return 0
    A, B = abs(a) << sa, abs(b) << sb
    if A >= B:
        return 1 << 30
    while B >> 32:
        A, B = A >> 1, B >> 1
    return ((A << 31) // B + 1) >> 1


EDGES = [0, 1, -1, 2, -2, 3, -3, 7, -7, 1000, -1000, 2**20, -(2**20), I32_MAX, I32_MIN, I32_MAX - 1, I32_MIN + 1]


@pytest.mark.parametrize("s", [-30, -12, -1, 0, 1, 5, 16, 30])
def test_div_edges_exact_c_and_twin(lib, s):
    pairs = [(a, b) for a in EDGES for b in EDGES]
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    yc, fc = c_div(lib, a, b, s)
    yp, fp = py_div(a, b, s)
    want = [exact_div(int(x), int(z), s) for x, z in pairs]
    assert yc.tolist() == [w[0] for w in want], "C differs from the exact rounding"
    assert fc.tolist() == [w[1] for w in want], "C flags differ from the exact saturation"
    assert yp.tolist() == yc.tolist() and fp.tolist() == fc.tolist(), "twin differs from C"


def test_div_ties_round_half_up_for_both_signs(lib):
    # x.5 exactly: 5/2 -> 3, -5/2 -> -2, 1/2 -> 1, -1/2 -> 0, 3/-2 -> -1, -3/-2 -> 2
    a = np.array([5, -5, 1, -1, 3, -3, 7, -7])
    b = np.array([2, 2, 2, 2, -2, -2, 2, 2])
    want = [3, -2, 1, 0, -1, 2, 4, -3]
    for y, fl in (c_div(lib, a, b, 0), py_div(a, b, 0)):
        assert y.tolist() == want and fl.tolist() == [0] * len(want)
    # just below and above a tie stay on their side
    yc, _ = c_div(lib, np.array([-2, -3, 2, 3]), np.array([5, 5, 5, 5]), 0)  # -0.4 -0.6 0.4 0.6
    assert yc.tolist() == [0, -1, 0, 1]


def test_div_saturation_and_zero_divisor_flag_exactly(lib):
    a = np.array([I32_MAX, I32_MIN, 5, -5, 0, 1, -1])
    b = np.array([1, 1, 0, 0, 0, 1, 1])
    yc, fc = c_div(lib, a, b, 30)
    assert yc.tolist() == [I32_MAX, I32_MIN, I32_MAX, I32_MIN, 0, 2**30, -(2**30)]
    assert fc.tolist() == [SAT, SAT, SAT, SAT, 0, 0, 0]
    # -2^31 is representable: -(2^31 - 1/2) rounds half up to -2^31 + 0 ... exactly at the edge
    yc, fc = c_div(lib, np.array([I32_MIN]), np.array([1]), 0)
    assert yc.tolist() == [I32_MIN] and fc.tolist() == [0]
    yc, fc = c_div(lib, np.array([I32_MIN]), np.array([-1]), 0)  # +2^31 does not fit
    assert yc.tolist() == [I32_MAX] and fc.tolist() == [SAT]
    yp, fp = py_div(np.array([I32_MIN]), np.array([-1]), 0)
    assert yp.tolist() == [I32_MAX] and fp.tolist() == [SAT]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(I32_MIN, I32_MAX), st.integers(I32_MIN, I32_MAX)), min_size=1, max_size=50),
       st.integers(-30, 30))
def test_div_random_exact(pairs, s):
    lib_ = _gcc_lib()
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    yc, fc = c_div(lib_, a, b, s)
    yp, fp = py_div(a, b, s)
    want = [exact_div(int(x), int(z), s) for x, z in pairs]
    assert list(zip(yc.tolist(), fc.tolist())) == want
    assert yp.tolist() == yc.tolist() and fp.tolist() == fc.tolist()


@pytest.mark.parametrize("sa,sb", [(0, 0), (0, 31), (31, 0), (12, 3), (30, 30), (1, 17)])
def test_ratio_edges_exact_c_and_twin(lib, sa, sb):
    pairs = [(a, b) for a in EDGES for b in EDGES]
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    yc = c_ratio(lib, a, b, sa, sb)
    yp = np.asarray(fx.ratio(a, b, sa, sb), dtype=np.int64)
    want = [exact_ratio(int(x), int(z), sa, sb) for x, z in pairs]
    assert yc.tolist() == want
    assert yp.tolist() == want
    assert yc.min() >= 0 and yc.max() <= 2**30  # always in [0, 1] in Q1.30


def test_ratio_rules():
    # signs differ or a zero operand: 0; |a| >= |b|: exactly one; ties of the last bit round up
    a = np.array([3, -3, 0, 3, 5, -5, 1, 1])
    b = np.array([-4, 4, 4, 0, 5, -4, 2, 3])
    y = np.asarray(fx.ratio(a, b, 0, 0)).tolist()
    assert y[:6] == [0, 0, 0, 0, 2**30, 2**30]
    assert y[6] == 2**29  # 1/2 exactly
    assert abs(Fraction(y[7], 2**30) - Fraction(1, 3)) <= Fraction(1, 2**31)  # within half an LSB


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(I32_MIN, I32_MAX), st.integers(I32_MIN, I32_MAX)), min_size=1, max_size=50),
       st.integers(0, 31), st.integers(0, 31))
def test_ratio_random_exact_and_close_to_the_quotient(pairs, sa, sb):
    lib_ = _gcc_lib()
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    yc = c_ratio(lib_, a, b, sa, sb)
    assert yc.tolist() == np.asarray(fx.ratio(a, b, sa, sb), dtype=np.int64).tolist()
    for (x, z), y in zip(pairs, yc.tolist()):
        assert y == exact_ratio(x, z, sa, sb)
        if x and z and (x < 0) == (z < 0):
            q = min(Fraction(abs(x) << sa, abs(z) << sb), Fraction(1))
            # the normalisation drops at most 31 low bits of a 63-bit divisor: a few LSBs of Q1.30
            assert abs(Fraction(y, 2**30) - q) <= Fraction(4, 2**30)


_GCC: list = []


def _gcc_lib():
    """The gcc build for the hypothesis tests (fixtures do not mix with @given)."""
    if not _GCC:
        if shutil.which("gcc") is None:
            pytest.skip("gcc is not installed (make setup installs it)")
        import tempfile

        d = Path(tempfile.mkdtemp(prefix="qk_hyp_"))
        (d / "w.c").write_text(WRAPPER)
        so = d / "w.so"
        subprocess.run(["gcc", *C_FLAGS, "-fPIC", "-shared", "-I", str(RUNTIME), str(d / "w.c"), "-o", str(so)],
                       check=True, capture_output=True)
        h = ctypes.CDLL(str(so))
        p = ctypes.c_void_p
        h.w_div.argtypes = [p, p, ctypes.c_int, p, p, ctypes.c_size_t]
        h.w_ratio.argtypes = [p, p, ctypes.c_int, ctypes.c_int, p, ctypes.c_size_t]
        _GCC.append(h)
    return _GCC[0]
