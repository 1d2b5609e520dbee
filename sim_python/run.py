"""One run facade: a case and its controllers in, results, metrics and files out.

:class:`Case` says what to simulate (scenario, duration, seed, sample time, metric window)
and checks its own rules once; :meth:`Case.setup` builds the inputs and the trimmed plant;
:meth:`Setup.run` closes the loop around one controller; :class:`Report` turns the results
into the metrics (Table I, the actuator figures, overspeed and damage-equivalent loads),
``metrics.json``, ``table1.md``, ``timeseries.csv``, one OpenFAST ``<controller>.outb`` each and
the figures. ``hosmc simulate``, ``hosmc sil`` and the main job all go
through here, so the sequence scenario -> inputs -> trim -> simulate -> metrics -> files is
written once.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sim_python.controller import Controller
from sim_python.metrics import PAPER_TABLE1, compute_metrics, overspeeds, table1_markdown
from sim_python.outputs import outb_name, write_outb, write_timeseries
from sim_python.plant import Plant, PlantState, with_aero_pitch_ref
from sim_python.runner import Inputs, ProgressBar, SimResult, simulate
from sim_python.scenario import (SCENARIOS, Scenario, build_inputs, get_scenario, initial_state,
                                 plant_options, with_changes)
from sim_python.sensors import SensorParams, SensorStage
from sim_python.waves import JonswapParams

DEFAULT_SKIP_S = 60.0
METRIC_MIN_SAMPLES = 3  #: samples the metric window needs at least (series_metrics)

# Load-case rules (Case.check).
WIND_RANGE_M_S = (3.0, 25.0)
"""the NREL 5 MW's operating range: cut-in 3 m/s, cut-out 25 m/s (Jonkman et al. 2009, Table 1-1).
Above rated (11.4 m/s) the run starts from the plant's trim; below rated it starts at rated speed
with the pitch at 0 deg, a transient that the metric window's skip has to cover."""
TI_RANGE_PERCENT = (1.0, 50.0)
"""--turbulence range [%]: in percent, as IEC 61400-1 and TurbSim's IECturbc write it (below 1 %
is taken for a fraction typed by mistake); IEC 61400-1's normal turbulence model stays below
50 % over 3..25 m/s for class A (I_ref 16 %: 42 % at 3 m/s)"""
HS_MAX_M = 20.0
"""upper bound of --hs [m] (above the 50-year Hs of most sites; the steepness rule bites first)"""
TP_RANGE_S = (3.0, 25.0)
"""--tp range [s]: above 2 s so that the peak lies below the wave synthesis' 0.5 Hz f_max"""
G = 9.80665


def steepness_limit(tp: float) -> float:
    """Largest sea-state steepness 2 pi Hs / (g Tp^2) [-]: 1/15 for Tp <= 8 s, 1/25 for
    Tp >= 15 s, linear in between (DNV-RP-C205, section 3.5.5.4)."""
    if tp <= 8.0:
        return 1.0 / 15.0
    if tp >= 15.0:
        return 1.0 / 25.0
    return 1.0 / 15.0 + (tp - 8.0) / 7.0 * (1.0 / 25.0 - 1.0 / 15.0)


class CaseError(ValueError):
    """A case that cannot run; the message names the option and the rule."""


@dataclass(frozen=True)
class Case:
    """What to simulate. ``duration`` None: the scenario's; ``skip`` None: the metric window
    starts at min(60 s, half the run)."""

    scenario: str = "paper"
    duration: float | None = None
    seed: int = 1
    ts: float = 0.01
    substeps: int = 1
    skip: float | None = None
    plant: tuple[str, ...] = ()  #: KEY=VALUE plant settings over the scenario's (docs/plant.md)
    sensors: bool | None = None  #: sensor stage on/off; None: the scenario's
    wind_speed: float | None = None  #: mean hub wind [m/s]; None: the scenario's (paper: 18)
    turbulence: float | None = None  #: turbulence intensity [%]; None: the scenario's (paper: 15)
    hs: float | None = None  #: significant wave height [m]; None: the scenario's (paper: 5.18)
    tp: float | None = None  #: JONSWAP peak period [s]; None: the scenario's (paper: 12)

    def check(self) -> None:
        """Raise :class:`CaseError` for the first rule the case breaks."""
        if self.scenario not in SCENARIOS:
            raise CaseError(f"--scenario: unknown scenario {self.scenario!r} (known: {', '.join(SCENARIOS)})")
        try:  # before anything that builds the scenario (total_duration does)
            plant_options(list(self.plant), get_scenario(self.scenario).plant)
        except ValueError as exc:
            raise CaseError(f"--plant: {exc}") from None
        if self.duration is not None and not (math.isfinite(self.duration) and 0 < self.duration <= 86400):
            raise CaseError("--duration: must be a positive number of seconds (at most 86400)")
        if not (math.isfinite(self.ts) and 0.0 < self.ts <= 0.1):
            raise CaseError("--ts: must be in (0, 0.1] s")
        if self.total_duration < 4 * self.ts - 1e-12:  # the wind record and the metric window need a few
            raise CaseError(f"--duration: must cover at least 4 controller samples ({4 * self.ts:g} s at --ts "
                            f"{self.ts:g}), got {self.total_duration:g} s")
        if not 1 <= self.substeps <= 100:
            raise CaseError("--substeps: must be an integer 1..100")
        if self.seed < 0:
            raise CaseError(f"--seed: must be >= 0 (got {self.seed})")
        sc = get_scenario(self.scenario)
        self._check_load_case(with_changes(sc, plant=plant_options(list(self.plant), sc.plant)))
        if self.skip is not None:
            if not (math.isfinite(self.skip) and self.skip >= 0):
                raise CaseError("--skip: must be >= 0")
            if self.skip > self.last_skip:
                raise CaseError(f"--skip: {self.skip:g} s leaves fewer than {METRIC_MIN_SAMPLES} samples of the "
                                f"{self.total_duration:g} s run for the metrics; the skip must end "
                                f"{METRIC_MIN_SAMPLES} controller samples before --duration (at most "
                                f"{self.last_skip:g} s here)")

    def _check_load_case(self, sc: Scenario) -> None:
        """The rules of --wind-speed, --turbulence, --hs, --tp (the load-case constants above)."""
        turbulent = sc.kind in ("paper", "turbulent")
        v = self.wind_speed
        if v is not None:
            if not (math.isfinite(v) and WIND_RANGE_M_S[0] <= v <= WIND_RANGE_M_S[1]):
                raise CaseError(f"--wind-speed: must be in the NREL 5 MW's operating range "
                                f"{WIND_RANGE_M_S[0]:g}..{WIND_RANGE_M_S[1]:g} m/s (cut-in to cut-out), got {v:g}")
            if not (turbulent or sc.kind == "constant"):
                raise CaseError(f"--wind-speed: scenario {sc.name} ({sc.kind} wind) has no single mean wind; "
                                "use a turbulent or constant scenario (e.g. paper, constant)")
        ti = self.turbulence
        if ti is not None:
            if not (math.isfinite(ti) and TI_RANGE_PERCENT[0] <= ti <= TI_RANGE_PERCENT[1]):
                raise CaseError(f"--turbulence: the turbulence intensity in percent must be in "
                                f"[{TI_RANGE_PERCENT[0]:g}, {TI_RANGE_PERCENT[1]:g}] (15 means 15 %; "
                                f"a fraction such as 0.15 is not accepted), got {ti:g}")
            if not turbulent:
                raise CaseError(f"--turbulence: scenario {sc.name} has a uniform {sc.kind} wind; "
                                "use a turbulent scenario (e.g. paper)")
        if self.hs is None and self.tp is None:
            return
        if self.hs is not None and not (math.isfinite(self.hs) and 0.0 < self.hs <= HS_MAX_M):
            raise CaseError(f"--hs: must be in (0, {HS_MAX_M:g}] m, got {self.hs:g}")
        if self.tp is not None and not (math.isfinite(self.tp) and TP_RANGE_S[0] <= self.tp <= TP_RANGE_S[1]):
            raise CaseError(f"--tp: must be in [{TP_RANGE_S[0]:g}, {TP_RANGE_S[1]:g}] s, got {self.tp:g}")
        opt = "--hs" if self.hs is not None else "--tp"
        if sc.waves is None:
            raise CaseError(f"{opt}: scenario {sc.name} has still water; use a scenario with waves (e.g. paper)")
        if not sc.plant.floating:
            raise CaseError(f"{opt}: the platform is fixed (--plant platform=fixed): no waves reach it")
        waves = self.waves_for(sc)
        assert waves is not None
        limit = steepness_limit(waves.tp)
        steep = 2.0 * math.pi * waves.hs / (G * waves.tp ** 2)
        if steep > limit:
            raise CaseError(f"{opt}: Hs {waves.hs:g} m with Tp {waves.tp:g} s is steeper than the limit of a real sea "
                            f"(2 pi Hs / (g Tp^2) = 1/{1 / steep:.1f} > 1/{1 / limit:.1f}, DNV-RP-C205 3.5.5.4)")

    def waves_for(self, sc: Scenario) -> JonswapParams | None:
        """The scenario's sea state with the case's Hs and Tp."""
        if sc.waves is None:
            return None
        return dataclasses.replace(sc.waves, hs=sc.waves.hs if self.hs is None else self.hs,
                                   tp=sc.waves.tp if self.tp is None else self.tp)

    @property
    def scenario_def(self) -> Scenario:
        """The scenario with the case's plant settings, sensor choice and load case applied
        (Kaimal mean and TI, the constant wind, JONSWAP Hs and Tp; the trim follows the mean)."""
        sc = get_scenario(self.scenario)
        sc = with_changes(sc, plant=plant_options(list(self.plant), sc.plant))
        if self.sensors is not None:
            sc = with_changes(sc, sensors=SensorParams() if self.sensors else None)
        kaimal = sc.kaimal
        if self.wind_speed is not None:
            kaimal = dataclasses.replace(kaimal, mean=self.wind_speed)
            if sc.kind == "constant":
                sc = with_changes(sc, value=self.wind_speed)
        if self.turbulence is not None:
            kaimal = dataclasses.replace(kaimal, ti=self.turbulence / 100.0)
        sc = with_changes(sc, kaimal=kaimal, waves=self.waves_for(sc))
        # a scaled aerodynamic pitch sensitivity pivots about the trim (--plant aero_pitch_gain)
        return with_changes(sc, plant=with_aero_pitch_ref(sc.plant, sc.initial_wind))

    def load_case(self) -> dict[str, Any]:
        """The wind and sea state the case runs (for metrics.json)."""
        sc = self.scenario_def
        turbulent = sc.kind in ("paper", "turbulent")
        mean = sc.kaimal.mean if turbulent else (sc.value if sc.kind == "constant" else None)
        waves = sc.waves if sc.plant.floating else None
        return {"wind_kind": sc.kind, "wind_speed_m_s": mean,
                "turbulence_percent": sc.kaimal.ti * 100.0 if turbulent else None,
                "hs_m": None if waves is None else waves.hs, "tp_s": None if waves is None else waves.tp,
                "trim_wind_m_s": sc.initial_wind}

    @property
    def total_duration(self) -> float:
        return self.duration if self.duration is not None else self.scenario_def.duration

    @property
    def last_skip(self) -> float:
        """The latest metric window start that leaves METRIC_MIN_SAMPLES samples (the last
        sample is at total_duration - ts; half a sample of margin for the grid's rounding)."""
        return self.total_duration - (METRIC_MIN_SAMPLES + 0.5) * self.ts

    @property
    def window_start(self) -> float:
        if self.skip is not None:
            return self.skip
        return max(0.0, min(DEFAULT_SKIP_S, self.total_duration / 2, self.last_skip))

    def setup(self) -> Setup:
        self.check()
        sc = self.scenario_def
        h = self.ts / self.substeps
        plant = Plant(sc.plant)
        return Setup(self, sc, build_inputs(sc, self.total_duration, h / 2.0, self.seed), plant,
                     initial_state(sc, plant))


@dataclass
class Setup:
    """A case's inputs and trimmed plant, built once and shared by every controller."""

    case: Case
    scenario: Scenario
    inputs: Inputs
    plant: Plant
    x0: PlantState

    def run(self, ctrl: Controller, progress: Callable[[float], None] | None = None) -> SimResult:
        """One closed loop; a sensor stage (seeded from the case's seed) when the scenario has one."""
        c = self.case
        sensors = SensorStage(self.scenario.sensors, c.seed, c.ts) if self.scenario.sensors is not None else None
        return simulate(ctrl, self.inputs, c.total_duration, self.x0, plant=self.plant,
                        n_sub=c.substeps, progress=progress, sensors=sensors)


def progress_bar(label: str, case: Case, enabled: bool = True) -> ProgressBar | None:
    """A progress bar for runs long enough to want one."""
    return ProgressBar(label) if enabled and case.total_duration >= 30 else None


@dataclass
class Report:
    """The results of one case and what is written from them."""

    case: Case
    results: list[SimResult]
    extra: dict[str, Any] = field(default_factory=dict)  #: more top-level keys of metrics.json
    wall_time_s: float = 0.0

    def metrics(self) -> dict[str, dict[str, Any]]:
        if "_metrics" not in self.__dict__:
            out = {}
            limit = math.degrees(self.case.scenario_def.plant.pitch_rate_max)
            for r in self.results:
                m = compute_metrics(r, self.case.window_start, pitch_rate_limit_deg_s=limit)
                m["wall_time_s"] = r.wall_time_s
                m["realtime_factor"] = r.realtime_factor
                m["finite"] = all(bool(np.all(np.isfinite(r[k]))) for k in r.channels)
                out[r.name] = m
            self.__dict__["_metrics"] = out
        return self.__dict__["_metrics"]  # type: ignore[no-any-return]

    def document(self) -> dict[str, Any]:
        c = self.case
        sc = c.scenario_def
        return {"scenario": c.scenario, "seed": c.seed, "duration_s": c.total_duration,
                "plant": dataclasses.asdict(sc.plant),
                "sensors": None if sc.sensors is None else dataclasses.asdict(sc.sensors),
                "load_case": c.load_case(),
                "metrics_window_start_s": c.window_start, "controllers": self.metrics(),
                "overspeed": [n for n, m in self.metrics().items() if overspeeds(m)],
                "paper_table1": PAPER_TABLE1, "sim_time_s": c.total_duration * len(self.results),
                "wall_time_s": self.wall_time_s, **self.extra}

    def table(self) -> str:
        return table1_markdown(self.metrics())

    def write(self, out: Path, title: str = "", plots: bool = True) -> list[Path]:
        """metrics.json, table1.md, timeseries.csv, one OpenFAST ``.outb`` per controller and
        (``plots``) the figures into ``out``."""
        c = self.case
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(self.document(), indent=2, allow_nan=True))
        head = f"# Table I, {title + ', ' if title else ''}scenario {c.scenario}, seed {c.seed}, " \
               f"{c.total_duration:g} s, metrics from t >= {c.window_start:g} s\n\n"
        (out / "table1.md").write_text(head + self.table())
        write_timeseries(self.results, out / "timeseries.csv")
        written = [out / "metrics.json", out / "table1.md", out / "timeseries.csv"]
        for r in self.results:
            desc = (f"hosmc-plc sim_python: {r.name}, scenario {c.scenario}, seed {c.seed}, "
                    f"{c.total_duration:g} s")
            written.append(write_outb(r, out / outb_name(r.name), desc))
        if plots:
            from sim_python.plots import write_plots
            written += write_plots(self.results, out)
        return written


class ControllerBuildError(RuntimeError):
    """A controller that could not be built (bad spec text, a library that does not start)."""


class ControllerRunError(RuntimeError):
    """A controller that failed during the run."""


def run_case(case: Case, makers: list[tuple[str, Callable[[], Controller]]], progress: bool = True) -> Report:
    """Each controller (built by its maker just before its run, named ``name``) on the same
    inputs and trim, one after the other; each is closed after its run."""
    wall0 = time.perf_counter()
    setup = case.setup()
    results = []
    for name, make in makers:
        try:
            ctrl = make()
        except Exception as exc:  # the message names the controller; the cause is the user's
            raise ControllerBuildError(f"--controller {name}: {exc}") from exc
        ctrl.name = name
        try:
            results.append(setup.run(ctrl, progress_bar(name, case, progress)))
        except Exception as exc:
            raise ControllerRunError(f"controller {name} failed: {exc}") from exc
        finally:
            ctrl.close()
    return Report(case, results, wall_time_s=time.perf_counter() - wall0)
