"""Irregular long-crested waves (JONSWAP) and a simplified first-order wave-load model.

Sea state (fowt_model.md sections 6 and 11): JONSWAP after IEC 61400-3 / HydroDyn ``DEFAULT``,
    S(f) = 0.3125 Hs^2 Tp (f/fp)^-5 exp(-1.25 (f/fp)^-4) (1 - 0.287 ln gamma)
           gamma^exp(-0.5 ((f/fp - 1)/s)^2),  s = 0.07 (f <= fp), 0.09 (f > fp),
with the IEC peak-shape rule gamma = 5 (Tp/sqrt(Hs) <= 3.6), exp(5.75 - 1.15 Tp/sqrt(Hs))
(3.6 < . < 5), 1 (>= 5). For Hs 5.18 m, Tp 12 s, Tp/sqrt(Hs) = 5.27, so gamma = 1
(Pierson-Moskowitz), as the data sheet states (section 6, tag C).

Synthesis: periodic record by inverse real FFT, deterministic amplitudes a_k = sqrt(2 S df),
seeded uniform phases, waves travelling along +x (aligned with the wind, downwind).

Load model (what it includes):
- Linear Airy kinematics for water depth 200 m at the *mean* platform position (no body-motion
  correction, no Wheeler stretching: integrals stop at SWL z = 0).
- Morison inertia on the vertical columns (section 5 geometry): main column D 6.5 m, z -20..0;
  three offset columns D 12 m, z -14..0; three base columns D 24 m, z -20..-14. Surge force
  per length rho Cm (pi D^2/4) du/dt with Cm = 1 + Ca = 2 (G. I. Taylor long-wave limit);
  pitch moment from the same strips (M_y = z F_x - x F_z about the SWL origin).
- Heave: Froude-Krylov dynamic pressure on the horizontal faces (bottoms at z = -20, the
  annular tops of the base columns at z = -14) plus the heave-plate added-mass inertia
  A33 dw/dt (A33 split over the three plates, fluid acceleration at z = -17 m).
- Pontoons and braces (D 1.6 m) are left out.
What it leaves out and where it stops being valid: no diffraction (Morison needs D/lambda < 0.2,
i.e. wave periods above ~8.8 s for the 24 m heave plates and ~6.2 s for the 12 m columns, so the
high-frequency tail of the spectrum is overestimated), no frequency-dependent radiation (a
constant linear damping in the plant stands in for it), no second-order slow drift or mean drift
(which matters for surge), no viscous drag from the fluid velocity (the plant's quadratic drag
acts on the body velocity only), small wave steepness, long-crested head seas only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G = 9.80665
RHO_W = 1025.0
DEPTH = 200.0


@dataclass(frozen=True)
class JonswapParams:
    """JONSWAP sea state."""

    hs: float = 5.18
    """significant wave height [m]"""
    tp: float = 12.0
    """peak period [s]"""
    gamma: float | None = None
    """peak-shape factor [-]; None = IEC 61400-3 rule (1.0 for the paper sea state)"""
    f_max: float = 0.5
    """highest synthesised frequency [Hz]"""

    @property
    def gamma_value(self) -> float:
        """peak-shape factor actually used [-]"""
        if self.gamma is not None:
            return self.gamma
        r = self.tp / math.sqrt(self.hs)
        if r <= 3.6:
            return 5.0
        if r < 5.0:
            return math.exp(5.75 - 1.15 * r)
        return 1.0


def jonswap_psd(f: np.ndarray, p: JonswapParams) -> np.ndarray:
    """One-sided JONSWAP elevation spectrum S(f) [m^2/Hz] (IEC 61400-3 form)."""
    f = np.asarray(f, dtype=float)
    fp = 1.0 / p.tp
    g = p.gamma_value
    out = np.zeros_like(f)
    pos = f > 0.0
    x = f[pos] / fp
    s = np.where(f[pos] <= fp, 0.07, 0.09)
    out[pos] = (0.3125 * p.hs ** 2 * p.tp * x ** -5.0 * np.exp(-1.25 * x ** -4.0)
                * (1.0 - 0.287 * math.log(g)) * g ** np.exp(-0.5 * ((x - 1.0) / s) ** 2))
    return out


def wavenumber(omega: np.ndarray, depth: float = DEPTH) -> np.ndarray:
    """Solve the linear dispersion relation omega^2 = g k tanh(k d) (Newton)."""
    omega = np.asarray(omega, dtype=float)
    k = np.maximum(omega ** 2 / G, 1e-12)
    for _ in range(50):
        th = np.tanh(k * depth)
        fk = G * k * th - omega ** 2
        dfk = G * th + G * k * depth * (1.0 - th ** 2)
        k = np.maximum(k - fk / dfk, 1e-12)
    return k


@dataclass(frozen=True)
class Column:
    """Vertical cylinder segment: centre (x, y) [m], diameter [m], z range [m] (z up, SWL 0)."""

    x: float
    y: float
    diameter: float
    z_bottom: float
    z_top: float
    bottom_face: bool = True
    """the bottom is wetted (False: the column stands on another one)"""


# OC4-DeepCwind geometry, fowt_model.md section 5 (RT HydroDyn, V). Submerged parts only.
_OFFSETS = ((14.434, 25.0), (14.434, -25.0), (-28.868, 0.0))
COLUMNS: tuple[Column, ...] = (
    (Column(0.0, 0.0, 6.5, -20.0, 0.0),)
    + tuple(Column(x, y, 12.0, -14.0, 0.0, bottom_face=False) for x, y in _OFFSETS)
    + tuple(Column(x, y, 24.0, -20.0, -14.0) for x, y in _OFFSETS)
)
HEAVE_PLATE_A33 = 1.4987e7  # kg, zero-frequency A33 (section 6), split over the 3 plates


def _depth_factors(k: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """cosh(k(z+d))/sinh(kd), sinh(k(z+d))/sinh(kd), cosh(k(z+d))/cosh(kd), overflow-safe."""
    kz = k[:, None] * z[None, :]
    kd = (k * DEPTH)[:, None]
    e2 = np.exp(-2.0 * kd)
    e_low = np.exp(-k[:, None] * (z[None, :] + 2.0 * DEPTH))
    ekz = np.exp(kz)
    zu = (ekz + e_low) / (1.0 - e2)
    zw = (ekz - e_low) / (1.0 - e2)
    zp = (ekz + e_low) / (1.0 + e2)
    return zu, zw, zp


def load_transfer(omega: np.ndarray, cm: float = 2.0) -> np.ndarray:
    """Complex load per unit wave amplitude, shape (3, n): surge [N/m], heave [N/m], pitch [N].

    For elevation eta = Re(a exp(i(omega t - k x))) the load is Re(X a exp(i omega t)).
    """
    omega = np.asarray(omega, dtype=float)
    k = wavenumber(omega)
    gx, gw = np.polynomial.legendre.leggauss(12)
    out = np.zeros((3, omega.size), dtype=complex)
    for c in COLUMNS:
        zc = 0.5 * (c.z_top + c.z_bottom) + 0.5 * (c.z_top - c.z_bottom) * gx
        wq = 0.5 * (c.z_top - c.z_bottom) * gw
        zu, _, _ = _depth_factors(k, zc)
        ph = np.exp(-1j * k * c.x)
        area = math.pi * c.diameter ** 2 / 4.0
        # du/dt amplitude = i omega^2 Zu: Morison inertia strips.
        fx_strip = RHO_W * cm * area * 1j * omega[:, None] ** 2 * zu * ph[:, None]
        out[0] += fx_strip @ wq
        out[2] += (fx_strip * zc[None, :]) @ wq
    # Heave: Froude-Krylov on the horizontal faces + heave-plate added-mass inertia.
    for c in COLUMNS:
        if not c.bottom_face:
            continue
        ph = np.exp(-1j * k * c.x)
        area = math.pi * c.diameter ** 2 / 4.0
        _, _, zp_b = _depth_factors(k, np.array([c.z_bottom]))
        fz = RHO_W * G * zp_b[:, 0] * area * ph  # upward on the bottom face
        if c.diameter == 24.0:
            _, _, zp_t = _depth_factors(k, np.array([c.z_top]))
            fz = fz - RHO_W * G * zp_t[:, 0] * (area - math.pi * 12.0 ** 2 / 4.0) * ph
            _, zw, _ = _depth_factors(k, np.array([0.5 * (c.z_top + c.z_bottom)]))
            fz = fz + (HEAVE_PLATE_A33 / 3.0) * omega ** 2 * zw[:, 0] * ph
        out[1] += fz
        out[2] += -c.x * fz
    return out


@dataclass(frozen=True)
class WaveRecord:
    """Wave elevation at the origin [m] and loads [N, N, N m] sampled at t = k dt."""

    dt: float
    eta: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    my: np.ndarray


def jonswap_record(p: JonswapParams, duration: float, dt: float, seed: int,
                   loads: bool = True) -> WaveRecord:
    """Seeded irregular waves over ``duration`` (periodic record, n+1 samples incl. the end)."""
    n = int(round(duration / dt))
    if n < 4:
        raise ValueError("wave record too short")
    df = 1.0 / (n * dt)
    f = np.arange(n // 2 + 1) * df
    band = (f > 0.0) & (f <= p.f_max)
    amp = np.zeros_like(f)
    amp[band] = np.sqrt(2.0 * jonswap_psd(f[band], p) * df)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=f.size)
    c = amp * np.exp(1j * phase) * (n / 2.0)

    def synth(x: np.ndarray) -> np.ndarray:
        y = np.fft.irfft(x, n=n)
        return np.append(y, y[0])

    eta = synth(c)
    if loads and band.any():
        xf = np.zeros((3, f.size), dtype=complex)
        xf[:, band] = load_transfer(2.0 * math.pi * f[band])
        fx, fz, my = (synth(xf[i] * c) for i in range(3))
    else:
        fx = fz = my = np.zeros_like(eta)
    return WaveRecord(dt=dt, eta=eta, fx=fx, fz=fz, my=my)


def calm_record(duration: float, dt: float) -> WaveRecord:
    """Still water: zero elevation and loads."""
    z = np.zeros(int(round(duration / dt)) + 1)
    return WaveRecord(dt=dt, eta=z, fx=z, fz=z, my=z)
