"""The house rules of docs/architecture.md, held by reading the code: one-way arrows, no import
cycles, every module importable on its own, each spec lowered once per `make gen`, and a wheel
that works outside the checkout."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import textwrap
import venv
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("codegen", "sim_python", "can_bridge", "hosts", "hosmc")
#: who may import whom (the arrows run one way)
ALLOWED = {"hosmc": {"hosmc", "hosts", "can_bridge", "sim_python", "codegen"},
           "hosts": {"hosts", "sim_python", "codegen"},
           "can_bridge": {"can_bridge", "sim_python", "codegen"},
           "sim_python": {"sim_python", "codegen"},
           "codegen": {"codegen"}}


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).glob("*.py")):
            out[pkg if p.stem == "__init__" else f"{pkg}.{p.stem}"] = p
    return out


def imports_of(name: str, path: Path) -> set[str]:
    """Every project module `name` imports, at module level or inside functions."""
    pkg = name.split(".")[0]
    found: set[str] = set()
    mods = modules()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from .x import y / from . import y
                base = f"{pkg}.{base}" if base else pkg
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in mods}
    found.discard(name)
    return found


def test_arrows_run_one_way() -> None:
    bad = []
    for name, path in modules().items():
        for dep in imports_of(name, path):
            if dep.split(".")[0] not in ALLOWED[name.split(".")[0]]:
                bad.append(f"{name} imports {dep}")
    assert not bad, "\n".join(bad)


def test_no_import_cycles() -> None:
    graph = {n: imports_of(n, p) - {n.split(".")[0]} for n, p in modules().items()}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        path.append(n)
        for d in sorted(graph[n]):
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(d):] + [d]))
            if d not in state:
                visit(d)
        path.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)


def test_each_module_imports_alone() -> None:
    def one(name: str) -> tuple[str, int, str]:
        r = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True, text=True, cwd=ROOT)
        return name, r.returncode, r.stderr.strip().splitlines()[-1:] and r.stderr.strip().splitlines()[-1]

    with ThreadPoolExecutor(2) as ex:
        failed = [(n, err) for n, rc, err in ex.map(one, modules()) if rc != 0]
    assert not failed, failed


def test_make_gen_loads_and_lowers_each_spec_once(tmp_path: Path) -> None:
    script = textwrap.dedent(f"""
        import collections, json
        import codegen.controller as c
        counts = collections.Counter()
        def counted(kind, f):
            def g(x, *a, **k):
                counts[kind + ":" + (x.source if hasattr(x, "source") else str(x).rsplit("/", 1)[-1])] += 1
                return f(x, *a, **k)
            return g
        c.load = counted("load", c.load)
        c.chain_program = counted("lower", c.chain_program)
        c.fowt_program = counted("lower", c.fowt_program)
        c.region3_program = counted("lower", c.region3_program)
        from hosmc import make_gen
        make_gen.main([{str(tmp_path / "gen")!r}])
        print(json.dumps(counts))
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, check=True)
    import json

    counts = json.loads(r.stdout.strip().splitlines()[-1])
    specs = ("chain_r3_paper.toml", "chain_r3_stable.toml", "fowt_r3.toml", "fowt_r2_implicit.toml")
    assert counts == {f"{k}:{s}": 1 for s in specs for k in ("load", "lower")}


def test_wheel_installs_and_generates_outside_the_checkout(tmp_path: Path) -> None:
    """pip wheel + a fresh venv (dependencies taken from this one, the project itself only
    from the wheel): `hosmc generate`, `make gen`'s ECU and DISCON folders, `hosmc discon`."""
    wheels, src = tmp_path / "wheels", tmp_path / "src"
    # build from a copy: the build writes build/ and *.egg-info beside the sources
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "out", "*.egg-info",
                                                             "__pycache__", ".*_cache"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(wheels), str(src)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    (wheel,) = wheels.glob("hosmc_plc-*.whl")
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    here = [p for p in sys.path if p.endswith("site-packages")]
    # dependencies from this venv, appended after the new venv's own site-packages; its .pth files
    # (among them the editable install of the checkout) are not processed from a plain path
    Path(site, "deps.pth").write_text("\n".join(here) + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(wheel)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp_path / "work"
    work.mkdir()
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the wheel, not a checkout
    run = partial(subprocess.run, capture_output=True, text=True, cwd=work, env=clean)
    where = run([str(py), "-c", "import codegen, can_bridge; print(codegen.__file__, can_bridge.__file__)"],
                check=True).stdout
    assert str(ROOT) not in where and str(env_dir) in where, where
    hosmc = env_dir / "bin" / "hosmc"
    spec = run([str(py), "-c", "from codegen.spec import shipped_spec; print(shipped_spec('fowt_r2_implicit.toml'))"],
               check=True).stdout.strip()
    r = run([str(hosmc), "generate", "--spec", spec, "--out", "g"])
    assert r.returncode == 0, r.stderr
    committed = ROOT / "generated_c" / "fowt_r2_implicit"
    for p in committed.iterdir():
        assert (work / "g" / p.name).read_text() == p.read_text(), p.name
    r = run([str(py), "-m", "hosmc.make_gen", "all"])
    assert r.returncode == 0, r.stderr
    for sub in ("ecu", "discon", "can"):
        for p in (ROOT / "generated_c" / sub).iterdir():
            assert (work / "all" / sub / p.name).read_text() == p.read_text(), f"{sub}/{p.name}"
    r = run([str(hosmc), "discon", "--out", "lib"])
    assert r.returncode == 0 and (work / "lib" / "libfowt_hosmc_discon.so").exists(), r.stderr


@pytest.mark.parametrize("pkg", ["codegen", "sim_python", "can_bridge"])
def test_libraries_print_nothing_on_import(pkg: str) -> None:
    r = subprocess.run([sys.executable, "-c", f"import {pkg}"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout == "" and r.stderr == ""


def test_make_gen_refuses_an_option_for_its_folder(tmp_path) -> None:
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "hosmc.make_gen", "--check"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 2 and "expected one output folder" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "--check").exists()
