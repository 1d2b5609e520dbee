"""Scenarios: the paper's sea and wind state, and simple deterministic ones for tests.

``paper`` (paper Sec. IV-C and fowt_model.md section 11): 600 s, Kaimal turbulent hub wind
mean 18 m/s, TI 15 % (IEC 61400-1), JONSWAP waves Hs 5.18 m, Tp 12 s, gamma by the IEC rule
(= 1 here), both seeded (wind seed = seed, waves seed = seed + 1). The run starts from the
plant's trim at the mean wind (rated speed, table pitch, static offsets), so the start-up
transient is small; metrics still skip an initial window (runner/metrics, default 60 s).

Deterministic scenarios (still water unless ``waves`` is set): ``constant`` (wind ``value``),
``step`` (``before`` -> ``after`` at ``t_step``), ``ramp`` (``start`` -> ``end`` between
``t0`` and ``t1``).

Each scenario carries the plant it runs on (``plant``: PlantParams, whose flexibility switches
are off by default) and its sensors (``sensors``: SensorParams or None = ideal signals; the
``paper`` scenario has them on, the others off). A fixed platform runs in still water whatever ``waves`` says, and turbulent winds
become rotor-effective when the plant asks for it (rotor_wind.py). ``land-*`` scenarios are
the land-based NREL 5 MW (platform fixed, tower mode and two-mass drivetrain on) in the winds
used for the comparison with OpenFAST's land deck.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from sim_python.plant import Plant, PlantParams, PlantState
from sim_python.rotor_wind import rotor_effective_series
from sim_python.runner import Inputs
from sim_python.sensors import SensorParams
from sim_python.waves import JonswapParams, calm_record, jonswap_record
from sim_python.wind import (KaimalParams, constant_series, kaimal_series, ramp_series,
                             step_series)


@dataclass(frozen=True)
class Scenario:
    """Input definition; ``kind`` in {'paper', 'turbulent', 'constant', 'step', 'ramp'}."""

    name: str
    kind: str
    duration: float = 600.0
    """default duration [s]"""
    kaimal: KaimalParams = KaimalParams()
    waves: JonswapParams | None = JonswapParams()
    value: float = 18.0
    """constant wind [m/s]"""
    before: float = 16.0
    """step: wind before the step [m/s]"""
    after: float = 18.0
    """step: wind after the step [m/s]"""
    t_step: float = 20.0
    """step time [s]"""
    start: float = 14.0
    """ramp start wind [m/s]"""
    end: float = 22.0
    """ramp end wind [m/s]"""
    t0: float = 20.0
    """ramp start time [s]"""
    t1: float = 220.0
    """ramp end time [s]"""
    plant: PlantParams = PlantParams()
    """the plant (flexibility switches, platform)"""
    sensors: SensorParams | None = None
    """sensor models between the plant and the controller; None = ideal signals"""

    @property
    def initial_wind(self) -> float:
        """wind used for the initial trim [m/s]"""
        if self.kind in ("paper", "turbulent"):
            return self.kaimal.mean
        if self.kind == "step":
            return self.before
        if self.kind == "ramp":
            return self.start
        return self.value


LAND_K_SHAFT = 5.07e8
"""N m/rad: the effective shaft spring of the land scenarios, J_eff (2 pi 1.7 Hz)^2. Our two-mass
model has rigid blades; folding their edgewise compliance into the shaft puts the drivetrain
mode where OpenFAST's land deck has it (1.67-1.82 Hz; J09's 8.676e8 gives 2.2 Hz). The floating
plant keeps J09's value (docs/plant.md sections 2 and 10)."""

LAND_PLANT = PlantParams(platform="fixed", drivetrain="two-mass", tower_fa=True,
                         k_shaft=LAND_K_SHAFT)
"""the land-based NREL 5 MW with the flexibility that OpenFAST's land deck has"""

SCENARIOS: dict[str, Scenario] = {
    # sensors on (issue 11 item 2): no result of the paper scenario depends on perfect signals;
    # `--sensors off` gives the ideal-signal runs (the paper's explicit law's figures of before)
    "paper": Scenario("paper", "paper", sensors=SensorParams()),
    "constant": Scenario("constant", "constant", duration=300.0, waves=None),
    "step": Scenario("step", "step", duration=200.0, waves=None),
    "ramp": Scenario("ramp", "ramp", duration=300.0, waves=None),
    "paper-nowaves": Scenario("paper-nowaves", "paper", waves=None),
    "land-constant": Scenario("land-constant", "constant", duration=300.0, waves=None,
                              plant=LAND_PLANT),
    "land-step": Scenario("land-step", "step", duration=200.0, waves=None, plant=LAND_PLANT,
                          before=14.0, after=20.0),
    "land-turbulent": Scenario("land-turbulent", "turbulent", waves=None, plant=LAND_PLANT),
}


def get_scenario(name: str) -> Scenario:
    """Scenario by name (ValueError if unknown)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r} (known: {', '.join(SCENARIOS)})")
    return SCENARIOS[name]


def build_inputs(sc: Scenario, duration: float, dt: float, seed: int) -> Inputs:
    """Input series on the grid ``dt`` (the plant's half step) covering ``duration``."""
    if sc.kind in ("paper", "turbulent"):
        # The record period is the duration (rounded up to 1 s) so that seeds repeat per run.
        wind = kaimal_series(sc.kaimal, duration, dt, seed)
        if sc.plant.rotor_effective_wind:
            wind = rotor_effective_series(wind, sc.kaimal, dt, sc.plant.radius)
    elif sc.kind == "constant":
        wind = constant_series(sc.value, duration, dt)
    elif sc.kind == "step":
        wind = step_series(sc.before, sc.after, sc.t_step, duration, dt)
    elif sc.kind == "ramp":
        wind = ramp_series(sc.start, sc.end, sc.t0, sc.t1, duration, dt)
    else:
        raise ValueError(f"unknown scenario kind {sc.kind!r}")
    waves = (jonswap_record(sc.waves, duration, dt, seed + 1)
             if sc.waves is not None and sc.plant.floating else calm_record(duration, dt))
    # One extra sample beyond the end so the last RK4 step has its end point.
    return Inputs(dt=dt, wind=wind, waves=waves)


def initial_state(sc: Scenario, plant: Plant) -> PlantState:
    """Trim at the scenario's initial wind (rated speed, table pitch, static offsets)."""
    return plant.trim(sc.initial_wind).state


def with_changes(sc: Scenario, **kw) -> Scenario:
    """Copy of ``sc`` with fields replaced."""
    return replace(sc, **kw)


_ON = {"on": True, "true": True, "1": True, "yes": True,
       "off": False, "false": False, "0": False, "no": False}


def plant_options(texts: list[str], base: PlantParams) -> PlantParams:
    """``base`` with ``KEY=VALUE`` settings applied (``--plant`` on the command line).

    Booleans take on/off (true/false, 1/0), the text fields their allowed words, numbers any
    finite float. ValueError names the field and the rule.
    """
    kinds = {f.name: f.type for f in fields(PlantParams)}
    changes: dict[str, Any] = {}
    for text in texts:
        key, sep, value = text.partition("=")
        key, value = key.strip().replace("-", "_"), value.strip()
        if not sep or key not in kinds or kinds[key] not in ("bool", "str", "float"):
            settable = ", ".join(k for k, t in kinds.items() if t in ("bool", "str", "float"))
            raise ValueError(f"{text!r} is not KEY=VALUE with KEY one of: {settable}")
        kind = kinds[key]
        if kind == "bool":
            if value.lower() not in _ON:
                raise ValueError(f"{key} takes on or off, not {value!r}")
            changes[key] = _ON[value.lower()]
        elif kind == "float":
            try:
                v = float(value)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ValueError(f"{key} takes a finite number, not {value!r}")
            changes[key] = v
        else:
            changes[key] = value
    return replace(base, **changes)
