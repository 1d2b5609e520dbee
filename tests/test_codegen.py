"""Generated C: golden files, strict compilers, no libm, and bit-for-bit equality with the
Python reference through the replay contract (random trajectories, a closed loop of the
normalised chain, range corners, sanitizers, restart from a copied state)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from codegen.controller import shipped
from codegen.generate import generate_files
from codegen.native import GeneratedLaw
from codegen.replay import build_c, encode_inputs
from codegen.rounding import round_half_up_array
from codegen.spec import shipped_spec
from codegen.toolchain import C_FLAGS

ROOT = Path(__file__).resolve().parents[1]
SPECS = ["chain_r3_stable.toml", "chain_r3_paper.toml", "fowt_r3.toml", "fowt_r2_implicit.toml"]  # hosmc.make_gen.SHIPPED
# The implicit r = 3 chain (24 unrolled Illinois steps) is a spec, not shipped C: clang -O2 takes
# minutes on its step, so it is proven here with gcc only (test_implicit_chain_r3_bit_exact_gcc).
IMPLICIT_CHAIN = "chain_r3_implicit.toml"
DEFAULT = "fowt_r2_implicit.toml"  # codegen.controller.DEFAULT_FOWT_SPEC (a test below says so)
FORMATS = ["f64", "f32", "q"]
UNSIGNED = {"double": np.uint64, "int64_t": np.uint64, "float": np.uint32, "int32_t": np.uint32, "uint32_t": np.uint32}


def spec_of(name):
    """The shipped controller (front door)."""
    return shipped(name)


@pytest.fixture(scope="session")
def gen_dirs(tmp_path_factory):
    """Each shipped spec generated once into a temp dir: {spec: dir}."""
    out = {}
    for s in SPECS:
        d = tmp_path_factory.mktemp(Path(s).stem)
        generate_files(spec_of(s), FORMATS, d)
        out[s] = d
    return out


@pytest.fixture(scope="session")
def replay_exes(gen_dirs, tmp_path_factory):
    exes = {}
    bdir = tmp_path_factory.mktemp("bin")
    for s, d in gen_dirs.items():
        for f in FORMATS:
            exes[s, f] = build_c(d, spec_of(s), f, bdir)
    return exes


# ---------------------------------------------------------------- golden and compilers

@pytest.mark.parametrize("spec", SPECS)
def test_golden_generated_c_is_current(spec, golden):
    golden(ROOT / "generated_c" / Path(spec).stem, spec_of(spec).texts)


def test_default_spec_is_the_implicit_region3_law():
    from codegen.controller import DEFAULT_FOWT_SPEC

    assert DEFAULT_FOWT_SPEC == DEFAULT
    c = spec_of(DEFAULT).spec
    assert c.kind == "region3" and c.controller.scheme == "implicit" and c.order == 2
    assert c.actuator is not None and c.actuator.stage == "none" and not c.rbfnn.enabled
    assert spec_of("fowt_r3.toml").spec.controller.scheme == "explicit"  # the paper's law stays shipped


def test_generation_is_deterministic_and_dateless(gen_dirs, tmp_path):
    generate_files(spec_of(DEFAULT), FORMATS, tmp_path)
    for p in tmp_path.iterdir():
        text = p.read_text()
        assert text == (gen_dirs[DEFAULT] / p.name).read_text()
        assert "2026" not in text and "2025" not in text  # no dates in the output


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("spec", SPECS)
def test_compiles_warning_free_and_without_libm(cc, spec, gen_dirs, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed (make setup installs clang)")
    d = gen_dirs[spec]
    name = spec_of(spec).name
    for f in FORMATS:
        obj = tmp_path / f"{f}.o"
        res = subprocess.run([cc, *C_FLAGS, "-I", str(d), "-c", str(d / f"{name}_{f}.c"), "-o", str(obj)],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        undef = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
        libm = {"sqrt", "sqrtf", "cbrt", "cbrtf", "exp", "expf", "pow", "powf", "fabs", "fabsf", "copysign", "log"}
        assert not libm & set(undef), f"{f}: libm symbols {libm & set(undef)}"


def test_header_documents_every_member(gen_dirs):
    h = (gen_dirs["fowt_r3.toml"] / "fowt_paper.h").read_text()
    members = [ln for ln in h.splitlines() if ln.startswith("    ") and ln.split()[0] in
               ("double", "float", "int32_t", "int64_t", "uint32_t")]
    assert len(members) > 100
    for line in members:
        assert "/**<" in line and "[" in line, f"undocumented member (unit, range): {line}"
    assert "Q15.16" in h and "sha256" in h and "SymPy" in h


# ---------------------------------------------------------------- replay equivalence

def random_inputs(ctrl, fmt, n, rng):
    """Raw inputs within the declared ranges, a third of them scaled towards zero."""
    prog = ctrl.program
    lo = np.array([v.lo for v in prog.inputs])
    hi = np.array([v.hi for v in prog.inputs])
    x = rng.uniform(lo, hi, size=(n, len(lo)))
    small = rng.random(n) < 1 / 3
    x[small] *= 10.0 ** rng.uniform(-8, 0, size=(small.sum(), 1))
    x = np.clip(x, lo, hi)
    if fmt == "f64":
        return x
    if fmt == "f32":
        return x.astype(np.float32)
    frac = np.array([ctrl.q.plan.var_frac[v.name] for v in prog.inputs])
    return round_half_up_array(x, frac)


def run_c(exe, ctrl, fmt, rows):
    res = subprocess.run([str(exe)], input=encode_inputs(ctrl, fmt, rows), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return np.array([[int(t, 16) for t in line.split()] for line in res.stdout.splitlines()], dtype=np.uint64)


def raw_bits(values, ctype):
    a = np.asarray(values)
    if ctype in ("double", "float"):
        return a.astype(np.float64 if ctype == "double" else np.float32).view(UNSIGNED[ctype]).astype(np.uint64)
    mask = np.uint64(0xFFFFFFFF if ctype in ("int32_t", "uint32_t") else 0xFFFFFFFFFFFFFFFF)
    return a.astype(np.int64).view(np.uint64) & mask


def run_python_batch(ctrl, fmt, traj):
    """traj: (n_traj, steps, inputs) raw -> (n_traj, steps, fields) raw bits, vectorised."""
    prog = ctrl.program
    ref = ctrl.reference(fmt)
    params = ref.default_params()
    n, steps, _ = traj.shape
    state = ref.init_state(n)
    fl = [f for f in ctrl.fields(fmt) if f["role"] != "input"]
    out = np.zeros((n, steps, len(fl)), dtype=np.uint64)
    for k in range(steps):
        ins = {v.name: traj[:, k, i] for i, v in enumerate(prog.inputs)}
        o, state = ref.step(params, state, ins)
        for j, f in enumerate(fl):
            src = o if f["role"] == "output" else state
            out[:, k, j] = raw_bits(src[f["name"]], f["ctype"])
    return out, fl


def first_difference(c, py, fl):
    bad = np.argwhere(c != py)
    if len(bad) == 0:
        return None
    step, j = bad[0]
    return f"first difference at step {step}, field {fl[j]['name']}: C {int(c[step, j]):x} vs Python {int(py[step, j]):x}"


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("spec", ["chain_r3_stable.toml", "fowt_r3.toml", DEFAULT])
def test_replay_bit_exact_100k_random_steps(spec, fmt, replay_exes):
    ctrl = spec_of(spec)
    rng = np.random.default_rng(zlib.crc32(f"{spec}:{fmt}".encode()))  # fixed per case, never hash()
    n_traj, steps = 100, 1000  # 100,000 steps, state carried within each trajectory
    traj = np.stack([random_inputs(ctrl, fmt, steps, rng) for _ in range(n_traj)])
    py, fl = run_python_batch(ctrl, fmt, traj)
    mism = 0
    for t in range(n_traj):
        c = run_c(replay_exes[spec, fmt], ctrl, fmt, traj[t])
        msg = first_difference(c, py[t], fl)
        mism += msg is not None
        assert msg is None, f"trajectory {t}: {msg}"
    assert mism == 0


def test_implicit_chain_r3_compiles_with_gcc_and_is_bit_exact(cc_gcc_only, tmp_path):
    """The unshipped implicit r = 3 chain: gcc -Werror, no libm, 5,000 random steps (50 x 100,
    its reference is the slow side) and a converging closed loop equal bit for bit, every format."""
    ctrl = spec_of(IMPLICIT_CHAIN)
    d = tmp_path / "src"
    generate_files(ctrl, FORMATS, d)
    for fmt in FORMATS:
        exe = build_c(d, ctrl, fmt, tmp_path)
        rng = np.random.default_rng(zlib.crc32(f"{IMPLICIT_CHAIN}:{fmt}".encode()))
        traj = np.stack([random_inputs(ctrl, fmt, 100, rng) for _ in range(50)])
        py, fl = run_python_batch(ctrl, fmt, traj)
        for t in range(len(traj)):
            msg = first_difference(run_c(exe, ctrl, fmt, traj[t]), py[t], fl)
            assert msg is None, f"{fmt}, trajectory {t}: {msg}"
        rows, final = chain_closed_loop_inputs(ctrl, fmt, seconds=5.0)
        assert np.abs(final).max() < 1e-3, f"{fmt}: the implicit chain did not converge ({final})"
        py, fl = run_python_batch(ctrl, fmt, rows[None, :, :])
        assert first_difference(run_c(exe, ctrl, fmt, rows), py[0], fl) is None


@pytest.fixture
def cc_gcc_only():
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed (make setup installs it)")
    return "gcc"


def chain_closed_loop_inputs(ctrl, fmt, seconds=20.0):
    """Run the reference in closed loop on sigma''' = u (ZOH, RK4 substeps); return its inputs."""
    law = GeneratedLaw(ctrl, fmt, "python")
    ts = ctrl.sample_time
    s = np.array([0.5, -0.2, 0.1])
    rows = []
    for _ in range(int(seconds / ts)):
        raw = {f"sigma{i + 1}": law.quantise(f"sigma{i + 1}", s[i]) for i in range(3)}
        rows.append([raw[f"sigma{i + 1}"] for i in range(3)])
        u = law.dequantise("u", law.raw_step(raw)["u"])
        h = ts / 4

        def f(x, u=u):
            return np.array([x[1], x[2], u])

        for _ in range(4):
            k1 = f(s)
            k2 = f(s + h / 2 * k1)
            k3 = f(s + h / 2 * k2)
            k4 = f(s + h * k3)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    dt = {"f64": np.float64, "f32": np.float32, "q": np.int64}[fmt]
    return np.array(rows, dtype=dt), s


@pytest.mark.parametrize("fmt", FORMATS)
def test_closed_loop_chain_trajectory_bit_exact(fmt, replay_exes):
    ctrl = spec_of("chain_r3_stable.toml")
    rows, final = chain_closed_loop_inputs(ctrl, fmt)
    assert np.abs(final).max() < 0.1  # the loop converged, so the trajectory is meaningful
    py, fl = run_python_batch(ctrl, fmt, rows[None, :, :])
    c = run_c(replay_exes["chain_r3_stable.toml", fmt], ctrl, fmt, rows)
    assert first_difference(c, py[0], fl) is None


@pytest.mark.parametrize("fmt", FORMATS)
def test_sanitizers_clean_and_still_equal(fmt, gen_dirs, tmp_path):
    spec = "fowt_r3.toml"
    ctrl = spec_of(spec)
    d = gen_dirs[spec]
    exe = build_c(d, ctrl, fmt, tmp_path, extra=["-O1", "-g", "-fsanitize=undefined,address",
                                                 "-fno-sanitize-recover=all"])
    rng = np.random.default_rng(7)
    rows = random_inputs(ctrl, fmt, 5000, rng)
    res = subprocess.run([str(exe)], input=encode_inputs(ctrl, fmt, rows), capture_output=True, text=True)
    assert res.returncode == 0 and "runtime error" not in res.stderr and "Sanitizer" not in res.stderr, res.stderr
    c = np.array([[int(t, 16) for t in line.split()] for line in res.stdout.splitlines()], dtype=np.uint64)
    py, fl = run_python_batch(ctrl, fmt, rows[None])
    assert first_difference(c, py[0], fl) is None


@pytest.mark.parametrize("spec", ["chain_r3_stable.toml", "chain_r3_paper.toml", "fowt_r3.toml"])
def test_q_corners_of_declared_ranges_do_not_saturate(spec):
    ctrl = spec_of(spec)
    prog, ql = ctrl.program, ctrl.q
    import itertools

    corners = list(itertools.product(*[(v.lo, 0.0, v.hi) for v in prog.inputs]))
    ref = ctrl.reference("q")
    params = ref.default_params()
    for c in corners:
        state = ref.init_state(1)
        ins = {v.name: np.array([int(np.floor(x * 2.0 ** ql.plan.var_frac[v.name] + 0.5))]) for v, x in zip(prog.inputs, c)}
        ins = {k: np.clip(v, -(2**31), 2**31 - 1) for k, v in ins.items()}
        for _ in range(3):  # the first sample initialises the FOWT differentiator: step on
            out, state = ref.step(params, state, ins)
            assert int(out["flags"][0]) & (1 << 31) == 0, f"Q saturation at corner {c}"


@pytest.mark.parametrize("fmt", FORMATS)
def test_restart_from_copied_state_is_identical(fmt):
    spec = spec_of("fowt_r3.toml")
    law = GeneratedLaw(spec, fmt, "c")
    rng = np.random.default_rng(3)

    def meas(k):
        return {"rotor_speed": 12.1 + np.sin(0.05 * k) + 0.01 * rng.normal(), "platform_pitch_rate": 0.3 * np.cos(0.02 * k),
                "blade_pitch": 14.0}

    for k in range(300):
        law.step(meas(k))
    saved = law.save_state()
    inputs = [meas(k) for k in range(300, 500)]
    a = [law.step(m) for m in inputs]
    law.load_state(saved)
    b = [law.step(m) for m in inputs]
    assert a == b
    fresh = GeneratedLaw(spec, fmt, "c").save_state()
    assert saved != fresh  # weights and estimates moved: the restore carried real state
    w = law.State.from_buffer_copy(saved)
    assert any(getattr(w, f"w{j}") != 0 for j in range(1, 6))


def test_c_and_reference_agree_through_ctypes():
    spec = spec_of("fowt_r3.toml")
    for fmt in FORMATS:
        c, p = GeneratedLaw(spec, fmt, "c"), GeneratedLaw(spec, fmt, "python")
        for k in range(200):
            m = {"rotor_speed": 12.1 + 0.5 * np.sin(0.1 * k), "platform_pitch_rate": 0.2, "blade_pitch": 15.0}
            rc, rp = c.raw_step({n: c.quantise(n, m[n]) for n in c.in_names}), p.raw_step({n: p.quantise(n, m[n]) for n in p.in_names})
            assert {k2: raw_bits(v, "uint32_t" if k2 == "flags" else {"f64": "double", "f32": "float", "q": "int32_t"}[fmt]).item()
                    for k2, v in rc.items()} == \
                   {k2: raw_bits(v, "uint32_t" if k2 == "flags" else {"f64": "double", "f32": "float", "q": "int32_t"}[fmt]).item()
                    for k2, v in rp.items()}


def test_init_rejects_out_of_range_params():
    spec = spec_of("chain_r3_stable.toml")
    law = GeneratedLaw(spec, "q", "c")
    import ctypes

    bad = law.Params.from_buffer_copy(bytes(law.c_params))
    bad.l3 = -1
    init = law._lib.chain_r3_stable_init_q
    init.restype = ctypes.c_int
    assert init(ctypes.byref(bad), ctypes.byref(law.c_state)) < -1
    assert init(None, ctypes.byref(law.c_state)) == -1
    assert init(ctypes.byref(law.c_params), ctypes.byref(law.c_state)) == 0


# ---------------------------------------------------------------- CLI

def hosmc(*args, stdin=""):
    return subprocess.run([sys.executable, "-m", "hosmc.cli", *args], input=stdin, capture_output=True, text=True)


def test_cli_generate_replay_describe(tmp_path):
    spec = str(shipped_spec("chain_r3_stable.toml"))
    res = hosmc("generate", "--spec", spec, "--format", "q", "--out", str(tmp_path / "g"))
    assert res.returncode == 0 and (tmp_path / "g" / "chain_r3_stable_q.c").exists()
    assert not (tmp_path / "g" / "chain_r3_stable_f32.c").exists()
    d = json.loads(hosmc("replay", "--spec", spec, "--format", "q", "--describe").stdout)
    roles = [f["role"] for f in d["fields"]]
    assert roles[:3] == ["input"] * 3 and "state" in roles
    assert all("frac_bits" in f for f in d["fields"] if f["ctype"] == "int32_t")
    rec = "0ccccccd 00000000 fff00000\n" * 3
    a = hosmc("replay", "--spec", spec, "--format", "q", "--impl", "python", stdin=rec)
    b = hosmc("replay", "--spec", spec, "--format", "q", "--impl", "c", stdin=rec)
    assert a.returncode == b.returncode == 0 and a.stdout == b.stdout and len(a.stdout.splitlines()) == 3


@pytest.mark.parametrize("impl", ["python", "c"])
def test_cli_replay_bad_record_exit_2(impl):
    spec = str(shipped_spec("chain_r3_stable.toml"))
    res = hosmc("replay", "--spec", spec, "--format", "f32", "--impl", impl, stdin="3f800000 zz\n")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "line 1" in res.stderr
