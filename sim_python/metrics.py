"""Performance metrics of a closed-loop run (paper Table I plus what a turbine engineer reads).

All metrics use the window t >= ``skip`` (default 60 s: the paper does not say whether it drops
a start-up transient; our runs start from trim, and 60 s covers the slow-loop settling of the
baseline speed loop, 2 pi / 0.2 rad/s ~ 31 s, twice).

Three layers, each built on the one before, so that every host (our simulator, OpenFAST's
outputs) gets the same names and definitions:

- :func:`series_metrics` (plain arrays at the host's output step): rotor speed mean/std/max,
  blade-pitch travel, pitch-rate RMS (of the sampled differences), the largest per-sample pitch
  jump, pitch-rate sign reversals per minute, generator power mean/std, and mean/std/max |x| of
  extra channels.
- :func:`turbine_metrics` (same arrays, extends the above): actuator duty cycle = mean |pitch
  rate| / the pitch-rate limit (8 deg/s for the NREL 5 MW, ``PITCH_RATE_LIMIT_DEG_S``), the
  overspeed against ``ROTOR_SPEED_LIMIT_RPM`` (time above it, max / limit), platform pitch
  mean/std, and the 1 Hz damage-equivalent load of each load channel (fatigue.py) beside its
  mean/std/max.
- :func:`compute_metrics` (a :class:`SimResult`): Table I (mean and population standard
  deviation of rotor speed [rpm], platform pitch [deg], platform pitch rate [deg/s]) plus
  :func:`turbine_metrics` with the rotor thrust (and, with the two-mass drivetrain, the
  low-speed shaft torque) as load channels, platform surge, and rbfnn_share = RMS(uNN) /
  RMS(u0) when the controller reports them (else None).

Power is ``gen_power_w``, the generator's electrical output (OpenFAST's GenPwr).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from sim_python.fatigue import WOHLER_M, del_metrics
from sim_python.plant import PlantParams
from sim_python.runner import SimResult

PAPER_TABLE1: dict[str, dict[str, dict[str, float]]] = {
    "baseline": {
        "rotor_speed_rpm": {"mean": 12.2808, "std": 1.3930},
        "platform_pitch_deg": {"mean": 1.9693, "std": 1.1694},
        "platform_pitch_rate_deg_s": {"mean": -6.32e-4, "std": 0.4088},
    },
    "rbfnn-hosmc": {
        "rotor_speed_rpm": {"mean": 11.9771, "std": 0.4340},
        "platform_pitch_deg": {"mean": 1.9952, "std": 0.8875},
        "platform_pitch_rate_deg_s": {"mean": 3.1236e-5, "std": 0.3473},
    },
}
TABLE1_KEYS = ("rotor_speed_rpm", "platform_pitch_deg", "platform_pitch_rate_deg_s")

PITCH_RATE_LIMIT_DEG_S = math.degrees(PlantParams().pitch_rate_max)
"""the NREL 5 MW's blade-pitch rate limit, 8 deg/s (Jonkman et al. 2009, ch. 7; the baseline
DISCON's PC_MaxRat; fowt_model.md section 3), the plant's actuator limit"""
ROTOR_SPEED_RATED_RPM = 12.1
"""the NREL 5 MW's rated rotor speed [rpm] (Jonkman et al. 2009, Table 1-1)"""
OVERSPEED_FACTOR = 1.10
"""declared overspeed limit as a multiple of rated: 10 % above rated. An assumption of this
project for a metric, not a protection setting taken from a document: the NREL 5 MW reports
define no overspeed trip (ROSCO's NREL-5MW DISCON.IN has its generator-speed shutdown off)."""
ROTOR_SPEED_LIMIT_RPM = ROTOR_SPEED_RATED_RPM * OVERSPEED_FACTOR
"""13.31 rpm"""


def _ms(x: np.ndarray) -> dict[str, float]:
    return {"mean": float(np.mean(x)), "std": float(np.std(x))}


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(math.sqrt(np.mean(x * x))) if x.size else math.nan


def compute_metrics(r: SimResult, skip: float = 60.0,
                    pitch_rate_limit_deg_s: float = PITCH_RATE_LIMIT_DEG_S,
                    rotor_speed_limit_rpm: float = ROTOR_SPEED_LIMIT_RPM) -> dict[str, Any]:
    """Metrics dict of one run (keys as in metrics.json; module docstring)."""
    t = r["t"]
    loads = {"rotor_thrust_kn": r["rotor_thrust_n"] / 1e3}
    if "shaft_torque_nm" in r.channels:
        loads["shaft_torque_knm"] = r["shaft_torque_nm"] / 1e3
    out = turbine_metrics(t, r["rotor_speed_rpm"], r["blade_pitch_deg"], r["elec_power_w"], skip,
                          platform_pitch_deg=r["platform_pitch_deg"], loads=loads,
                          pitch_rate_limit_deg_s=pitch_rate_limit_deg_s,
                          rotor_speed_limit_rpm=rotor_speed_limit_rpm)
    w = t >= skip
    tw = t[w]
    span = float(tw[-1] - tw[0] + r.ts)
    out["blade_pitch_travel_per_100s_deg"] = out["blade_pitch_travel_deg"] * 100.0 / span
    # the command (what the controller asked, before any actuator): a rate-limited reference
    # never steps by more than rate limit x Ts
    dc = np.diff(r["pitch_cmd_deg"][w])
    out["pitch_cmd_jump_max_deg"] = float(np.max(np.abs(dc)))
    out["pitch_cmd_rate_violations"] = int(np.count_nonzero(np.abs(dc) > pitch_rate_limit_deg_s * r.ts * (1 + 1e-9)))
    for k in TABLE1_KEYS[1:]:
        out[k] = _ms(r[k][w])
    out["platform_surge_m"] = _ms(r["platform_surge_m"][w])
    if "u0" in r.diag and "uNN" in r.diag:
        u0 = _rms(r.diag["u0"][w])
        out["rbfnn_share"] = _rms(r.diag["uNN"][w]) / u0 if u0 > 0 else None
    else:
        out["rbfnn_share"] = None
    return out


def turbine_metrics(t: np.ndarray, rotor_speed_rpm: np.ndarray, blade_pitch_deg: np.ndarray,
                    gen_power_w: np.ndarray, skip: float = 60.0,
                    platform_pitch_deg: np.ndarray | None = None,
                    loads: dict[str, np.ndarray] | None = None,
                    pitch_rate_limit_deg_s: float = PITCH_RATE_LIMIT_DEG_S,
                    rotor_speed_limit_rpm: float = ROTOR_SPEED_LIMIT_RPM,
                    reversal_deadband_deg: float = 1e-4) -> dict[str, Any]:
    """:func:`series_metrics` (unchanged, the load channels as its ``extra``) plus, over the
    same window:

    - actuator_duty_cycle: mean |(beta_{k+1} - beta_k) / (t_{k+1} - t_k)| / the pitch-rate limit;
      pitch_rate_limit_deg_s: that limit;
    - rotor_speed_limit_rpm, overspeed_s (time with the rotor speed above the limit: samples
      above it times the output step), overspeed_ratio (max / limit);
    - platform_pitch_deg mean / std when given;
    - for each load channel (named as in fatigue.WOHLER_M, e.g. rotor_thrust_kn): del_1hz (its
      1 Hz damage-equivalent load, same unit) and wohler_m, beside mean / std / absmax.
    """
    out = series_metrics(t, rotor_speed_rpm, blade_pitch_deg, gen_power_w, skip, extra=loads,
                         reversal_deadband_deg=reversal_deadband_deg)
    t = np.asarray(t, dtype=float)
    w = t >= skip
    tw = t[w]
    rate = np.diff(np.asarray(blade_pitch_deg, dtype=float)[w]) / np.diff(tw)
    out["actuator_duty_cycle"] = float(np.mean(np.abs(rate))) / pitch_rate_limit_deg_s
    out["pitch_rate_limit_deg_s"] = float(pitch_rate_limit_deg_s)
    wr = np.asarray(rotor_speed_rpm, dtype=float)[w]
    dt_out = float(tw[-1] - tw[0]) / (tw.size - 1)
    out["rotor_speed_limit_rpm"] = float(rotor_speed_limit_rpm)
    out["overspeed_s"] = int(np.count_nonzero(wr > rotor_speed_limit_rpm)) * dt_out
    out["overspeed_ratio"] = float(np.max(wr)) / rotor_speed_limit_rpm
    if platform_pitch_deg is not None:
        out["platform_pitch_deg"] = _ms(np.asarray(platform_pitch_deg, dtype=float)[w])
    for name, d in del_metrics(t, loads or {}, skip).items():
        out[name]["del_1hz"] = d
        out[name]["wohler_m"] = WOHLER_M[name]
    return out


def _load_cell(key: str, stat: str, fmt: str) -> Callable[[dict[str, Any]], str]:
    return lambda m: format(m[key][stat], fmt) if key in m else "-"


TURBINE_ROWS: list[tuple[str, Callable[[dict[str, Any]], str]]] = [
    ("blade-pitch travel [deg]", lambda m: f"{m['blade_pitch_travel_deg']:.1f}"),
    ("pitch-rate RMS [deg/s]", lambda m: f"{m['blade_pitch_rate_rms_deg_s']:.3f}"),
    ("actuator duty cycle (mean abs. rate / limit)", lambda m: f"{m['actuator_duty_cycle']:.3f}"),
    ("pitch-rate sign reversals [1/min]", lambda m: f"{m['pitch_reversals_per_min']:.1f}"),
    ("largest per-sample pitch jump [deg]", lambda m: f"{m['pitch_jump_max_deg']:.3f}"),
    ("rotor speed max [rpm]", lambda m: f"{m['rotor_speed_rpm']['max']:.3f}"),
    ("time above the overspeed limit [s]", lambda m: f"{m['overspeed_s']:.2f}"),
    ("mean gen. power [MW]", lambda m: f"{m['gen_power_w']['mean'] / 1e6:.3f}"),
    ("std gen. power [MW]", lambda m: f"{m['gen_power_w']['std'] / 1e6:.3f}"),
    ("rotor thrust mean [kN]", _load_cell("rotor_thrust_kn", "mean", ".0f")),
    ("rotor thrust DEL 1 Hz, m = 4 [kN]", _load_cell("rotor_thrust_kn", "del_1hz", ".1f")),
    ("LSS torque DEL 1 Hz, m = 4 [kN m]", _load_cell("shaft_torque_knm", "del_1hz", ".1f")),
]
"""(label, cell) rows of what a turbine engineer reads, shared by Table I and the campaign"""


def table1_markdown(metrics: dict[str, dict[str, Any]]) -> str:
    """Paper Table I side by side with the simulated controllers, plus extra rows."""
    names = list(metrics)
    cols = [f"{n} (sim)" for n in names] + [f"{n} (paper)" for n in PAPER_TABLE1]
    lines = ["| quantity | " + " | ".join(cols) + " |",
             "|---|" + "---|" * len(cols)]
    labels = {"rotor_speed_rpm": "rotor speed [rpm]", "platform_pitch_deg": "platform pitch [deg]",
              "platform_pitch_rate_deg_s": "platform pitch rate [deg/s]"}
    for key in TABLE1_KEYS:
        for stat in ("mean", "std"):
            row = [f"{metrics[n][key][stat]:.4g}" for n in names]
            row += [f"{PAPER_TABLE1[p][key][stat]:.4g}" for p in PAPER_TABLE1]
            lines.append(f"| {stat} {labels[key]} | " + " | ".join(row) + " |")
    extra = TURBINE_ROWS + [("RBFNN share RMS(uNN)/RMS(u0)",
                             lambda m: "-" if m.get("rbfnn_share") is None else f"{m['rbfnn_share']:.3g}"),
                            ("above the overspeed limit", _overspeed_cell)]
    for label, fn in extra:
        row = [fn(metrics[n]) for n in names] + ["-"] * len(PAPER_TABLE1)
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    notes = overspeed_lines(metrics)
    return "\n".join(lines) + "\n" + "".join(f"\n**{n}**\n" for n in notes)


def overspeeds(m: dict[str, Any]) -> bool:
    """The rotor speed exceeded the overspeed limit (``rotor_speed_limit_rpm``, by default
    ROTOR_SPEED_LIMIT_RPM, the one place the limit lives) somewhere in the metric window."""
    return bool(m["rotor_speed_rpm"]["max"] > m["rotor_speed_limit_rpm"]) or not math.isfinite(m["rotor_speed_rpm"]["max"])


def _overspeed_cell(m: dict[str, Any]) -> str:
    return f"YES: {m['overspeed_ratio']:.2f} x the limit" if overspeeds(m) else "no"


def overspeed_lines(metrics: dict[str, dict[str, Any]]) -> list[str]:
    """One sentence per controller whose rotor speed exceeded the overspeed limit."""
    return [f"OVERSPEED: {n}: rotor speed up to {m['rotor_speed_rpm']['max']:.2f} rpm, above the overspeed limit "
            f"{m['rotor_speed_limit_rpm']:.2f} rpm ({OVERSPEED_FACTOR:g} x rated) for {m['overspeed_s']:.2f} s of the "
            f"metric window" for n, m in metrics.items() if overspeeds(m)]


def series_metrics(t: np.ndarray, rotor_speed_rpm: np.ndarray, blade_pitch_deg: np.ndarray,
                   gen_power_w: np.ndarray, skip: float = 60.0,
                   extra: dict[str, np.ndarray] | None = None,
                   reversal_deadband_deg: float = 1e-4) -> dict[str, Any]:
    """Metrics of plain time series sampled at the host's output step (any host: OpenFAST's
    .out channels, our simulator's arrays), over the window t >= ``skip``.

    - rotor speed mean / std / max [rpm];
    - blade_pitch_travel_deg: sum |beta_{k+1} - beta_k| [deg];
    - blade_pitch_rate_rms_deg_s: RMS of (beta_{k+1} - beta_k) / (t_{k+1} - t_k) [deg/s];
    - pitch_jump_max_deg: the largest |beta_{k+1} - beta_k| between two output samples [deg],
      with the time it happened;
    - pitch_reversals_per_min: sign changes of the pitch increments per minute of window,
      increments within ``reversal_deadband_deg`` of 0 skipped (a held command is not a
      reversal; float32 noise is not one either);
    - gen power mean / std [W];
    - for each ``extra`` channel (e.g. tower-base fore-aft moment, rotor thrust): mean / std /
      max of |x|.
    """
    t = np.asarray(t, dtype=float)
    w = t >= skip
    if w.sum() < 3:
        raise ValueError(f"metric window t >= {skip} s holds fewer than three samples")
    tw = t[w]
    beta = np.asarray(blade_pitch_deg, dtype=float)[w]
    wr = np.asarray(rotor_speed_rpm, dtype=float)[w]
    dbeta = np.diff(beta)
    rate = dbeta / np.diff(tw)
    k = int(np.argmax(np.abs(dbeta)))
    steps = dbeta[np.abs(dbeta) > reversal_deadband_deg]
    reversals = int(np.count_nonzero(np.sign(steps[1:]) != np.sign(steps[:-1])))
    minutes = (tw[-1] - tw[0]) / 60.0
    out: dict[str, Any] = {
        "rotor_speed_rpm": {**_ms(wr), "max": float(np.max(wr))},
        "blade_pitch_deg": _ms(beta),
        "blade_pitch_travel_deg": float(np.abs(dbeta).sum()),
        "blade_pitch_rate_rms_deg_s": _rms(rate),
        "pitch_jump_max_deg": float(abs(dbeta[k])),
        "pitch_jump_max_t_s": float(tw[k + 1]),
        "pitch_reversals_per_min": reversals / minutes if minutes > 0 else math.nan,
        "gen_power_w": _ms(np.asarray(gen_power_w, dtype=float)[w]),
        "window_s": [float(tw[0]), float(tw[-1])],
    }
    for name, x in (extra or {}).items():
        xw = np.asarray(x, dtype=float)[w]
        out[name] = {**_ms(xw), "absmax": float(np.max(np.abs(xw)))}
    return out
