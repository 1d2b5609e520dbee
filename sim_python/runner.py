"""Closed loop: plant + sampled controller + precomputed wind and wave inputs.

Timing: the controller is sampled every ``ts`` (default 0.01 s) at t_k = k ts with the state at
t_k; its command (pitch, and torque if it gives one) is held (zero-order hold) over the
``n_sub`` RK4 plant steps of h = ts / n_sub that follow. Pitch-only controllers get the
generator torque from Jonkman's OC3 torque law (baseline.GeneratorTorqueLaw), evaluated at the
same samples. Inputs are precomputed on the half-step grid h/2 (RK4 midpoints).

The log holds one row per controller sample (state at t_k and the command computed there).
With a sensor stage (sensors.py) the controller sees the sensed measurement and the log keeps the
true plant values; the sensed ones go to the diagnostics as ``sensed_<channel>``.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from sim_python.baseline import GeneratorTorqueLaw
from sim_python.controller import Controller, Measurement
from sim_python.plant import DEG, RPM, Plant, PlantParams, PlantState
from sim_python.waves import WaveRecord

if TYPE_CHECKING:
    from sim_python.sensors import SensorStage


@dataclass(frozen=True)
class Inputs:
    """Input series on a grid of ``dt`` seconds: hub wind [m/s] and wave record."""

    dt: float
    wind: np.ndarray
    waves: WaveRecord

    def __post_init__(self) -> None:
        if self.wind.shape != self.waves.eta.shape:
            raise ValueError("wind and wave series must have the same length")
        if abs(self.waves.dt - self.dt) > 1e-12:
            raise ValueError("wind and wave series must share the time step")


@dataclass
class SimResult:
    """Per-sample log of one closed-loop run (arrays of equal length)."""

    name: str
    ts: float
    channels: dict[str, np.ndarray]
    wall_time_s: float
    sim_time_s: float
    diag: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        if key in self.channels:
            return self.channels[key]
        return self.diag[key]

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / max(self.wall_time_s, 1e-12)


CHANNELS = ("t", "wind_m_s", "wave_elev_m", "rotor_speed_rpm", "gen_speed_rpm",
            "platform_surge_m", "platform_heave_m", "platform_pitch_deg",
            "platform_pitch_rate_deg_s", "blade_pitch_deg", "blade_pitch_rate_deg_s",
            "pitch_cmd_deg", "gen_torque_nm", "elec_power_w", "tower_top_defl_m", "rotor_thrust_n")
"""logged every run; with the two-mass drivetrain also ``shaft_torque_nm`` (Plant.load_series)"""
SENSED = ("sensed_rotor_speed_rpm", "sensed_gen_speed_rpm", "sensed_platform_pitch_rate_deg_s",
          "sensed_blade_pitch_deg")
"""with a sensor stage, the sensed values in the diagnostics (the true ones are the channels)"""


def simulate(controller: Controller, inputs: Inputs, duration: float,
             initial: PlantState, plant_params: PlantParams | None = None,
             n_sub: int = 1, progress: Callable[[float], None] | None = None,
             plant: Plant | None = None, sensors: "SensorStage | None" = None) -> SimResult:
    """Run ``controller`` in closed loop for ``duration`` seconds from ``initial``."""
    ts = controller.ts
    h = ts / n_sub
    if abs(inputs.dt - h / 2.0) > 1e-12:
        raise ValueError(f"inputs must be sampled at h/2 = {h / 2.0} s, not {inputs.dt}")
    n = int(round(duration / ts))
    need = 2 * n * n_sub + 1
    if inputs.wind.size < need:
        raise ValueError(f"inputs cover {inputs.wind.size} samples, need {need}")
    plant = plant or Plant(plant_params)
    p = plant.p
    wind = inputs.wind.tolist()
    stepper = plant.make_stepper(h, wind, inputs.waves.fx.tolist(),
                                 inputs.waves.fz.tolist(), inputs.waves.my.tolist())
    eta = inputs.waves.eta
    s = initial.as_list()
    torque_law = GeneratorTorqueLaw()
    ngear = p.gear_ratio
    eff = p.gen_eff
    cols: dict[str, list[float]] = {c: [] for c in CHANNELS}
    diag: dict[str, list[float]] = {}
    tg_offset = p.gen_torque_offset
    tg = torque_law.rated_torque + tg_offset
    pitch_cmd_rad = s[7]
    every = max(1, n // 100)
    wall0 = time.perf_counter()
    ap_t, ap_w, ap_e = cols["t"].append, cols["wind_m_s"].append, cols["wave_elev_m"].append
    ap_r, ap_g = cols["rotor_speed_rpm"].append, cols["gen_speed_rpm"].append
    ap_x, ap_z = cols["platform_surge_m"].append, cols["platform_heave_m"].append
    ap_p, ap_q = cols["platform_pitch_deg"].append, cols["platform_pitch_rate_deg_s"].append
    ap_b, ap_bd = cols["blade_pitch_deg"].append, cols["blade_pitch_rate_deg_s"].append
    ap_c, ap_tq = cols["pitch_cmd_deg"].append, cols["gen_torque_nm"].append
    ap_pe = cols["elec_power_w"].append
    ap_tt = cols["tower_top_defl_m"].append
    # states the loads after the loop need (Plant.load_series), not channels themselves
    xd_log: list[float] = []
    tqd_log: list[float] = []
    phi_log: list[float] = []
    ap_xd, ap_tqd, ap_phi = xd_log.append, tqd_log.append, phi_log.append
    sense = sensors.measure_fields if sensors is not None else None
    if sense is not None and n > 0:  # the sensed channels, first in the diagnostics (as at k = 0)
        ap_s1, ap_s2, ap_s3, ap_s4 = (diag.setdefault(key, []).append for key in SENSED)
    step_ctrl = controller.step
    for k in range(n):
        t = k * ts
        i_in = 2 * k * n_sub
        om = s[6]
        og = s[9]
        pe = eff * tg * ngear * og
        # the true measurement; with sensors only its fields (the sensed one is what is built)
        m_r, m_g, m_p, m_q, m_b, m_u = om * RPM, ngear * og * RPM, s[2] * DEG, s[5] * DEG, s[7] * DEG, wind[i_in]
        if sense is None:
            cmd = step_ctrl(Measurement(t, m_r, m_g, m_p, m_q, m_b, m_u, tg, pe))
        else:
            ms = sense(t, m_r, m_g, m_p, m_q, m_b, m_u, tg, pe)
            cmd = step_ctrl(ms)
            ap_s1(ms.rotor_speed_rpm)
            ap_s2(ms.gen_speed_rpm)
            ap_s3(ms.platform_pitch_rate_deg_s)
            ap_s4(ms.blade_pitch_deg)
        pitch_cmd_rad = cmd.pitch_deg / DEG
        if cmd.gen_torque_nm is None:
            sf = torque_law.filter(t, ngear * og)
            tg = torque_law.step(t, sf, pitch_cmd_rad, ts, k == 0)
        else:
            tg = cmd.gen_torque_nm
        tg += tg_offset  # PlantParams.gen_torque_offset (0.0: nothing changes)
        ap_t(t)
        ap_w(m_u)
        ap_e(eta[i_in])
        ap_r(m_r)
        ap_g(m_g)
        ap_x(s[0])
        ap_z(s[1])
        ap_p(m_p)
        ap_q(m_q)
        ap_b(m_b)
        ap_bd(s[8] * DEG)
        ap_c(cmd.pitch_deg)
        ap_tq(tg)
        ap_pe(eff * tg * ngear * og)
        ap_tt(s[11])
        ap_xd(s[3])
        ap_tqd(s[12])
        ap_phi(s[10])
        if cmd.diag:
            for key, val in cmd.diag.items():
                lst = diag.get(key)
                if lst is None:
                    lst = diag[key] = [math.nan] * k
                lst.append(val)
        kk = k * n_sub
        for j in range(n_sub):
            stepper(s, kk + j, pitch_cmd_rad, tg)
        if progress is not None and k % every == 0:
            progress(k / n)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(1.0)
    for lst in diag.values():
        lst.extend([math.nan] * (n - len(lst)))
    del cols["rotor_thrust_n"]
    channels = {c: np.asarray(v, dtype=float) for c, v in cols.items()}
    channels.update(plant.load_series(
        channels["wind_m_s"], np.asarray(xd_log), channels["platform_pitch_deg"] / DEG,
        channels["platform_pitch_rate_deg_s"] / DEG, np.asarray(tqd_log),
        channels["rotor_speed_rpm"] / RPM, channels["blade_pitch_deg"] / DEG, np.asarray(phi_log),
        channels["gen_speed_rpm"] / (ngear * RPM)))
    return SimResult(
        name=controller.name, ts=ts,
        channels=channels,
        wall_time_s=wall, sim_time_s=n * ts,
        diag={c: np.asarray(v, dtype=float) for c, v in diag.items()},
    )


class ProgressBar:
    """Progress on stderr: a bar ``[#####.....]  50% label`` redrawn in place on a terminal;
    one line per 10 % when stderr is a file or a pipe (a log gets no carriage returns)."""

    def __init__(self, label: str, width: int = 30, stream=None):
        self.label = label
        self.width = width
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1

    def __call__(self, frac: float) -> None:
        pct = int(frac * 100) if self.tty else 10 * int(frac * 10)
        if pct == self._last:
            return
        self._last = pct
        if not self.tty:
            self.stream.write(f"{self.label}: {pct}%\n")
        else:
            nfill = int(frac * self.width)
            self.stream.write(f"\r[{'#' * nfill}{'.' * (self.width - nfill)}] {pct:3d}% {self.label}")
            if frac >= 1.0:
                self.stream.write("\n")
        self.stream.flush()
