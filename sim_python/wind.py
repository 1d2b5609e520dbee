"""Hub-height wind inputs: Kaimal turbulence after IEC 61400-1, and constant/step/ramp winds.

Kaimal (IEC 61400-1 Ed. 3, annex C, longitudinal component):
    S_u(f) = 4 sigma^2 (L_u / V) / (1 + 6 f L_u / V)^(5/3),
    L_u = 8.1 Lambda_1, Lambda_1 = 0.7 z for z <= 60 m, else 42 m (so L_u = 340.2 m at 90 m),
    sigma = TI * V (fowt_model.md section 11: 18 m/s, 15 % -> 2.7 m/s).

Synthesis: one periodic record by inverse real FFT with deterministic amplitudes
sqrt(2 S(f_k) df) and seeded uniform random phases (numpy.random.default_rng(seed)); the
record length is the scenario duration, so frequencies below 1/duration are absent. With
``scale_to_ti`` (default, like TurbSim's IEC scaling) the record is rescaled to the target
standard deviation; without it the variance is the band-limited integral of S_u.

It is a single-point (hub-centre) wind: no rotor-averaging, no shear, no spatial coherence.
That overstates the rotor-effective high-frequency content somewhat (fowt_model.md section 11
quotes 2.7 m/s "before rotor averaging").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KaimalParams:
    """Kaimal turbulent wind at hub height (IEC 61400-1)."""

    mean: float = 18.0
    """mean wind speed at hub height [m/s]"""
    ti: float = 0.15
    """turbulence intensity sigma/mean [-]"""
    hub_height: float = 90.0
    """height of the point [m] (sets the integral length scale)"""
    scale_to_ti: bool = True
    """rescale the synthesised record to exactly sigma = ti * mean"""
    f_max: float = 5.0
    """highest synthesised frequency [Hz]"""

    @property
    def sigma(self) -> float:
        """target standard deviation [m/s]"""
        return self.ti * self.mean

    @property
    def length_scale(self) -> float:
        """IEC integral length scale L_u = 8.1 Lambda_1 [m]"""
        lam1 = 0.7 * self.hub_height if self.hub_height <= 60.0 else 42.0
        return 8.1 * lam1


def kaimal_psd(f: np.ndarray, p: KaimalParams) -> np.ndarray:
    """One-sided Kaimal spectrum S_u(f) [(m/s)^2/Hz]."""
    lv = p.length_scale / p.mean
    return 4.0 * p.sigma ** 2 * lv / (1.0 + 6.0 * f * lv) ** (5.0 / 3.0)


def kaimal_series(p: KaimalParams, duration: float, dt: float, seed: int) -> np.ndarray:
    """Seeded wind record u(t) [m/s] at t = k dt, k = 0..round(duration/dt) (inclusive).

    The record is periodic in ``duration``; the last sample equals the first.
    """
    n = int(round(duration / dt))
    if n < 4:
        raise ValueError("wind record too short")
    df = 1.0 / (n * dt)
    f = np.arange(n // 2 + 1) * df
    amp = np.zeros_like(f)
    band = (f > 0.0) & (f <= p.f_max)
    amp[band] = np.sqrt(2.0 * kaimal_psd(f[band], p) * df)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=f.size)
    spec = amp * np.exp(1j * phase) * (n / 2.0)
    fluct = np.fft.irfft(spec, n=n)
    if p.scale_to_ti:
        s = float(np.std(fluct))
        if s > 0.0:
            fluct *= p.sigma / s
    u = p.mean + fluct
    return np.append(u, u[0])


def constant_series(value: float, duration: float, dt: float) -> np.ndarray:
    """Constant wind [m/s]."""
    n = int(round(duration / dt))
    return np.full(n + 1, float(value))


def step_series(before: float, after: float, t_step: float, duration: float,
                dt: float) -> np.ndarray:
    """Step from ``before`` to ``after`` [m/s] at ``t_step`` [s]."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    return np.where(t < t_step, float(before), float(after))


def ramp_series(start: float, end: float, t0: float, t1: float, duration: float,
                dt: float) -> np.ndarray:
    """Linear ramp from ``start`` (until t0) to ``end`` (from t1) [m/s]."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    return np.interp(t, [t0, t1], [float(start), float(end)])
