"""Load-case campaigns: every (wind speed, seed, controller) case on a process pool or on Dask.

- :func:`campaign_cases` makes the case list from a base :class:`~sim_python.run.Case` (its
  scenario, duration, sea state, plant settings), the wind speeds, the seeds and the
  controllers; every case is checked before anything runs.
- :func:`run_task` is the worker: it takes one :class:`CaseTask` (plain, picklable data: the
  case, the controller's registry text, its display name), builds the controller from the
  registry, runs the case through :func:`~sim_python.run.run_case` and returns a plain dict
  (the case's metrics.json document, optionally its .outb bytes, or the error). It writes no
  file, so a worker on another machine needs the package, not the client's file system (a
  DISCON library and its input file must exist at the same path on the workers).
- Two engines behind one interface (:class:`Engine`: ``submit_all(fn, tasks)`` yields
  (index, result or exception) as cases finish): :class:`LocalPool` (a
  ``concurrent.futures.ProcessPoolExecutor``, spawned processes) and :class:`DaskEngine`
  (``distributed.Client`` on a scheduler address, or on a ``LocalCluster`` of ``jobs``
  single-threaded worker processes when no address is given: the same submission code either
  way).
- :func:`run_campaign` drives an engine over the cases, reports progress for the whole
  campaign and each failed case, and returns a :class:`CampaignResult`; its
  :meth:`~CampaignResult.write` writes ``cases/ws<V>_seed<S>/<controller>/metrics.json`` per
  case and the campaign table (:func:`aggregate`: per wind speed and controller, the mean over
  the seeds and the spread: sample standard deviation, min and max) as ``campaign.md``,
  ``campaign.csv`` and ``campaign.json``, and the figures ``campaign_stats.png`` and
  ``tradeoff.png`` (rotor-speed std against blade-pitch travel, every controller a point).

The tables depend only on the cases' metrics, in a fixed order (wind speed, controller as
given, seed), never on the engine, the completion order or the wall clock: a campaign on the
local pool and on Dask gives identical ``campaign.*`` files. Wall times, the engine and the
worker count go to ``campaign_run.json``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol, Sequence

import numpy as np

from sim_python.metrics import ROTOR_SPEED_LIMIT_RPM
from sim_python.run import Case, CaseError, run_case

ENGINES = ("local", "dask")


@dataclass(frozen=True)
class CaseTask:
    """One case of a campaign, as plain data a worker process can unpickle."""

    index: int
    wind_speed: float
    seed: int
    controller: str
    """registry text: ``baseline``, ``rbfnn-hosmc-c:q``, ``discon:PATH,infile=FILE``, ..."""
    name: str
    """display name, unique in the campaign"""
    case: Case
    discon_infile: str | None = None
    outb: bool = False
    """also return the run's .outb bytes"""

    @property
    def folder(self) -> str:
        """The case's folder under ``cases/``."""
        return f"ws{self.wind_speed:g}_seed{self.seed}/{safe_name(self.name)}"

    def label(self) -> str:
        return f"wind {self.wind_speed:g} m/s, seed {self.seed}, {self.name}"


def safe_name(name: str) -> str:
    """A controller name as a file or folder name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def campaign_cases(base: Case, wind_speeds: Sequence[float], seeds: Sequence[int],
                   controllers: Sequence[tuple[str, str]], discon_infile: str | None = None,
                   outb: bool = False) -> list[CaseTask]:
    """The campaign's cases in table order (wind speed, controller as given, seed);
    ``controllers`` are (display name, registry text). CaseError for the first case that
    breaks a rule (the message names the option)."""
    if not wind_speeds:
        raise CaseError("--wind-speeds: give at least one wind speed")
    if not seeds:
        raise CaseError("--seeds: give at least one seed")
    if not controllers:
        raise CaseError("--controller: give at least one controller")
    for opt, values in (("--wind-speeds", wind_speeds), ("--seeds", seeds)):
        if len(set(values)) != len(values):
            raise CaseError(f"{opt}: a value is given twice")
    tasks: list[CaseTask] = []
    for v in wind_speeds:
        for name, text in controllers:
            for s in seeds:
                case = replace(base, wind_speed=float(v), seed=int(s))
                try:
                    case.check()
                except CaseError as exc:
                    msg = str(exc)
                    if msg.startswith("--wind-speed:"):
                        msg = "--wind-speeds:" + msg[len("--wind-speed:"):]
                    elif msg.startswith("--seed:"):
                        msg = "--seeds:" + msg[len("--seed:"):]
                    raise CaseError(msg) from None
                tasks.append(CaseTask(len(tasks), float(v), int(s), text, name, case, discon_infile, outb))
    return tasks


def run_task(task: CaseTask) -> dict[str, Any]:
    """Run one case (in a worker): ``{"ok": True, "document": metrics.json's dict, "outb":
    bytes or None}`` or ``{"ok": False, "error": "..."}``. Never raises for the case's own
    failures (a controller that does not build or fails during the run)."""
    from sim_python.controller import ControllerContext
    from sim_python.outputs import write_outb
    from sim_python.registry import make_controller

    try:
        ctx = ControllerContext(ts=task.case.ts, discon_infile=task.discon_infile)
        report = run_case(task.case, [(task.name, partial(make_controller, task.controller, ctx))],
                          progress=False)
        doc = report.document()
        doc["campaign_case"] = {"wind_speed_m_s": task.wind_speed, "seed": task.seed,
                                "controller": task.name, "controller_spec": task.controller}
        blob = None
        if task.outb:
            import tempfile

            with tempfile.TemporaryDirectory(prefix="hosmc-outb-") as tmp:
                p = write_outb(report.results[0], Path(tmp) / "run.outb",
                               f"hosmc-plc sweep: {task.label()}")
                blob = p.read_bytes()
        return {"ok": True, "document": _plain(doc), "outb": blob}
    except Exception as exc:  # the case failed; the campaign goes on
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}"}


def _plain(x: Any) -> Any:
    """JSON-able copy (numpy scalars to floats) so that both engines return the same data."""
    return json.loads(json.dumps(x, allow_nan=True, default=float))


# ---------------------------------------------------------------- engines

class Engine(Protocol):
    """Where cases run: ``submit_all`` yields (index, result or the exception) as they finish."""

    name: str
    workers: int

    def submit_all(self, fn: Callable[[CaseTask], dict[str, Any]],
                   tasks: Sequence[CaseTask]) -> Iterator[tuple[int, Any]]: ...

    def close(self) -> None: ...


class LocalPool:
    """A local pool of ``jobs`` spawned worker processes."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.workers = jobs
        self._pool = ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"))

    def submit_all(self, fn: Callable[[CaseTask], dict[str, Any]],
                   tasks: Sequence[CaseTask]) -> Iterator[tuple[int, Any]]:
        futures = {self._pool.submit(fn, t): t.index for t in tasks}
        for fut in as_completed(futures):
            try:
                yield futures[fut], fut.result()
            except Exception as exc:  # a worker process that died (BrokenProcessPool)
                yield futures[fut], exc

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine:
    """A Dask ``distributed`` client: on ``scheduler`` (an address such as
    ``tcp://10.0.0.5:8786``) or, without one, on a ``LocalCluster`` of ``jobs`` worker
    processes with one thread each (the simulator is pure Python: threads would share the GIL)."""

    name = "dask"

    def __init__(self, jobs: int, scheduler: str | None = None) -> None:
        import logging

        from distributed import Client, LocalCluster

        self._cluster = None
        if scheduler is None:
            self._cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self._client = Client(self._cluster)
        else:
            self._client = Client(scheduler, timeout=30)
        self.workers = len(self._client.scheduler_info().get("workers", {})) or jobs
        self.address = self._client.scheduler.address

    def submit_all(self, fn: Callable[[CaseTask], dict[str, Any]],
                   tasks: Sequence[CaseTask]) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed as dask_completed

        futures = [self._client.submit(fn, t, pure=False) for t in tasks]
        index = {f.key: t.index for f, t in zip(futures, tasks)}
        for fut in dask_completed(futures):
            try:
                yield index[fut.key], fut.result()
            except Exception as exc:  # a worker that died (KilledWorker) or lost the task
                yield index[fut.key], exc

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_engine(engine: str, jobs: int, scheduler: str | None = None) -> Engine:
    """The engine by name (``local`` or ``dask``)."""
    if engine == "local":
        if scheduler is not None:
            raise CaseError("--scheduler: only with --engine dask")
        return LocalPool(jobs)
    if engine == "dask":
        return DaskEngine(jobs, scheduler)
    raise CaseError(f"--engine: expected one of {', '.join(ENGINES)}, got {engine!r}")


# ---------------------------------------------------------------- the campaign

@dataclass
class CampaignResult:
    """Every case's outcome in table order."""

    tasks: list[CaseTask]
    results: list[dict[str, Any]]
    """per task: the worker's dict (``ok``, ``document`` or ``error``)"""
    engine: str = ""
    workers: int = 0
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> list[tuple[CaseTask, str]]:
        return [(t, r["error"]) for t, r in zip(self.tasks, self.results) if not r["ok"]]

    def table(self) -> dict[str, Any]:
        return aggregate(self.tasks, self.results)

    def write(self, out: Path, plots: bool = True) -> list[Path]:
        """Per-case metrics.json (and .outb), campaign.md/.csv/.json, campaign_run.json, figures."""
        out.mkdir(parents=True, exist_ok=True)
        written: list[Path] = []
        for t, r in zip(self.tasks, self.results):
            d = out / "cases" / t.folder
            d.mkdir(parents=True, exist_ok=True)
            if r["ok"]:
                (d / "metrics.json").write_text(json.dumps(r["document"], indent=2, allow_nan=True))
                written.append(d / "metrics.json")
                if r.get("outb"):
                    (d / f"{safe_name(t.name)}.outb").write_bytes(r["outb"])
                    written.append(d / f"{safe_name(t.name)}.outb")
            else:
                (d / "error.txt").write_text(r["error"] + "\n")
                written.append(d / "error.txt")
        tab = self.table()
        (out / "campaign.json").write_text(json.dumps(tab, indent=1, allow_nan=True) + "\n")
        (out / "campaign.csv").write_text(table_csv(tab))
        (out / "campaign.md").write_text(table_markdown(tab))
        run_info = {"engine": self.engine, "workers": self.workers, "cases": len(self.tasks),
                    "failed": len(self.failed), "wall_time_s": self.wall_time_s,
                    "sim_time_s": sum(t.case.total_duration for t in self.tasks), **self.extra}
        (out / "campaign_run.json").write_text(json.dumps(run_info, indent=1) + "\n")
        written += [out / "campaign.json", out / "campaign.csv", out / "campaign.md", out / "campaign_run.json"]
        if plots:
            from sim_python.plots import write_campaign_plots

            written += write_campaign_plots(tab, out)
        return written


def run_campaign(tasks: Sequence[CaseTask], engine: Engine,
                 progress: Callable[[float], None] | None = None,
                 on_failure: Callable[[CaseTask, str], None] | None = None) -> CampaignResult:
    """Every task on ``engine``; ``progress(fraction done)`` after each case, ``on_failure(task,
    error)`` for each failed one; the rest always completes."""
    wall0 = time.perf_counter()
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    pos = {t.index: i for i, t in enumerate(tasks)}
    done = 0
    if progress is not None:
        progress(0.0)
    for index, res in engine.submit_all(run_task, tasks):
        i = pos[index]
        if isinstance(res, BaseException):
            res = {"ok": False, "error": f"worker lost: {type(res).__name__}: {res}"}
        results[i] = res
        done += 1
        if not res["ok"] and on_failure is not None:
            on_failure(tasks[i], res["error"])
        if progress is not None:
            progress(done / len(tasks))
    final = [r if r is not None else {"ok": False, "error": "no result"} for r in results]
    return CampaignResult(list(tasks), final, engine.name, engine.workers, time.perf_counter() - wall0)


# ---------------------------------------------------------------- aggregation

def _get(m: dict[str, Any], path: tuple[str, ...]) -> float:
    x: Any = m
    for p in path:
        if not isinstance(x, dict) or p not in x:
            return math.nan
        x = x[p]
    return math.nan if x is None else float(x)


CAMPAIGN_METRICS: tuple[tuple[str, str, tuple[str, ...], str], ...] = (
    # (column, label, path in a controller's metrics, Markdown format)
    ("rotor_speed_mean_rpm", "rotor speed mean [rpm]", ("rotor_speed_rpm", "mean"), ".3f"),
    ("rotor_speed_std_rpm", "rotor speed std [rpm]", ("rotor_speed_rpm", "std"), ".3f"),
    ("rotor_speed_max_rpm", "rotor speed max [rpm]", ("rotor_speed_rpm", "max"), ".2f"),
    ("overspeed_s", f"time above {ROTOR_SPEED_LIMIT_RPM:.2f} rpm [s]", ("overspeed_s",), ".1f"),
    ("overspeed_ratio", "rotor speed max / overspeed limit [-]", ("overspeed_ratio",), ".3f"),
    ("platform_pitch_mean_deg", "platform pitch mean [deg]", ("platform_pitch_deg", "mean"), ".3f"),
    ("platform_pitch_std_deg", "platform pitch std [deg]", ("platform_pitch_deg", "std"), ".3f"),
    ("platform_pitch_rate_std_deg_s", "platform pitch rate std [deg/s]", ("platform_pitch_rate_deg_s", "std"), ".3f"),
    ("blade_pitch_travel_deg", "blade-pitch travel [deg]", ("blade_pitch_travel_deg",), ".0f"),
    ("pitch_rate_rms_deg_s", "pitch-rate RMS [deg/s]", ("blade_pitch_rate_rms_deg_s",), ".3f"),
    ("actuator_duty_cycle", "actuator duty cycle [-]", ("actuator_duty_cycle",), ".3f"),
    ("pitch_reversals_per_min", "pitch-rate reversals [1/min]", ("pitch_reversals_per_min",), ".0f"),
    ("pitch_jump_max_deg", "largest pitch jump [deg]", ("pitch_jump_max_deg",), ".3f"),
    ("gen_power_mean_mw", "power mean [MW]", ("gen_power_w", "mean"), ".3f"),
    ("gen_power_std_mw", "power std [MW]", ("gen_power_w", "std"), ".3f"),
    ("thrust_del_kn", "rotor thrust DEL, m = 4 [kN]", ("rotor_thrust_kn", "del_1hz"), ".1f"),
    ("shaft_torque_del_knm", "LSS torque DEL, m = 4 [kN m]", ("shaft_torque_knm", "del_1hz"), ".1f"),
    ("rbfnn_share", "RBFNN share RMS(uNN)/RMS(u0) [-]", ("rbfnn_share",), ".3f"),
)
"""the campaign's columns; power in MW (the metrics hold W)"""

_SCALE = {"gen_power_mean_mw": 1e-6, "gen_power_std_mw": 1e-6}


def aggregate(tasks: Sequence[CaseTask], results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Rows per (wind speed, controller) in case order: for each campaign metric the mean over
    the seeds that ran, the sample standard deviation (n - 1; None for one seed), min and max;
    the failed cases; the campaign's settings (from the first case)."""
    groups: dict[tuple[float, str], list[dict[str, Any]]] = {}
    order: list[tuple[float, str]] = []
    seeds: dict[tuple[float, str], list[int]] = {}
    failed = []
    for t, r in zip(tasks, results):
        k = (t.wind_speed, t.name)
        if k not in groups:
            groups[k], seeds[k] = [], []
            order.append(k)
        if r["ok"]:
            groups[k].append(r["document"]["controllers"][t.name])
            seeds[k].append(t.seed)
        else:
            failed.append({"wind_speed_m_s": t.wind_speed, "seed": t.seed, "controller": t.name,
                           "error": r["error"]})
    rows = []
    for k in order:
        row: dict[str, Any] = {"wind_speed_m_s": k[0], "controller": k[1], "seeds": seeds[k]}
        for col, _label, path, _fmt in CAMPAIGN_METRICS:
            vals = [v * _SCALE.get(col, 1.0) for v in (_get(m, path) for m in groups[k]) if math.isfinite(v)]
            if not vals:
                row[col] = None
                continue
            a = np.asarray(vals)
            row[col] = {"mean": float(math.fsum(vals) / len(vals)),
                        "std": float(np.std(a, ddof=1)) if len(vals) > 1 else None,
                        "min": float(a.min()), "max": float(a.max())}
        rows.append(row)
    first = tasks[0].case if tasks else Case()
    lc = first.load_case()
    settings = {"scenario": first.scenario, "duration_s": first.total_duration,
                "metrics_window_start_s": first.window_start, "turbulence_percent": lc["turbulence_percent"],
                "hs_m": lc["hs_m"], "tp_s": lc["tp_s"], "plant": list(first.plant), "sensors": first.sensors,
                "ts_s": first.ts, "substeps": first.substeps,
                "wind_speeds_m_s": sorted({t.wind_speed for t in tasks}),
                "seeds": sorted({t.seed for t in tasks}),
                "controllers": {t.name: t.controller for t in tasks}}
    columns = [{"column": c, "label": lab} for c, lab, _p, _f in CAMPAIGN_METRICS]
    return {"settings": settings, "columns": columns, "rows": rows, "failed": failed}


def table_markdown(tab: dict[str, Any]) -> str:
    """The campaign table: a row per wind speed and controller, mean over seeds +- std."""
    s = tab["settings"]
    used = [(c, lab, fmt) for c, lab, _p, fmt in CAMPAIGN_METRICS
            if any(r.get(c) is not None for r in tab["rows"])]
    head = (f"# Campaign: scenario {s['scenario']}, {s['duration_s']:g} s, metrics from t >= "
            f"{s['metrics_window_start_s']:g} s, seeds {', '.join(map(str, s['seeds']))}\n\n"
            f"Turbulence {_fmt_opt(s['turbulence_percent'], '%')}, Hs {_fmt_opt(s['hs_m'], ' m')}, "
            f"Tp {_fmt_opt(s['tp_s'], ' s')}; cells: mean over the seeds (+- sample std when there are "
            "several).\n\n")
    lines = ["| wind [m/s] | controller | seeds | " + " | ".join(lab for _, lab, _ in used) + " |",
             "|---|---|---|" + "---|" * len(used)]
    for r in tab["rows"]:
        cells = []
        for c, _lab, fmt in used:
            v = r.get(c)
            if v is None:
                cells.append("-")
            elif v["std"] is None:
                cells.append(format(v["mean"], fmt))
            else:
                cells.append(f"{format(v['mean'], fmt)} +- {format(v['std'], fmt)}")
        lines.append(f"| {r['wind_speed_m_s']:g} | {r['controller']} | {len(r['seeds'])} | " + " | ".join(cells) + " |")
    text = head + "\n".join(lines) + "\n"
    if tab["failed"]:
        text += "\nFailed cases:\n\n" + "".join(
            f"- wind {f['wind_speed_m_s']:g} m/s, seed {f['seed']}, {f['controller']}: {f['error']}\n"
            for f in tab["failed"])
    return text


def _fmt_opt(v: float | None, unit: str) -> str:
    return "-" if v is None else f"{v:g}{unit}"


def table_csv(tab: dict[str, Any]) -> str:
    """The campaign table as CSV: per metric its mean, std, min, max columns."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = [c for c, _l, _p, _f in CAMPAIGN_METRICS]
    w.writerow(["wind_speed_m_s", "controller", "n_seeds"] + [f"{c}_{s}" for c in cols for s in ("mean", "std", "min", "max")])
    for r in tab["rows"]:
        cells: list[str] = []
        for c in cols:
            v = r.get(c)
            for s in ("mean", "std", "min", "max"):
                x = None if v is None else v[s]
                cells.append("" if x is None else repr(x))
        w.writerow([repr(r["wind_speed_m_s"]), r["controller"], len(r["seeds"])] + cells)
    return buf.getvalue()
