"""Sensors as on a turbine: the stage between the plant and every controller (docs/plant.md 6).

The runner hands the true :class:`~sim_python.controllers.Measurement` to
:meth:`SensorStage.measure` and the controller gets what it returns; the log keeps the true
values. Each channel:

- generator speed: an incremental encoder on the high-speed shaft, ``gen_counts_per_rev``
  counts per revolution (1024 lines, x4 quadrature decoding); the speed is the count
  difference over a window of ``gen_window`` controller samples, times 2 pi / (counts x window
  length). The shaft angle is the trapezoidal integral of the true speed at the samples; its
  phase at t = 0 is random (seeded), and before t = 0 the shaft is taken to have turned at its
  initial speed, so the first windows are full.
- rotor speed: the same on the low-speed shaft, ``rotor_counts_per_rev`` (a large-bore magnetic
  ring encoder) and ``rotor_window``.
- platform pitch rate: a MEMS gyro, white rate noise of density ``gyro_noise_density``
  [deg/s/sqrt(Hz), one-sided] sampled every Ts (standard deviation density * sqrt(1 / (2 Ts)),
  the band up to Nyquist), plus a bias that wanders as a first-order Gauss-Markov process with
  standard deviation ``gyro_bias_instability`` and correlation time ``gyro_bias_time``.
- blade pitch: the pitch encoder's resolution ``pitch_resolution_deg`` (round to nearest).
- platform pitch angle, hub wind, torque, power: passed through unchanged.

Determinism: one ``numpy.random.default_rng([seed, 0x5E45])`` per stage, seeded from the run's
seed (fixed integers, no hash()); every controller of a run gets a fresh stage with the same
seed, so all see the same noise. Defaults are in :class:`SensorParams` (sources in the docs).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from sim_python.controller import Measurement

RPM_TO_RADS = 2.0 * math.pi / 60.0
_STREAM = 0x5E45  # second seed word: the sensor stream (the wind uses seed, the waves seed + 1)
_BLOCK = 4096


@dataclass(frozen=True)
class SensorParams:
    """Sensor models (units in each line; sources in docs/plant.md section 6)."""

    gen_counts_per_rev: int = 4096
    """HSS encoder counts per revolution [-] (1024 lines, x4 quadrature)"""
    gen_window: int = 1
    """HSS speed window [controller samples]"""
    rotor_counts_per_rev: int = 131_072
    """LSS encoder counts per revolution [-] (2^17, magnetic ring encoder)"""
    rotor_window: int = 1
    """LSS speed window [controller samples]"""
    gyro_noise_density: float = 0.007
    """gyro rate noise density [deg/s/sqrt(Hz)] (Xsens MTi-1)"""
    gyro_bias_instability: float = 10.0 / 3600.0
    """gyro bias standard deviation [deg/s] (Xsens MTi-1 in-run bias instability 10 deg/h)"""
    gyro_bias_time: float = 100.0
    """correlation time of the gyro bias [s]"""
    pitch_resolution_deg: float = 0.01
    """blade-pitch encoder resolution [deg]"""

    def __post_init__(self) -> None:
        for name in ("gen_counts_per_rev", "gen_window", "rotor_counts_per_rev", "rotor_window"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an integer >= 1, not {v!r}")
        for name in ("gyro_noise_density", "gyro_bias_instability", "pitch_resolution_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, not {v!r}")
        if not (math.isfinite(self.gyro_bias_time) and self.gyro_bias_time > 0.0):
            raise ValueError(f"gyro_bias_time must be > 0 s, not {self.gyro_bias_time!r}")


class _Encoder:
    """Incremental encoder plus a counting window: true speed [rad/s] in, sensed speed out."""

    def __init__(self, counts: int, window: int, phase: float, ts: float) -> None:
        self.scale = counts / (2.0 * math.pi)
        self.span = window * ts
        self.window = window
        self.ts = ts
        self.angle = phase
        self.last: tuple[float, float] | None = None
        self.hist: deque[int] = deque(maxlen=window + 1)

    def speed(self, t: float, omega: float) -> float:
        if self.last is None:
            # before t = 0 the shaft turned at its initial speed: the first window is full
            for j in range(self.window, 0, -1):
                self.hist.append(math.floor((self.angle - j * self.ts * omega) * self.scale))
        else:
            t0, w0 = self.last
            self.angle += 0.5 * (t - t0) * (w0 + omega)
        self.last = (t, omega)
        self.hist.append(math.floor(self.angle * self.scale))
        return (self.hist[-1] - self.hist[0]) / (self.scale * self.span)


class SensorStage:
    """Seeded sensor models for one run of one controller (see the module docstring)."""

    def __init__(self, params: SensorParams, seed: int, ts: float) -> None:
        if not (math.isfinite(ts) and ts > 0.0):
            raise ValueError(f"sensor sample time must be > 0 s, not {ts!r}")
        self.p = params
        self.ts = ts
        self.rng = np.random.default_rng([int(seed), _STREAM])
        u = self.rng.uniform(0.0, 2.0 * math.pi, size=2)
        self.gen = _Encoder(params.gen_counts_per_rev, params.gen_window, float(u[0]), ts)
        self.rotor = _Encoder(params.rotor_counts_per_rev, params.rotor_window, float(u[1]), ts)
        self.sigma_w = params.gyro_noise_density * math.sqrt(0.5 / ts)
        self.a = math.exp(-ts / params.gyro_bias_time)
        self.sigma_b = params.gyro_bias_instability
        self.c = math.sqrt(1.0 - self.a * self.a) * self.sigma_b
        self.bias = float(self.rng.normal()) * self.sigma_b
        self._noise: list[float] = []

    def _normal(self) -> float:
        if not self._noise:
            self._noise = self.rng.normal(size=_BLOCK).tolist()
            self._noise.reverse()
        return self._noise.pop()

    def measure(self, m: Measurement) -> Measurement:
        """The measurement as the turbine's sensors report it."""
        return self.measure_fields(m.t, m.rotor_speed_rpm, m.gen_speed_rpm, m.platform_pitch_deg,
                                   m.platform_pitch_rate_deg_s, m.blade_pitch_deg, m.hub_wind_m_s,
                                   m.gen_torque_nm, m.elec_power_w)

    def measure_fields(self, t: float, rotor_speed_rpm: float, gen_speed_rpm: float,
                       platform_pitch_deg: float, platform_pitch_rate_deg_s: float,
                       blade_pitch_deg: float, hub_wind_m_s: float, gen_torque_nm: float,
                       elec_power_w: float) -> Measurement:
        """:meth:`measure` of the Measurement with these fields, without making it (the runner's
        per-sample call: a frozen dataclass costs a few microseconds to build)."""
        p = self.p
        wg = gen_speed_rpm * RPM_TO_RADS
        wr = rotor_speed_rpm * RPM_TO_RADS
        sg = self.gen.speed(t, wg)
        sr = self.rotor.speed(t, wr)
        rate = platform_pitch_rate_deg_s + self.bias + self.sigma_w * self._normal()
        self.bias = self.a * self.bias + self.c * self._normal()
        q = p.pitch_resolution_deg
        blade = math.floor(blade_pitch_deg / q + 0.5) * q if q > 0.0 else blade_pitch_deg
        # dataclasses.replace's result, built directly (replace costs three times as much per sample)
        return Measurement(t, sr / RPM_TO_RADS, sg / RPM_TO_RADS, platform_pitch_deg, rate, blade,
                           hub_wind_m_s, gen_torque_nm, elec_power_w)
