"""Fast where it runs (issue 13): the generator's kernel entry points against their twins,
the portable square root, the raw bounds of the fixed-point program (codegen.qbounds) against
the values the reference computes, the input guard, the range-check count of --describe, and
the Cortex-M bench's bit-exact check (it must fail on a differing output)."""

from __future__ import annotations

import ctypes
import itertools
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen import kernels as K
from codegen.qbounds import saturation_sites
from codegen.controller import shipped
from codegen.spec import shipped_spec

ROOT = Path(__file__).resolve().parents[1]
RT = ROOT / "codegen" / "runtime"
WARN = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion",
        "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes", "-ffp-contract=off"]
SPECS = ["chain_r3_stable.toml", "chain_r3_paper.toml", "fowt_r3.toml"]

WRAP = """#include <stddef.h>
#include "hosmc_rt.h"
void w_le0_f32(const float *x, float *y, size_t n);
void w_le0_f32(const float *x, float *y, size_t n) { size_t i; for (i = 0; i < n; ++i) y[i] = hosmc_rt_exp_le0_f32(x[i]); }
void w_le0_f64(const double *x, double *y, size_t n);
void w_le0_f64(const double *x, double *y, size_t n) { size_t i; for (i = 0; i < n; ++i) y[i] = hosmc_rt_exp_le0_f64(x[i]); }
void w_sqrt_f32(const float *x, float *y, size_t n);
void w_sqrt_f32(const float *x, float *y, size_t n) { size_t i; for (i = 0; i < n; ++i) y[i] = hosmc_rt_sqrt_f32(x[i]); }
void w_sqrt_f64(const double *x, double *y, size_t n);
void w_sqrt_f64(const double *x, double *y, size_t n) { size_t i; for (i = 0; i < n; ++i) y[i] = hosmc_rt_sqrt_f64(x[i]); }
void w_m31(const int64_t *a, uint32_t *e, int32_t *k, size_t n);
void w_m31(const int64_t *a, uint32_t *e, int32_t *k, size_t n) { size_t i; for (i = 0; i < n; ++i) e[i] = hosmc_rt_exp_q_m31(a[i], &k[i]); }
void w_round(const uint32_t *e, const int32_t *sh, int32_t *y, size_t n);
void w_round(const uint32_t *e, const int32_t *sh, int32_t *y, size_t n) { size_t i; for (i = 0; i < n; ++i) y[i] = hosmc_rt_exp_q_round(e[i], sh[i]); }
void w_core(const int64_t *a, const int32_t *sh, int32_t *y, size_t n);
void w_core(const int64_t *a, const int32_t *sh, int32_t *y, size_t n) { size_t i; for (i = 0; i < n; ++i) y[i] = hosmc_rt_exp_q_core(a[i], sh[i]); }
"""


def _lib(tmp: Path, cc: str, extra: list[str]) -> ctypes.CDLL:
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed (make setup installs gcc and clang)")
    src = tmp / "w.c"
    src.write_text(WRAP)
    so = tmp / f"w_{cc}{''.join(extra)}.so"
    r = subprocess.run([cc, *WARN, "-fPIC", "-shared", "-I", str(RT), *extra, str(src), "-o", str(so)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return ctypes.CDLL(str(so))


def _call(fn, x: np.ndarray, out_dt) -> np.ndarray:
    x = np.ascontiguousarray(x)
    y = np.empty(x.shape, dtype=out_dt)
    fn(ctypes.c_void_p(x.ctypes.data), ctypes.c_void_p(y.ctypes.data), ctypes.c_size_t(x.size))
    return y


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.uint32 if a.dtype == np.float32 else np.uint64)


@pytest.fixture(scope="module", params=["gcc", "clang"])
def lib(request, tmp_path_factory):
    return _lib(tmp_path_factory.mktemp(request.param), request.param, [])


def test_exp_le0_equals_exp_on_its_domain(lib):
    from codegen.emit_c import EXP_NO_OVERFLOW
    assert EXP_NO_OVERFLOW == {"f32": 88.0, "f64": 709.0}
    rng = np.random.default_rng(13)
    # the domain: x <= 0, NaN, and positive x up to 88 / 709 (codegen.emit_c.EXP_NO_OVERFLOW)
    for dt, fn, lo, hi in ((np.float32, lib.w_le0_f32, -120.0, 88.0), (np.float64, lib.w_le0_f64, -800.0, 709.0)):
        x = np.concatenate([-rng.uniform(0, -lo, 20000), -rng.uniform(0, 1e-3, 2000),
                            -(10.0 ** rng.uniform(-40, 0, 2000)), rng.uniform(0, hi, 20000), rng.uniform(0, 1, 2000),
                            [0.0, -0.0, np.nan, -np.inf, lo, hi, float(K.EXP_F32_LO), float(K.EXP_F64_LO)]]).astype(dt)
        c = _call(fn, x, dt)
        py = (K.exp_le0_f32 if dt is np.float32 else K.exp_le0_f64)(x)
        assert np.array_equal(_bits(c), _bits(np.asarray(py, dtype=dt)))
        assert np.array_equal(_bits(c), _bits(np.asarray((K.exp_f32 if dt is np.float32 else K.exp_f64)(x), dtype=dt)))


@pytest.mark.parametrize("portable", [False, True])
def test_sqrt_f32_correctly_rounded_on_every_path(tmp_path, portable):
    """The hardware path (SQRTSS here) and the portable integer path both equal numpy's
    correctly rounded sqrt, which is the twin."""
    lib = _lib(tmp_path, "gcc", ["-DHOSMC_RT_PORTABLE_SQRT"] if portable else [])
    rng = np.random.default_rng(5)
    u = np.concatenate([rng.integers(0, 0x7F800000, 200000, dtype=np.uint32),
                        np.arange(0, 5000, dtype=np.uint32),  # zero and subnormals
                        np.array([0x007FFFFF, 0x00800000, 0x7F7FFFFF, 0x7F800000, 0x80000001, 0xFF800000,
                                  0x7FC00000, 0x3F800000, 0x40800000], dtype=np.uint32)])
    x = u.view(np.float32)
    c = _call(lib.w_sqrt_f32, x, np.float32)
    assert np.array_equal(_bits(c), _bits(np.asarray(K.sqrt_f32(x), dtype=np.float32)))
    pos = (x > 0) & np.isfinite(x)
    assert np.array_equal(c[pos], np.sqrt(x[pos]))


@pytest.mark.parametrize("portable", [False, True])
def test_sqrt_f64_correctly_rounded_on_every_path(tmp_path, portable):
    """float64 as float32: SQRTSD here, and the portable path (4 Heron steps and the exact
    integer rounding test), both equal numpy's correctly rounded sqrt, the twin; random bit
    patterns of every exponent, subnormals, exact squares and their neighbours."""
    lib = _lib(tmp_path, "gcc", ["-DHOSMC_RT_PORTABLE_SQRT"] if portable else [])
    rng = np.random.default_rng(6)
    r = rng.integers(1, 1 << 53, 100000, dtype=np.uint64).astype(np.float64)
    sq = r * r  # rounded squares: their roots sit next to ties of the rounding test
    u = np.concatenate([rng.integers(0, 0x7FF0000000000000, 300000, dtype=np.uint64),
                        np.arange(0, 5000, dtype=np.uint64),  # zero and subnormals
                        sq.view(np.uint64), np.nextafter(sq, 0).view(np.uint64),
                        np.nextafter(sq, np.inf).view(np.uint64),
                        np.array([0x000FFFFFFFFFFFFF, 0x0010000000000000, 0x7FEFFFFFFFFFFFFF, 0x7FF0000000000000,
                                  0x8000000000000001, 0xFFF0000000000000, 0x7FF8000000000000, 0x3FF0000000000000,
                                  0x4010000000000000], dtype=np.uint64)])
    x = u.view(np.float64)
    c = _call(lib.w_sqrt_f64, x, np.float64)
    assert np.array_equal(_bits(c), _bits(np.asarray(K.sqrt_f64(x), dtype=np.float64)))
    pos = (x > 0) & np.isfinite(x)
    assert np.array_equal(c[pos], np.sqrt(x[pos]))


def test_exp_q_core_and_rounding_equal_twins(lib):
    rng = np.random.default_rng(3)
    top = 22 << 56
    a = np.concatenate([rng.integers(0, top, 20000, dtype=np.int64), np.arange(0, 300, dtype=np.int64),
                        np.array([top, top - 1, 1 << 56, (1 << 55) * 3], dtype=np.int64)])
    e = np.empty(a.shape, dtype=np.uint32)
    k = np.empty(a.shape, dtype=np.int32)
    lib.w_m31(ctypes.c_void_p(a.ctypes.data), ctypes.c_void_p(e.ctypes.data), ctypes.c_void_p(k.ctypes.data),
              ctypes.c_size_t(a.size))
    twin = [K.exp_q_m31(int(v)) for v in a]
    assert [int(v) for v in e] == [t[0] for t in twin] and [int(v) for v in k] == [t[1] for t in twin]
    sh = rng.integers(1, 64, a.size).astype(np.int32)
    y = np.empty(a.shape, dtype=np.int32)
    lib.w_round(ctypes.c_void_p(e.ctypes.data), ctypes.c_void_p(sh.ctypes.data), ctypes.c_void_p(y.ctypes.data),
                ctypes.c_size_t(a.size))
    assert [int(v) for v in y] == [K.exp_q_round(int(ei), int(s)) for ei, s in zip(e, sh)]
    # the generated step's one call: the core and its rounding composed (sh + k >= 1)
    sh0 = (sh - k).clip(1 - k, 63 - k).astype(np.int32)
    yc = np.empty(a.shape, dtype=np.int32)
    lib.w_core(ctypes.c_void_p(a.ctypes.data), ctypes.c_void_p(sh0.ctypes.data), ctypes.c_void_p(yc.ctypes.data),
               ctypes.c_size_t(a.size))
    assert [int(v) for v in yc] == [K.exp_q_round(*(lambda t, s: (t[0], t[1] + s))(K.exp_q_m31(int(v)), int(s)))
                                    for v, s in zip(a, sh0)]
    # composed as the generated code composes them, they are exp_q
    for fx, fy in ((22, 30), (20, 16), (30, 1), (0, 30)):
        xs = [-int(v) for v in rng.integers(0, min(22 << fx, 2**31 - 1), 200)]
        for x in xs:
            ee, kk = K.exp_q_m31(-x << (56 - fx))
            assert K.exp_q_round(ee, kk + 31 - fy) == K.exp_q(x, fx, fy)


# ---------------------------------------------------------------- the raw bounds

def _corner_inputs(prog, ql, n_rand, rng):
    lo = np.array([ql.input_raw[v.name][0] for v in prog.inputs])
    hi = np.array([ql.input_raw[v.name][1] for v in prog.inputs])
    corners = np.array(list(itertools.product(*[(a, 0, b) for a, b in zip(lo, hi)])), dtype=np.int64)
    rand = rng.integers(lo, hi + 1, size=(n_rand, len(lo)))
    small = (rand // rng.integers(1, 10**6, size=(n_rand, 1)))
    return np.concatenate([corners, rand, small]).astype(np.int64)


@pytest.mark.parametrize("spec", SPECS)
def test_every_raw_value_lies_in_its_bound(spec):
    """Step the reference from corners and random inputs for a few steps (state carried) and
    check each op's raw value against codegen.qbounds' interval: the bounds that let the C
    drop its range checks hold for the values the arithmetic produces."""
    ctrl = shipped(spec)
    prog, ql = ctrl.program, ctrl.q
    ref = ctrl.reference("q")
    params = ref.default_params()
    rows = _corner_inputs(prog, ql, 3000, np.random.default_rng(11))
    state = ref.init_state(len(rows))
    checked = 0
    for _step in range(4):
        ins = {v.name: rows[:, i] for i, v in enumerate(prog.inputs)}
        flags = np.zeros(len(rows), dtype=np.int64)
        vals = ref._run_q(params, state, ins, flags, len(rows))
        for o, v, b in zip(prog.ops, vals, ql.bounds):
            if isinstance(v, tuple):
                v = v[0]
            v = np.asarray(v, dtype=np.int64) if np.asarray(v).dtype != bool else np.asarray(v).astype(np.int64)
            lo, hi = b["iv"]
            assert v.min() >= lo and v.max() <= hi, f"op {o.id} ({o.kind}): [{v.min()}, {v.max()}] not in [{lo}, {hi}]"
            checked += 1
        _out, state = ref.step(params, state, ins)
    assert checked == 4 * len(prog.ops)


def test_describe_counts_the_range_checks():
    spec = str(shipped_spec("chain_r3_stable.toml"))
    r = subprocess.run([sys.executable, "-m", "hosmc.cli", "replay", "--spec", spec, "--format", "q", "--describe"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rc = json.loads(r.stdout)["range_checks"]
    ctrl = shipped("chain_r3_stable.toml")
    prog = ctrl.program
    assert rc == saturation_sites(prog, ctrl.q.bounds)
    assert rc["input_guards"] == 3 and rc["checked_narrowings"] < rc["narrowings"] // 10
    assert rc["total"] == rc["input_guards"] + rc["checked_narrowings"] + rc["checked_clamp_bounds"]
    # the generated step has exactly that many checks
    text = "\n".join(ctrl.emitter("q").statements())
    n = text.count("hosmc_q_sat(") + text.count("hosmc_q_sat_up(") + text.count("hosmc_q_rescale(")
    assert n == rc["checked_narrowings"]
    assert text.count("hosmc_q_bound(") + text.count("hosmc_q_bound_up(") == rc["checked_clamp_bounds"]
    # every shift a literal: no helper that takes a shift count at run time
    assert not re.search(r"hosmc_q_(bound|rescale|shift64|add|sub|mul|neg|abs|upshift)\(", text)
    # every input is checked by the op list (inrange, clamp: codegen.lower.checked_inputs)
    assert text.count("_FLAG_IN_CLAMP;") == rc["input_guards"]


def test_out_of_range_input_is_clamped_and_flagged_like_the_c(tmp_path):
    from codegen.generate import generate_files
    from codegen.replay import build_c, encode_inputs
    ctrl = shipped("chain_r3_stable.toml")
    prog, ql = ctrl.program, ctrl.q
    generate_files(ctrl, ["q"], tmp_path / "g")
    exe = build_c(tmp_path / "g", ctrl, "q", tmp_path)
    hi = ql.input_raw["sigma1"][1]
    rows = np.array([[hi + 12345, 0, 0], [2**31 - 1, -(2**31), 7], [hi, 0, 0]], dtype=np.int64)
    res = subprocess.run([str(exe)], input=encode_inputs(ctrl, "q", rows), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    c = [line.split() for line in res.stdout.splitlines()]
    ref = ctrl.reference("q")
    st = ref.init_state(1)
    names = [v.name for v, _ in prog.outputs] + ["flags"]
    for row, rec in zip(rows, c):
        out, st = ref.step(ref.default_params(), st, {v.name: np.array([x]) for v, x in zip(prog.inputs, row)})
        assert [int(t, 16) for t in rec[:len(names)]] == [int(out[n][0]) & 0xFFFFFFFF for n in names]
    first = int(c[0][len(names) - 1], 16)
    assert first & (1 << prog.flag_bit("IN_CLAMP")), "an input just beyond its declared range must set IN_CLAMP"
    assert int(c[1][len(names) - 1], 16) & (1 << prog.flag_bit("IN_BAD")), "raw integer extremes: IN_BAD"
    assert c[0][:len(names) - 1] == c[2][:len(names) - 1]  # clamped to the range limit: as at the limit


# ---------------------------------------------------------------- the Cortex-M bench

def test_bench_target_is_bit_exact_and_fails_on_a_difference(tmp_path):
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc not installed (make bench-target installs gcc-arm-none-eabi)")
    pytest.importorskip("unicorn", reason="unicorn is in the test extra (make setup)")
    from bench.target import BenchError, Ours, measure_ours
    o = Ours("chain_r3_stable", "chain_r3_stable.toml", "q", 4)
    r = measure_ours(o, "m4f", "-O2", tmp_path)
    assert r.steps == 4 and r.cycles > r.instr > 100 and r.step_bytes > 500
    assert any(k.startswith("hosmc_rt_") for k in r.by_func)  # inlined kernels are attributed
    out, st = o.expected[2]
    o.expected[2] = (bytes([out[0] ^ 1]) + out[1:], st)
    with pytest.raises(BenchError, match="step 2, field u"):
        measure_ours(o, "m4f", "-O2", tmp_path / "bad")


STAGES = r"""#include <stdio.h>
#include <stdlib.h>
#include "hosmc_rt.h"
int main(int argc, char **argv)
{
    const uint64_t step = argc > 1 ? strtoull(argv[1], NULL, 10) : 1u;
    unsigned long bad = 0, n = 0;
    uint64_t t;
    for (t = (uint64_t)1 << 30; t < (uint64_t)1 << 32; t += step, n++) {
        const uint64_t s = hosmc_rt_p_isqrt32((uint32_t)t);
        bad += !(s * s <= t && (s + 1) * (s + 1) > t);
    }
    for (t = (uint64_t)1 << 28; t < (uint64_t)1 << 31; t += step, n++) {
        const uint64_t c = hosmc_rt_p_icbrt31((uint32_t)t);
        bad += !(c * c * c <= t && (c + 1) * (c + 1) * (c + 1) > t);
    }
    printf("%lu %lu\n", n, bad);
    return bad != 0;
}
"""


def test_integer_root_stages_over_their_domains(tmp_path):
    """The top-word stages of isqrt_u64 / icbrt_u64 (seed, Newton, correction) on every 61st
    value of their whole domains (HOSMC_EXHAUSTIVE=1: every value, about 2 minutes)."""
    import os
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed (make setup installs it)")
    src = tmp_path / "stages.c"
    src.write_text(STAGES)
    exe = tmp_path / "stages"
    r = subprocess.run(["gcc", *WARN, "-I", str(RT), str(src), "-o", str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    step = "1" if os.environ.get("HOSMC_EXHAUSTIVE") == "1" else "61"
    res = subprocess.run([str(exe), step], capture_output=True, text=True)
    n, bad = map(int, res.stdout.split())
    assert n > (3 << 30) // int(step) and bad == 0 and res.returncode == 0


# The kernels as they were before issue 13's fixed-point work on them (division by 3 as UDIV,
# a 64-bit range reduction, the rounding constant added to the Horner products): the new
# ones must return exactly the same value on every input.
ROOTS_OLD = r"""#include <stdio.h>
#include <stdlib.h>
#include "hosmc_rt.h"
static uint32_t old_icbrt31(uint32_t xh)
{
    uint32_t c = hosmc_rt_p_icbrt_seed[(xh >> 26) - 4u];
    c = (2u * c + xh / (c * c)) / 3u;
    c = (2u * c + xh / (c * c)) / 3u;
    if (c * c * c > xh) {
        c -= 1u;
    }
    return c;
}
static uint32_t old_icbrt_u64(uint64_t x)
{
    unsigned k;
    uint64_t m, R;
    uint32_t xh, c, c2, d, y, Y;
    if (x < 8u) {
        return x == 0u ? 0u : 1u;
    }
    k = hosmc_rt_p_clz64(x);
    k = k - k % 3u;
    m = x << k;
    xh = (uint32_t)(m >> 33);
    c = old_icbrt31(xh);
    c2 = c * c;
    R = m - ((uint64_t)(c2 * c) << 33);
    d = (uint32_t)(R >> 24) / ((3u * c2) >> 2);
    Y = c << 11;
    y = Y + d - (d * d + (Y >> 1)) / Y;
    if (y > 2642245u) {
        y = 2642245u;
    }
    if (hosmc_rt_p_cube_u64(y) > m) {
        y -= 1u;
    }
    if (y < 2642245u && hosmc_rt_p_cube_u64(y + 1u) <= m) {
        y += 1u;
    }
    return y >> (k / 3u);
}
static uint32_t old_exp_m31(int64_t A, int32_t *k)
{
    int64_t R, p1;
    int32_t kk, r, e, d;
    kk = (int32_t)(((A >> 28) * 387270501 + ((int64_t)1 << 55)) >> 56);
    R = A - (int64_t)kk * 49946518145322874;
    r = (int32_t)((R + ((int64_t)1 << 23)) >> 24);
    e = -427540;
    e = 2995690 + (int32_t)(((int64_t)e * r + ((int64_t)1 << 31)) >> 32);
    e = -17895586 + (int32_t)(((int64_t)e * r + ((int64_t)1 << 31)) >> 32);
    e = 89477484 + (int32_t)(((int64_t)e * r + ((int64_t)1 << 31)) >> 32);
    e = -357913944 + (int32_t)(((int64_t)e * r + ((int64_t)1 << 31)) >> 32);
    e = 1073741849 + (int32_t)(((int64_t)e * r + ((int64_t)1 << 31)) >> 32);
    d = (int32_t)(((int64_t)e * r + ((int64_t)1 << 31)) >> 32);
    p1 = (int64_t)d * r + ((r & 1) != 0 ? 0 : ((int64_t)1 << 31));
    *k = kk;
    return 2147483648u - (uint32_t)(r >> 1) + (uint32_t)(int32_t)(p1 >> 32);
}
static uint64_t rs = 88172645463325252u, sum = 0u;
static unsigned long n = 0, bad = 0;
static uint64_t rnd(void) { rs ^= rs << 13; rs ^= rs >> 7; rs ^= rs << 17; return rs; }
static void root(uint64_t x)
{
    const uint32_t c = hosmc_rt_icbrt_u64(x), s = hosmc_rt_isqrt_u64(x);
    const uint64_t s1 = (uint64_t)s + 1u;
    n++;
    bad += c != old_icbrt_u64(x);
    bad += !((uint64_t)s * s <= x && (s1 > 0xffffffffu || s1 * s1 > x));
    sum = sum * 31u + c * 7u + s;
}
static void ex(int64_t A)
{
    int32_t k1, k2;
    uint32_t e1, e2;
    if (A < 0 || A > ((int64_t)22 << 56)) { return; }
    e1 = old_exp_m31(A, &k1);
    e2 = hosmc_rt_exp_q_m31(A, &k2);
    n++;
    bad += e1 != e2 || k1 != k2;
    bad += hosmc_rt_exp_q_core(A, 1) != hosmc_rt_exp_q_round(e1, k1 + 1);
    sum = sum * 31u + e2 + (uint64_t)k2;
}
int main(int argc, char **argv)
{
    const long nrand = argc > 1 ? atol(argv[1]) : 1000000L;
    const int64_t L = 49946518145322874, MAX = (int64_t)22 << 56;
    uint64_t x, y;
    long i;
    int j, d;
    for (x = 0; x < 65536u; x++) { root(x); ex((int64_t)x); ex(MAX - (int64_t)x); ex((int64_t)x << 26); }
    for (j = 0; j < 64; j++) for (d = -2; d <= 2; d++) root(((uint64_t)1 << j) + (uint64_t)(int64_t)d);
    for (d = 0; d < 3; d++) root(UINT64_MAX - (uint64_t)d);
    for (y = 1; y <= 2642245u; y += 1u + y / 1024u) {
        const uint64_t c3 = y * y * y;
        root(c3 - 1u); root(c3); root(c3 + 1u);
    }
    for (j = 0; j <= 33; j++) for (d = -2000; d <= 2000; d++) {
        ex(j * L + L / 2 + d); ex(j * L + L / 2 + (int64_t)d * ((int64_t)1 << 26)); ex(j * L + (int64_t)d * ((int64_t)1 << 24));
    }
    for (i = 0; i < nrand; i++) {
        x = rnd();
        root(x >> (x & 63u));
        root(x);
        ex((int64_t)(x % ((uint64_t)MAX + 1u)));
        ex((int64_t)((x >> (x & 63u)) % ((uint64_t)MAX + 1u)) & ~(((int64_t)1 << 26) - 1));
    }
    printf("%lu %lu %llu\n", n, bad, (unsigned long long)sum);
    return bad != 0;
}
"""


def test_new_root_and_exp_kernels_equal_the_old_ones(tmp_path):
    """icbrt_u64 (division by 3 as a multiplication) and the exp_q core (32-bit range
    reduction, Horner products without the fused rounding constant) against their previous
    forms, and isqrt_u64 against its definition: every x < 2^16, 2^k + {-2..2}, the top of
    uint64, every y^3 +- 1 (y stepping by y/1024), the exp's k rounding boundaries and 10^6
    random inputs of random width; built with __builtin_clzll and with the portable count of
    leading zeros (-DHOSMC_RT_PORTABLE_CLZ), which must agree value for value."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed (make setup installs it)")
    src = tmp_path / "old.c"
    src.write_text(ROOTS_OLD)
    outs = []
    for extra in ([], ["-DHOSMC_RT_PORTABLE_CLZ"]):
        exe = tmp_path / f"old{len(outs)}"
        r = subprocess.run(["gcc", *WARN, *extra, "-I", str(RT), str(src), "-o", str(exe)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        res = subprocess.run([str(exe), "1000000"], capture_output=True, text=True)
        n, bad, checksum = map(int, res.stdout.split())
        assert n > 4_000_000 and bad == 0 and res.returncode == 0, res.stdout
        outs.append(checksum)
    assert outs[0] == outs[1]
