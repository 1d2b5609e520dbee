"""Closed-loop cases of the issue-11 design study: one function per case, metrics dicts out.

``run_case(controller, case, host, seed)`` runs one controller (a registry name[:spec], or
``rosco`` for ROSCO's libdiscon.so from the rosco wheel) on one case in one host and returns
sim_python.pitch_metrics plus the network share. Cases: ``constant`` (18 m/s, still water,
300 s), ``paper`` (600 s, 18 m/s Kaimal TI 15 %, JONSWAP Hs 5.18 m Tp 12 s), ``step``
(14 -> 20 m/s at 20 s, still water, 200 s), ``turb<V>`` (600 s, mean V m/s, TI 15 %, the paper's
sea state). Hosts: ``plant`` (our plant, second-order 1 Hz actuator), ``direct`` (our plant
with the pitch applied directly), ``flex`` (direct, plus the two-mass drivetrain with the shaft
spring set for 1.6 Hz, the coupled mode OpenFAST shows with flexible blades (docs/plant.md),
and the tower's fore-aft mode) and ``flex-s`` (flex, plus the rotor-effective wind and the
sensor stage: encoders, gyro noise and bias, pitch resolution). Metrics from t >= 60 s
(step: 10 s).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim_python.controller import ControllerContext
from sim_python.registry import make_controller
from sim_python.discon import prepare_rosco_infile, rosco_library
from sim_python.pitch_metrics import pitch_metrics
from sim_python.plant import Plant, PlantParams
from sim_python.runner import simulate
from sim_python.scenario import build_inputs, get_scenario, initial_state, with_changes
from sim_python.sensors import SensorParams, SensorStage
from sim_python.wind import KaimalParams

TS = 0.01
K_SHAFT_1P6HZ = 4.5e8
"""shaft spring [N m/rad] that puts the two-mass torsion at 1.6 Hz (docs/plant.md)"""
HOSTS = ("plant", "direct", "flex", "flex-s")
_ROSCO_DIR = Path(tempfile.gettempdir()) / "hosmc-ctrl-rosco"


def scenario_of(case: str):
    """(Scenario, duration [s], skip [s]) of a case name."""
    if case == "constant":
        return with_changes(get_scenario("constant"), value=18.0), 300.0, 60.0
    if case == "paper":
        return get_scenario("paper"), 600.0, 60.0
    if case == "step":
        return with_changes(get_scenario("step"), before=14.0, after=20.0, t_step=20.0), 200.0, 10.0
    if case.startswith("turb"):
        v = float(case[4:])
        sc = with_changes(get_scenario("paper"), name=case, kind="turbulent",
                          kaimal=KaimalParams(mean=v))
        return sc, 600.0, 60.0
    raise ValueError(f"unknown case {case!r}")


def controller_spec(name: str) -> str:
    if name != "rosco":
        return name
    found = rosco_library()
    if found is None:
        raise RuntimeError("ROSCO not installed: .venv/bin/pip install --no-deps rosco==2.10.6")
    lib, src = found
    infile = prepare_rosco_infile(src, _ROSCO_DIR)
    return f"discon:{lib},infile={infile}"


def run_case(name: str, case: str, host: str = "plant", seed: int = 1,
             duration: float | None = None, keep: bool = False,
             plant_params: PlantParams | None = None, sensors: bool | None = None) -> dict[str, Any]:
    """Metrics of controller ``name`` on ``case`` in ``host`` (see the module docstring).
    ``sensors``: the sensor stage on / off; None: on in ``flex-s`` and where the scenario has it."""
    sc, dur, skip = scenario_of(case)
    dur = duration or dur
    pp = plant_params or PlantParams()
    if host not in HOSTS:
        raise ValueError(f"unknown host {host!r} (known: {', '.join(HOSTS)})")
    if host != "plant":
        pp = replace(pp, pitch_actuator="direct")
    if host.startswith("flex"):
        pp = replace(pp, drivetrain="two-mass", k_shaft=K_SHAFT_1P6HZ, tower_fa=True,
                     rotor_effective_wind=host == "flex-s")
    on = (host == "flex-s" or sc.sensors is not None) if sensors is None else sensors
    stage = SensorStage(sc.sensors or SensorParams(), seed, TS) if on else None
    sc = with_changes(sc, plant=pp)
    plant = Plant(pp)
    inputs = build_inputs(sc, dur, TS / 2.0, seed)
    x0 = initial_state(sc, plant)
    ctx = ControllerContext(ts=TS, out_dir=str(_ROSCO_DIR))
    ctrl = make_controller(controller_spec(name), ctx)
    try:
        res = simulate(ctrl, inputs, dur, x0, plant=plant, sensors=stage)
    finally:
        ctrl.close()
    m = pitch_metrics(res, skip)
    w = res["t"] >= skip
    if "u0" in res.diag and "uNN" in res.diag:
        u0 = res.diag["u0"][w]
        unn = res.diag["uNN"][w]
        rms0 = math.sqrt(float(np.mean(u0 * u0)))
        m["nn_share"] = math.sqrt(float(np.mean(unn * unn))) / rms0 if rms0 > 0 else 0.0
    m["finite"] = bool(all(np.all(np.isfinite(v)) for v in res.channels.values()))
    if keep:
        m["_result"] = res
    return m
