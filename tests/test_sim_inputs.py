"""Wind and wave inputs: seeded, variance and spectrum against their targets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_python.waves import JonswapParams, jonswap_psd, jonswap_record, load_transfer
from sim_python.wind import KaimalParams, kaimal_psd, kaimal_series


def _band_mean_psd(x: np.ndarray, dt: float, lo: float, hi: float) -> float:
    f = np.fft.rfftfreq(x.size, dt)
    p = 2.0 * np.abs(np.fft.rfft(x - x.mean())) ** 2 * dt / x.size
    m = (f >= lo) & (f < hi)
    return float(p[m].mean())


def test_kaimal_variance_and_spectrum() -> None:
    p = KaimalParams(scale_to_ti=False)
    dt, dur = 0.05, 600.0
    u = kaimal_series(p, dur, dt, seed=3)[:-1]
    f = np.arange(1, int(p.f_max * dur) + 1) / dur
    band_var = float(np.sum(kaimal_psd(f, p)) / dur)
    assert np.var(u) == pytest.approx(band_var, rel=1e-6)
    assert u.mean() == pytest.approx(18.0, abs=1e-9)
    # Band-averaged spectrum follows Kaimal (incl. the -5/3 tail).
    for lo, hi in ((0.01, 0.03), (0.1, 0.3), (1.0, 3.0)):
        fm = np.arange(math.ceil(lo * dur), math.ceil(hi * dur)) / dur
        target = float(np.mean(kaimal_psd(fm, p)))
        assert _band_mean_psd(u, dt, lo, hi) == pytest.approx(target, rel=0.02)
    scaled = kaimal_series(KaimalParams(), dur, dt, seed=3)
    scaled = scaled[:-1]
    assert np.std(scaled) / np.mean(scaled) == pytest.approx(0.15, rel=1e-6)
    assert p.length_scale == pytest.approx(340.2)


def test_inputs_seeded_and_repeatable() -> None:
    a = kaimal_series(KaimalParams(), 100.0, 0.05, seed=7)
    b = kaimal_series(KaimalParams(), 100.0, 0.05, seed=7)
    c = kaimal_series(KaimalParams(), 100.0, 0.05, seed=8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    w1 = jonswap_record(JonswapParams(), 100.0, 0.05, seed=2)
    w2 = jonswap_record(JonswapParams(), 100.0, 0.05, seed=2)
    assert np.array_equal(w1.eta, w2.eta) and np.array_equal(w1.my, w2.my)


def test_jonswap_hs_peak_and_gamma() -> None:
    p = JonswapParams()
    assert p.gamma_value == 1.0  # Tp/sqrt(Hs) = 5.27 > 5 (section 6)
    assert JonswapParams(hs=5.18, tp=9.0).gamma_value > 1.0
    rec = jonswap_record(p, 1800.0, 0.1, seed=5, loads=False)
    eta = rec.eta[:-1]
    assert 4.0 * np.std(eta) == pytest.approx(5.18, rel=0.02)
    f = np.fft.rfftfreq(eta.size, 0.1)
    per = np.abs(np.fft.rfft(eta)) ** 2
    smooth = np.convolve(per, np.ones(15) / 15, mode="same")
    fpk = f[np.argmax(smooth)]
    assert 1.0 / fpk == pytest.approx(12.0, rel=0.1)
    # The analytic spectrum integrates to Hs^2/16 (PM normalisation).
    ff = np.linspace(1e-3, 2.0, 20000)
    sp = jonswap_psd(ff, p)
    m0 = float(np.sum(0.5 * (sp[1:] + sp[:-1]) * np.diff(ff)))  # trapezoid, numpy 1.x and 2.x
    assert 4.0 * math.sqrt(m0) == pytest.approx(5.18, rel=0.01)


def test_wave_loads_long_wave_limits() -> None:
    # Very long waves: surge force -> 0 (acceleration ~ omega^2), heave force -> rho g A_wp
    # per metre (hydrostatic heave stiffness ~ 3.8e6 N/m, section 6).
    x = load_transfer(np.array([0.02, 0.52]))
    assert abs(x[0, 0]) < 0.05 * abs(x[0, 1])
    assert abs(x[1, 0]) == pytest.approx(3.82e6, rel=0.03)
