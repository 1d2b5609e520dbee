"""Runtime kernels: C (codegen/runtime/hosmc_rt.h) == Python twin (codegen/kernels.py) bit for
bit, accuracy against mpmath, warning-free builds with gcc and clang, a sanitizer build, and
no libm symbol in an object that uses every kernel.

The C side is a small wrapper library (array loops over every kernel) compiled into a temp
dir and loaded with ctypes; the sanitizer build is a standalone driver that reads the same
inputs from a file and writes its outputs, compared bit for bit too.

``python tests/test_kernels.py --measure`` prints the accuracy table of docs/kernels.md
(larger samples; not part of the test run).
"""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import sys
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from codegen import kernels as K  # noqa: E402
from codegen.toolchain import C_FLAGS  # noqa: E402

try:
    import mpmath as mp
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover - the test extra is part of make setup
    mp = None

HEADER_DIR = ROOT / "codegen" / "runtime"
WARN = list(C_FLAGS)

# --------------------------------------------------------------------------------------------
# The C wrapper: one array loop per kernel, plus an optional file driver (sanitizer build).


@dataclass(frozen=True)
class Kern:
    name: str  # C name without the hosmc_rt_ prefix
    ctype: str  # element type of x
    rtype: str  # element type of y
    params: int  # number of unsigned parameters after x (0, 1 or 2)


KERNS = [
    Kern("sqrt_f32", "float", "float", 0),
    Kern("sqrt_f64", "double", "double", 0),
    Kern("cbrt_f32", "float", "float", 0),
    Kern("cbrt_f64", "double", "double", 0),
    Kern("exp_f32", "float", "float", 0),
    Kern("exp_f64", "double", "double", 0),
    Kern("root_f32", "float", "float", 1),
    Kern("root_f64", "double", "double", 1),
    Kern("isqrt_u64", "uint64_t", "uint32_t", 0),
    Kern("icbrt_u64", "uint64_t", "uint32_t", 0),
    Kern("iroot_u64", "uint64_t", "uint32_t", 1),
    Kern("exp_q", "int32_t", "int32_t", 2),
]
NP = {"float": np.float32, "double": np.float64, "uint64_t": np.uint64, "uint32_t": np.uint32,
      "int32_t": np.int32}
CT = {"float": ctypes.c_float, "double": ctypes.c_double, "uint64_t": ctypes.c_uint64,
      "uint32_t": ctypes.c_uint32, "int32_t": ctypes.c_int32}


def wrapper_source(with_main: bool) -> str:
    lines = ["#include <stddef.h>", "#include \"hosmc_rt.h\"", ""]
    for k in KERNS:
        ps = "".join(f", unsigned p{i}" for i in range(k.params))
        args = "".join(f", p{i}" for i in range(k.params))
        lines += [
            f"void w_{k.name}(const {k.ctype} *x, {k.rtype} *y, size_t n{ps});",
            f"void w_{k.name}(const {k.ctype} *x, {k.rtype} *y, size_t n{ps})",
            "{",
            "    size_t i;",
            f"    for (i = 0; i < n; ++i) y[i] = hosmc_rt_{k.name}(x[i]{args});",
            "}",
            "",
        ]
    if with_main:
        # driver: argv = kernel-index p0 p1 infile outfile; infile holds raw x values
        lines += ["#include <stdio.h>", "#include <stdlib.h>", "",
                  "int main(int argc, char **argv)", "{",
                  "    FILE *f; long len; size_t n; void *x; void *y; int k; unsigned p0, p1;",
                  "    if (argc != 6) return 2;",
                  "    k = atoi(argv[1]); p0 = (unsigned)atoi(argv[2]);"
                  " p1 = (unsigned)atoi(argv[3]);",
                  "    (void)p0; (void)p1;",
                  "    f = fopen(argv[4], \"rb\"); if (!f) return 3;",
                  "    fseek(f, 0, SEEK_END); len = ftell(f); fseek(f, 0, SEEK_SET);",
                  "    x = malloc((size_t)len + 8); y = malloc((size_t)len * 2 + 8);",
                  "    if (!x || !y) return 4;",
                  "    if (fread(x, 1, (size_t)len, f) != (size_t)len) return 5;",
                  "    fclose(f);",
                  "    switch (k) {"]
        for i, k in enumerate(KERNS):
            size = f"sizeof({k.ctype})"
            ps = "".join(f", p{j}" for j in range(k.params))
            lines.append(
                f"    case {i}: n = (size_t)len / {size}; w_{k.name}(({k.ctype} *)x, "
                f"({k.rtype} *)y, n{ps}); len = (long)(n * sizeof({k.rtype})); break;")
        lines += ["    default: return 6;", "    }",
                  "    f = fopen(argv[5], \"wb\"); if (!f) return 7;",
                  "    fwrite(y, 1, (size_t)len, f); fclose(f); free(x); free(y);",
                  "    return 0;", "}", ""]
    return "\n".join(lines)


def have(cc: str) -> bool:
    return shutil.which(cc) is not None


def compile_c(cc: str, out: Path, extra: list[str], with_main: bool = False) -> Path:
    src = out.with_suffix(".c")
    src.write_text(wrapper_source(with_main))
    cmd = [cc, *WARN, "-I", str(HEADER_DIR), *extra, str(src), "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stdout}\n{res.stderr}"
    assert res.stderr.strip() == "", res.stderr
    return out


class CLib:
    def __init__(self, path: Path) -> None:
        self.lib = ctypes.CDLL(str(path))
        self.kerns = {k.name: k for k in KERNS}
        for k in KERNS:
            fn = getattr(self.lib, f"w_{k.name}")
            fn.restype = None
            fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t] + \
                [ctypes.c_uint] * k.params

    def __call__(self, name: str, x: Any, *params: int) -> np.ndarray:
        k = self.kerns[name]
        xa = np.ascontiguousarray(np.atleast_1d(np.asarray(x, dtype=NP[k.ctype])))
        y = np.empty(xa.shape, dtype=NP[k.rtype])
        getattr(self.lib, f"w_{k.name}")(xa.ctypes.data, y.ctypes.data, xa.size, *params)
        return y


@pytest.fixture(scope="session")
def build_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("hosmc_rt")


@pytest.fixture(scope="session", params=["gcc", "clang"])
def clib(request: pytest.FixtureRequest, build_dir: Path) -> CLib:
    cc = request.param
    if not have(cc):
        pytest.skip(f"{cc} not installed (make setup installs it)")
    return CLib(compile_c(cc, build_dir / f"w_{cc}.so", ["-fPIC", "-shared"]))


# --------------------------------------------------------------------------------------------
# Inputs: edge values and random bit patterns over the whole domain.

def f32_edges() -> np.ndarray:
    v = [0.0, -0.0, 1.0, -1.0, 2.0, 0.5, 3.0, 8.0, 27.0, 1e-45, 1.4e-45, 1e-40, 1e-38,
         1.1754942e-38, 1.17549435e-38, 1.1754944e-38, 1e-30, 1e-10, 1e-7, 1e-5, 0.1,
         0.3466, 0.35, 0.7, 1.5, 10.0, 87.0, 88.0, 88.5, 88.72, 89.0, 1e10, 1e30, 1e38,
         3.4028235e38, np.inf, -np.inf, np.nan]
    a = np.array(v, dtype=np.float32)
    bits = np.array([0x00000001, 0x007FFFFF, 0x00800000, 0x00800001, 0x7F7FFFFF, 0x3F7FFFFF,
                     0x3F800001, 0x7FC00000, 0x7F800001, 0xFFC00000], dtype=np.uint32)
    a = np.concatenate([a, bits.view(np.float32), K.EXP_F32_LO, K.EXP_F32_HI,
                        np.nextafter(K.EXP_F32_LO, np.float32(-1e9)),
                        np.nextafter(K.EXP_F32_HI, np.float32(1e9))], axis=None)
    return np.concatenate([a, -a]).astype(np.float32)


def f64_edges() -> np.ndarray:
    v = [0.0, -0.0, 1.0, 2.0, 0.5, 3.0, 8.0, 27.0, 5e-324, 1e-310, 2.2250738585072014e-308,
         2.225073858507201e-308, 1e-300, 1e-100, 1e-20, 1e-10, 0.1, 0.3466, 0.7, 1.5, 10.0,
         700.0, 708.0, 709.0, 709.78, 710.0, 1e100, 1e300, 1.7976931348623157e308,
         np.inf, np.nan]
    a = np.array(v, dtype=np.float64)
    bits = np.array([0x1, 0x000FFFFFFFFFFFFF, 0x0010000000000000, 0x7FEFFFFFFFFFFFFF,
                     0x3FEFFFFFFFFFFFFF, 0x3FF0000000000001, 0x7FF8000000000000],
                    dtype=np.uint64)
    a = np.concatenate([a, bits.view(np.float64), [K.EXP_F64_LO, K.EXP_F64_HI,
                        np.nextafter(K.EXP_F64_LO, -1e9), np.nextafter(K.EXP_F64_HI, 1e9)]])
    return np.concatenate([a, -a]).astype(np.float64)


def random_bits(dt: type, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if dt is np.float32:
        return rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32).view(np.float32)
    return rng.integers(0, 2**64 - 1, n, dtype=np.uint64, endpoint=True).view(np.float64)


def random_uniform(dt: type, lo: float, hi: float, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(lo, hi, n).astype(dt)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a = np.asarray(a)
    b = np.asarray(b)
    ui = np.uint32 if a.dtype == np.float32 else np.uint64
    return a.dtype == b.dtype and a.shape == b.shape and bool(np.all(a.view(ui) == b.view(ui)))


def first_diff(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> str:
    ui = np.uint32 if a.dtype == np.float32 else np.uint64
    i = int(np.flatnonzero(a.view(ui) != b.view(ui))[0])
    return f"x={x[i]!r} ({float(x[i]).hex()}): C={a[i]!r} py={b[i]!r}"


FLOAT_KERNS = ["sqrt_f32", "sqrt_f64", "cbrt_f32", "cbrt_f64", "exp_f32", "exp_f64"]


def float_inputs(name: str, seed: int = 1) -> np.ndarray:
    dt = np.float32 if name.endswith("f32") else np.float64
    edges = f32_edges() if dt is np.float32 else f64_edges()
    parts = [edges, random_bits(dt, 20000, seed)]
    if name.startswith("exp"):
        hi = 89.0 if dt is np.float32 else 710.0
        parts += [random_uniform(dt, -hi, hi, 20000, seed + 1),
                  random_uniform(dt, -20, 0, 20000, seed + 2),
                  random_uniform(dt, -1, 1, 5000, seed + 3)]
    else:
        parts += [random_uniform(dt, 0, 10, 10000, seed + 1),
                  random_uniform(dt, -1e-3, 1e-3, 5000, seed + 2)]
    return np.concatenate(parts).astype(dt)


# --------------------------------------------------------------------------------------------
# Bit-exactness.

@pytest.mark.parametrize("name", FLOAT_KERNS)
def test_float_kernel_bits_equal_twin(clib: CLib, name: str) -> None:
    x = float_inputs(name)
    c = clib(name, x)
    py = getattr(K, name)(x)
    assert same_bits(c, py), first_diff(x, c, py)


@pytest.mark.parametrize("name", FLOAT_KERNS)
def test_float_twin_scalar_matches_array(name: str) -> None:
    dt = np.float32 if name.endswith("f32") else np.float64
    fn = getattr(K, name)
    x = float_inputs(name)[:200]
    arr = fn(x)
    for xi, yi in zip(x, arr):
        s = fn(dt(xi))
        assert isinstance(s, dt), type(s)
        assert same_bits(np.array([s]), np.array([yi]))
    assert fn(x.reshape(20, 10)).shape == (20, 10)
    # Python float input is rounded to the type first, like a C call would do.
    assert same_bits(np.array([fn(0.3)]), np.array([fn(dt(0.3))]))


@pytest.mark.parametrize("dt", ["f32", "f64"])
@pytest.mark.parametrize("n", range(0, 19))
def test_root_bits_equal_twin(clib: CLib, dt: str, n: int) -> None:
    name = f"root_{dt}"
    x = float_inputs(f"sqrt_{dt}", seed=n)
    c = clib(name, x, n)
    py = getattr(K, name)(x, n)
    assert same_bits(c, py), f"n={n} " + first_diff(x, c, py)


# --------------------------------------------------------------------------------------------
# Integer kernels: C == exact Python == vectorised twin.

def u64_edges(n: int) -> np.ndarray:
    """0, 1, 2^k - 1, 2^k, 2^k + 1, and y^n - 1, y^n, y^n + 1 around every magnitude."""
    vals = {0, 1, 2, 3, (1 << 64) - 1, (1 << 64) - 2, (1 << 63) - 1, 1 << 63}
    for k in range(1, 64):
        vals |= {(1 << k) - 1, 1 << k, (1 << k) + 1}
    ymax = K._iroot_scalar((1 << 64) - 1, n)
    ys = {1, 2, 3, ymax, ymax - 1} | {int(round(2 ** (e / 4))) for e in range(4 * 64 // n)}
    for y in ys:
        for d in (-1, 0, 1):
            v = y**n + d
            if 0 <= v < 1 << 64:
                vals.add(v)
    rng = np.random.default_rng(n)
    rand = rng.integers(0, 2**64 - 1, 3000, dtype=np.uint64, endpoint=True)
    shifts = rng.integers(0, 64, 3000).astype(np.uint64)
    return np.concatenate([np.array(sorted(vals), dtype=np.uint64), rand, rand >> shifts])


@pytest.mark.parametrize("n", range(0, 18))
def test_iroot_exact(clib: CLib, n: int) -> None:
    x = u64_edges(min(max(n, 2), 16))
    if n == 2:
        c = clib("isqrt_u64", x)
        assert np.array_equal(K.isqrt_u64(x), c.astype(np.int64))
        assert [math.isqrt(int(v)) for v in x] == c.tolist()
    if n == 3:
        c = clib("icbrt_u64", x)
        assert np.array_equal(K.icbrt_u64(x), c.astype(np.int64))
    c = clib("iroot_u64", x, n)
    nn = min(max(n, 2), 16)
    exact = [K._iroot_scalar(int(v), nn) for v in x]
    assert c.tolist() == exact
    assert K.iroot_u64(x, n).tolist() == exact
    assert all(y**nn <= int(v) < (y + 1) ** nn for y, v in zip(exact[:300], x[:300]))
    # scalar twins and int64 input
    assert [K.iroot_u64(int(v), n) for v in x[:50]] == exact[:50]
    small = x[x < np.uint64(1 << 63)].astype(np.int64)
    assert np.array_equal(K.iroot_u64(small, n), np.array(
        [K._iroot_scalar(int(v), nn) for v in small], dtype=np.int64))


def exp_q_inputs(fx: int) -> np.ndarray:
    lim = 22 << fx
    vals = {0, 1, 5, -1, -2, -3, 2**31 - 1, -(2**31), -(2**31) + 1}
    for v in (lim, lim - 1, lim + 1, 1 << fx, (1 << fx) - 1, 1 << (fx + 1)):
        if v < 2**31:
            vals |= {-v, v}
    rng = np.random.default_rng(fx)
    hi = min(lim + 2, 2**31)
    r = -rng.integers(0, hi, 3000)
    return np.concatenate([np.array(sorted(vals)), r]).astype(np.int32)


@pytest.mark.parametrize("fx", [0, 1, 5, 12, 16, 20, 24, 28, 29, 30, 31])
def test_exp_q_bits_equal_twin(clib: CLib, fx: int) -> None:
    x = exp_q_inputs(fx)
    for fy in [0, 1, 2, 8, 15, 16, 24, 29, 30, 31]:
        c = clib("exp_q", x, fx, fy)
        py = K.exp_q(x.astype(np.int64), fx, fy)
        assert np.array_equal(c.astype(np.int64), py), (fx, fy)
        assert [K.exp_q(int(v), fx, fy) for v in x[:40]] == c[:40].tolist()


# --------------------------------------------------------------------------------------------
# Hypothesis: C == twin anywhere in the domain.

FLOAT_ST = {32: st.floats(width=32, allow_nan=True, allow_infinity=True),
            64: st.floats(width=64, allow_nan=True, allow_infinity=True)}


@pytest.fixture(scope="module")
def gcc_lib(build_dir: Path) -> CLib:
    if not have("gcc"):
        pytest.skip("gcc not installed")
    return CLib(compile_c("gcc", build_dir / "w_hyp.so", ["-fPIC", "-shared"]))


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(x32=FLOAT_ST[32], x64=FLOAT_ST[64], n=st.integers(2, 16))
def test_hypothesis_float_bits(gcc_lib: CLib, x32: float, x64: float, n: int) -> None:
    for name in FLOAT_KERNS + ["root_f32", "root_f64"]:
        dt = np.float32 if name.endswith("f32") else np.float64
        x = np.array([x32 if dt is np.float32 else x64], dtype=dt)
        args = (n,) if name.startswith("root") else ()
        c = gcc_lib(name, x, *args)
        py = np.atleast_1d(getattr(K, name)(x[0], *args))
        assert same_bits(c, py), (name, x, c, py)


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(x=st.integers(0, 2**64 - 1), n=st.integers(2, 16), xq=st.integers(-(2**31), 2**31 - 1),
       fx=st.integers(0, 30), fy=st.integers(1, 30))
def test_hypothesis_integer(gcc_lib: CLib, x: int, n: int, xq: int, fx: int, fy: int) -> None:
    xa = np.array([x], dtype=np.uint64)
    assert int(gcc_lib("iroot_u64", xa, n)[0]) == K.iroot_u64(x, n)
    assert int(gcc_lib("isqrt_u64", xa)[0]) == math.isqrt(x)
    assert int(gcc_lib("icbrt_u64", xa)[0]) == K.icbrt_u64(x)
    assert int(gcc_lib("exp_q", np.array([xq], dtype=np.int32), fx, fy)[0]) == K.exp_q(xq, fx, fy)


# --------------------------------------------------------------------------------------------
# Accuracy against mpmath (documented bounds, see docs/kernels.md).

# the bounds docs/kernels.md states, per kernel (sqrt_f32 is correctly rounded)
ULP_BOUND = {"sqrt_f32": 0.5, "sqrt_f64": 0.5, "cbrt_f32": 0.873, "cbrt_f64": 0.667,
             "exp_f32": 0.938, "exp_f64": 0.933, "root_f32": 1.02, "root_f64": 1.02}
EXP_Q_BOUND = {30: 0.94, 26: 0.526, 16: 0.5}  # LSB


def ulp_error(y: float, exact: Any, bits: int) -> float:
    p, emin = (24, -149) if bits == 32 else (53, -1074)
    if exact == 0:
        return 0.0 if y == 0 else math.inf
    _, e = mp.frexp(exact)  # exact = m 2^e, m in [0.5, 1)
    ulp = mp.ldexp(1, max(int(e) - p, emin))
    return float(abs(mp.mpf(y) - exact) / ulp)


def reference(name: str, x: float, n: int = 0) -> Any:
    kind = name.split("_")[0]
    if kind == "sqrt":
        return mp.sqrt(x)
    if kind == "cbrt":
        return mp.cbrt(x) if x >= 0 else -mp.cbrt(-x)
    if kind == "exp":
        return mp.exp(x)
    return mp.root(x, n)


def accuracy_samples(name: str, count: int, seed: int) -> np.ndarray:
    dt = np.float32 if name.endswith("f32") else np.float64
    rng = np.random.default_rng(seed)
    if name.startswith("exp"):
        lo = float(K.EXP_F32_LO if dt is np.float32 else K.EXP_F64_LO)
        hi = float(K.EXP_F32_HI if dt is np.float32 else K.EXP_F64_HI)
        x = np.concatenate([rng.uniform(lo, hi, count // 2), rng.uniform(-30, 0, count // 4),
                            rng.uniform(-1, 1, count // 4)]).astype(dt)
        return x[(x >= lo) & (x <= hi)]
    bits = random_bits(dt, count * 3, seed)
    x = bits[np.isfinite(bits)]
    if not name.startswith("cbrt"):
        x = np.abs(x)
    return x[:count]


@pytest.mark.parametrize("name", FLOAT_KERNS + [f"root_f{b}:{n}" for b in (32, 64)
                                                for n in (4, 5, 7, 16)])
def test_accuracy_against_mpmath(name: str) -> None:
    mp.mp.prec = 200
    base, _, ns = name.partition(":")
    n = int(ns or 0)
    bits = 32 if base.endswith("f32") else 64
    x = accuracy_samples(base.replace("root", "sqrt"), 1500, seed=zlib.crc32(name.encode()) % 1000)  # fixed, never hash()
    y = getattr(K, base)(x, n) if n else getattr(K, base)(x)
    worst = max(ulp_error(float(yi), reference(base, float(xi), n), bits)
                for xi, yi in zip(x, y))
    assert worst <= ULP_BOUND[base], (name, worst)


@pytest.mark.parametrize("fy", [30, 26, 16])
def test_exp_q_accuracy_against_mpmath(fy: int) -> None:
    mp.mp.prec = 120
    worst = 0.0
    for fx in (0, 8, 16, 24, 30):
        x = exp_q_inputs(fx)[:600]
        y = K.exp_q(x.astype(np.int64), fx, fy)
        for xi, yi in zip(x.tolist(), y.tolist()):
            exact = mp.exp(mp.mpf(min(xi, 0)) / 2**fx) * 2**fy
            worst = max(worst, float(abs(yi - exact)))
    assert worst <= EXP_Q_BOUND[fy], (fy, worst)


# --------------------------------------------------------------------------------------------
# Builds: sanitizers, no libm.

def test_sanitizer_build_same_bits(build_dir: Path) -> None:
    if not have("gcc"):
        pytest.skip("gcc not installed")
    exe = compile_c("gcc", build_dir / "drv_san", ["-O1", "-g", "-fno-omit-frame-pointer",
                    "-fsanitize=undefined,address", "-fno-sanitize-recover=all"],
                    with_main=True)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="halt_on_error=1")
    cases: list[tuple[int, tuple[int, int], np.ndarray, Callable[[np.ndarray], Any]]] = []
    for i, k in enumerate(KERNS):
        if k.ctype in ("float", "double"):
            x = float_inputs(k.name.replace("root", "sqrt"))[:6000]
            ps = [(n, 0) for n in ((2, 3, 5, 16) if k.params else (0,))]
        elif k.name == "exp_q":
            x = exp_q_inputs(30)
            ps = [(fx, fy) for fx in (0, 16, 30) for fy in (1, 30)]
        else:
            x = u64_edges(5)
            ps = [(n, 0) for n in ((4, 5, 16) if k.params else (0,))]
        for p in ps:
            cases.append((i, p, x, lambda xx, k=k, p=p: getattr(K, k.name)(
                xx.astype(np.int64) if k.name == "exp_q" else xx, *p[:k.params])))
    for i, p, x, twin in cases:
        fin, fout = build_dir / "in.bin", build_dir / "out.bin"
        fin.write_bytes(np.ascontiguousarray(x).tobytes())
        res = subprocess.run([str(exe), str(i), str(p[0]), str(p[1]), str(fin), str(fout)],
                             capture_output=True, text=True, env=env)
        assert res.returncode == 0 and res.stderr == "", (KERNS[i].name, res.stderr[-2000:])
        y = np.frombuffer(fout.read_bytes(), dtype=NP[KERNS[i].rtype])
        py = np.asarray(twin(x))
        if y.dtype.kind == "f":
            assert same_bits(y, py.astype(y.dtype)), (KERNS[i].name, p)
        else:
            assert np.array_equal(y.astype(np.int64), py.astype(np.int64)), (KERNS[i].name, p)


LIBM = {"sqrt", "sqrtf", "cbrt", "cbrtf", "exp", "expf", "exp2", "exp2f", "pow", "powf", "log",
        "logf", "log2", "log2f", "ldexp", "ldexpf", "frexp", "scalbn", "fma", "fmaf", "expm1"}


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_object_has_no_libm_symbols(build_dir: Path, cc: str, opt: str) -> None:
    if not have(cc) or not have("nm"):
        pytest.skip(f"{cc} or nm not installed")
    obj = compile_c(cc, build_dir / f"all_{cc}{opt}.o", ["-c", opt])
    und = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
    syms = {line.split()[-1] for line in und.stdout.splitlines() if line.strip()}
    assert not syms & LIBM, syms & LIBM
    assert syms <= {"memcpy"}, syms  # memcpy only at -O0 (bit casts), never libm
    defined = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    assert all(f"w_{k.name}" in defined for k in KERNS)


def test_header_abi_and_prefix() -> None:
    text = (HEADER_DIR / "hosmc_rt.h").read_text()
    assert "#define HOSMC_RT_ABI 3" in text and K.HOSMC_RT_ABI == 3
    includes = [ln for ln in text.splitlines() if ln.startswith("#include")]
    assert includes == ["#include <stdint.h>", "#include <string.h>"]
    import re
    funcs = re.findall(r"^(?:static inline|HOSMC_RT_P_SIZE_OUTLINE) \w+ (\w+)\(", text, re.M)
    assert funcs and all(f.startswith("hosmc_rt_") for f in funcs)
    public = {f[len("hosmc_rt_"):] for f in funcs if not f.startswith("hosmc_rt_p_")}
    # the generator's entry points (exp without its overflow branch, the fixed-point exp's core
    # and rounding) are checked against their twins in tests/test_target.py; the accumulator
    # step (acc_add) and the sign-bit abs by every bit-for-bit test of a generated step
    assert public == {k.name for k in KERNS} | {"exp_le0_f32", "exp_le0_f64", "exp_q_m31", "exp_q_round",
                                                "exp_q_core", "acc_add_f32", "acc_add_f64", "abs_f32", "abs_f64"}


def test_sqrt_f64_scalar_path_equals_the_array_twin() -> None:
    """One Python float takes the scalar path (the ECU's |w|): the same bits as the array path."""
    rng = np.random.default_rng(21)
    xs = np.concatenate([rng.uniform(0, 1e6, 2000), 10.0 ** rng.uniform(-320, 300, 2000),
                         [0.0, -0.0, -1.0, 5e-324, 2.2250738585072014e-308, 1.0, 2.0, float("inf"), float("nan")]])
    arr = K.sqrt_f64(xs)
    for x, want in zip(xs.tolist(), arr.tolist()):
        got = K.sqrt_f64(float(x))
        assert type(got) is float and (got == want or (got != got and want != want)), x
