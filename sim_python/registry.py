"""Controllers by name: ``--controller name[:spec]`` -> a :class:`Controller`.

The registry maps a name to a factory ``factory(spec, ctx) -> Controller``; ``spec`` is the
text after the first ``:`` ('' if none) and ``ctx`` a :class:`ControllerContext`. Built in:
``baseline`` (Jonkman's PI), ``rbfnn-hosmc`` (the float64 prototype of the paper's law),
``discon:PATH`` (any Bladed-style library), ``rosco`` (ROSCO's library and NREL-5MW input file
from the installed rosco wheel), ``hosmc-design[:set,key=value,..]`` (the region-3 design
prototype), ``rbfnn-hosmc-c:<fmt>`` and ``rbfnn-hosmc-ref:<fmt>`` (the generated controller:
the C through ctypes, or its bit-true reference).
"""

from __future__ import annotations

from typing import Callable

from sim_python.controller import Controller, ControllerContext

Factory = Callable[[str, ControllerContext], Controller]
_REGISTRY: dict[str, Factory] = {}


def register_controller(name: str, factory: Factory) -> None:
    """Register (or replace) a controller factory under ``name``."""
    if not name or ":" in name:
        raise ValueError(f"bad controller name {name!r}")
    _REGISTRY[name] = factory


def controller_names() -> list[str]:
    """Names currently registered."""
    _ensure_builtin()
    return sorted(_REGISTRY)


def make_controller(text: str, ctx: ControllerContext) -> Controller:
    """Build a controller from ``name`` or ``name:spec``; ValueError if unknown."""
    _ensure_builtin()
    name, _, spec = text.partition(":")
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r} (known: {', '.join(sorted(_REGISTRY))})")
    return _REGISTRY[name](spec, ctx)


def _ensure_builtin() -> None:
    if "baseline" in _REGISTRY:
        return

    def baseline(spec: str, ctx: ControllerContext) -> Controller:
        from sim_python.baseline import BaselinePI
        if spec:
            raise ValueError("controller baseline takes no ':spec'")
        return BaselinePI(ts=ctx.ts)

    def hosmc(spec: str, ctx: ControllerContext) -> Controller:
        from sim_python.hosmc_prototype import HosmcFowt, params_by_name
        return HosmcFowt(params_by_name(spec or "default"), ts=ctx.ts)

    def discon(spec: str, ctx: ControllerContext) -> Controller:
        from sim_python.discon import DisconController
        if not spec:
            raise ValueError("controller discon needs a library path: discon:PATH[,infile=FILE]")
        # discon:PATH,infile=FILE gives each DISCON its own accINFILE (ROSCO's DISCON.IN and
        # ours differ), otherwise --discon-infile applies
        path, _, opt = spec.partition(",infile=")
        if "," in path and not opt:
            raise ValueError(f"controller discon: unknown option in {spec!r} (allowed: infile=FILE)")
        return DisconController(path, infile=opt or ctx.discon_infile, ts=ctx.ts, out_dir=ctx.out_dir)

    def rosco(spec: str, ctx: ControllerContext) -> Controller:
        # ROSCO's libdiscon.so and its NREL-5MW DISCON.IN from the installed rosco wheel (make
        # setup); the input file is copied with an absolute PerfFileName into ctx.out_dir/rosco
        # or, without one, a folder of this process (campaign workers run side by side)
        import os
        import tempfile
        from pathlib import Path

        from sim_python.discon import DisconController, prepare_rosco_infile, rosco_library
        if spec:
            raise ValueError("controller rosco takes no ':spec'")
        found = rosco_library()
        if found is None:
            raise ValueError("controller rosco: the rosco wheel is not installed (make setup installs it)")
        lib, src = found
        dest = (Path(ctx.out_dir) / "rosco" if ctx.out_dir
                else Path(tempfile.gettempdir()) / f"hosmc-rosco-{os.getpid()}")
        return DisconController(lib, prepare_rosco_infile(src, dest), ts=ctx.ts, out_dir=ctx.out_dir)

    def design(spec: str, ctx: ControllerContext) -> Controller:
        from sim_python.hosmc_design import HosmcDesign, params_by_name
        return HosmcDesign(params_by_name(spec or "default"), ts=ctx.ts)

    _REGISTRY.setdefault("baseline", baseline)
    _REGISTRY.setdefault("rbfnn-hosmc", hosmc)
    _REGISTRY.setdefault("discon", discon)
    _REGISTRY.setdefault("hosmc-design", design)
    _REGISTRY.setdefault("rosco", rosco)
    from sim_python.generated import FACTORIES

    for name, factory in FACTORIES.items():
        _REGISTRY.setdefault(name, factory)
