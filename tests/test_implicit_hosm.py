"""The discretisations of sim_python.implicit_hosm (docs/discretization.md): the coordinate
change, the monotone solve, the bare chain r = 1..4 (implicit: to the float64 floor without a
sign change of u; explicit: chatters at the sample rate), and the differentiators."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest

from sim_python.implicit_hosm import (ChainLaw, Differentiator, backward_euler_map, illinois,
                                      newton_output_map)

GAINS = {1: (1.0,), 2: (1.5, 3.0), 3: (1.5, 1.5, 5.0), 4: (1.0, 1.5, 2.0, 10.0)}


def zoh_matrices(r: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    phi = np.array([[h ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for j in range(r)]
                    for i in range(r)])
    gam = np.array([h ** (r - i) / math.factorial(r - i) for i in range(r)])
    return phi, gam


@pytest.mark.parametrize("r", [1, 2, 3, 4, 5])
def test_map_turns_the_sampled_chain_into_a_backward_euler_chain(r: int) -> None:
    h = 0.37
    t = np.array([[float(backward_euler_map(r)[i][j]) * h ** (j - i) for j in range(r)]
                  for i in range(r)])
    phi, gam = zoh_matrices(r, h)
    psi = np.array([[h ** (j - i) if j >= i else 0.0 for j in range(r)] for i in range(r)])
    assert np.allclose(t @ phi @ np.linalg.inv(t), psi, atol=1e-12)
    assert np.allclose(t @ gam, h * psi[:, -1], atol=1e-12)
    assert np.allclose(np.diag(t), 1.0) and np.allclose(np.tril(t, -1), 0.0)


def test_known_maps() -> None:
    assert backward_euler_map(2) == ((1, Fraction(1, 2)), (0, 1))
    assert backward_euler_map(3)[0] == (1, 1, Fraction(1, 3))
    # Newton's backward formula, n = 2: x1 = zeta1 + zeta2 h / 2, x2 = zeta2
    assert newton_output_map(2) == ((1, 0, 0), (0, 1, Fraction(1, 2)), (0, 0, 1))


@pytest.mark.parametrize("r", [2, 3, 4])
def test_next_switching_argument_is_increasing_in_u(r: int) -> None:
    rng = random.Random(7)
    law = ChainLaw(GAINS[r], 0.01)
    for _ in range(200):
        sigma = [rng.uniform(-2.0, 2.0) * 10.0 ** rng.uniform(-6, 0) for _ in range(r)]
        xi = law.xi(sigma)
        a = [sum(0.01 ** (j - i) * xi[j] for j in range(i, r)) for i in range(r)]
        b = [0.01 ** (r - i) for i in range(r)]
        us = np.linspace(-GAINS[r][-1], GAINS[r][-1], 101)
        g = [law.sw([a[i] + b[i] * u for i in range(r)]) for u in us]
        assert all(x <= y for x, y in zip(g, g[1:]))


def test_illinois_projects_the_root_onto_the_interval() -> None:
    def g(u: float) -> float:
        return u ** 3 + u - 0.5

    root = illinois(g, -2.0, 2.0, 30)
    assert abs(g(root)) < 1e-12
    assert illinois(g, 0.6, 2.0, 30) == 0.6  # g(lo) > 0: the lower bound
    assert illinois(g, -2.0, 0.1, 30) == 0.1  # g(hi) < 0: the upper bound
    assert illinois(lambda u: u, -1.0, 1.0, 5) == 0.0


def sign_changes(u: np.ndarray, floor: float) -> int:
    """Sign changes between successive samples with |u| > floor (np.sign: no underflow)."""
    s = np.sign(u[np.abs(u) > floor])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def simulate_chain(r: int, scheme: str, h: float = 0.01, seconds: float = 20.0,
                   s0: tuple[float, ...] = (0.5, -0.2, 0.1, 0.05)) -> tuple[np.ndarray, np.ndarray]:
    law = ChainLaw(GAINS[r], h, scheme)
    phi, gam = zoh_matrices(r, h)
    s = np.array(s0[:r])
    xs, us = [], []
    for _ in range(int(round(seconds / h))):
        u = law(list(s))
        s = phi @ s + gam * u
        xs.append(s.copy())
        us.append(u)
    return np.array(xs), np.array(us)


@pytest.mark.parametrize("r", [1, 2, 3, 4])
def test_implicit_chain_converges_without_switching(r: int) -> None:
    xs, us = simulate_chain(r, "implicit")
    tail = slice(-500, None)  # last 5 s of 20
    reach = np.argmax(np.max(np.abs(xs), axis=1) < 1e-12)
    assert 0 < reach * 0.01 < 12.0
    # r <= 2 (closed form): the float64 floor (docs/discretization.md). r >= 3: the Illinois point
    # is formed as lo + (hi - lo) t with t a ratio in [0, 1] (the op list's form, cheap in fixed
    # point), resolved to an ulp of the bracket, so the tail decays to ~1e-60 in these 20 s
    floor = 1e-200 if r <= 2 else 1e-50
    assert np.max(np.abs(xs[tail])) < floor
    assert np.max(np.abs(us[tail])) < floor * 1e10
    assert sign_changes(us[tail], 1e-9 * GAINS[r][-1]) == 0
    if r == 1:
        assert np.all(xs[tail] == 0.0)  # one step: u = -sigma / h exactly


@pytest.mark.parametrize("r", [1, 2, 3, 4])
def test_explicit_chain_chatters_at_the_sample_rate(r: int) -> None:
    xs, us = simulate_chain(r, "explicit")
    tail = us[-500:]
    assert np.all(np.abs(tail) == GAINS[r][-1])  # the relay: always +-l_r
    assert sign_changes(tail, 1e-9 * GAINS[r][-1]) / 5.0 > 20.0  # per second
    assert np.max(np.abs(xs[-500:, -1])) > 0.1 * GAINS[r][-1] * 0.01  # sigma_r band ~ l_r h


def test_implicit_chain_needs_the_coordinate_change() -> None:
    law = ChainLaw(GAINS[3], 0.01)
    law._t = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    phi, gam = zoh_matrices(3, 0.01)
    s = np.array([0.5, -0.2, 0.1])
    for _ in range(2000):
        s = phi @ s + gam * law(list(s))
    assert np.max(np.abs(s)) > 1e-9  # without T the solve on sigma itself does not settle


def test_admissible_interval_is_respected() -> None:
    law = ChainLaw(GAINS[3], 0.01)
    rng = random.Random(3)
    for _ in range(300):
        sigma = [rng.uniform(-3, 3) for _ in range(3)]
        lo = rng.uniform(-6, 4)
        hi = lo + rng.uniform(0, 4)
        u = law(sigma, lo, hi)
        if hi < -5.0 or lo > 5.0:  # disjoint from [-l_r, l_r]: the actuator's interval wins
            assert u == (hi if hi < -5.0 else lo)
        else:
            assert max(lo, -5.0) - 1e-12 <= u <= min(hi, 5.0) + 1e-12


KAPPA2 = (2.0, 2.1213203435596424, 1.1)


def run_diff(scheme: str, f, seconds: float = 20.0, h: float = 0.01,
             noise: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    d = Differentiator(2, 30.0, KAPPA2, h, scheme)
    rng = np.random.default_rng(5)
    out, ts = [], []
    for k in range(int(round(seconds / h))):
        t = k * h
        out.append(d.update(f(t) + noise * rng.uniform(-1.0, 1.0)))
        ts.append(t)
    return np.array(ts), np.array(out)


def test_implicit_differentiator_is_exact_on_a_parabola() -> None:
    t, x = run_diff("implicit", lambda t: 0.3 * t * t + 2.0 * t + 1.0)
    tail = t > 5.0
    assert np.max(np.abs(x[tail, 1] - (0.6 * t[tail] + 2.0))) < 1e-8
    assert np.max(np.abs(x[tail, 2] - 0.6)) < 1e-6
    assert np.max(np.abs(np.diff(x[tail, 2]))) < 1e-6  # no discretisation chattering


def test_explicit_differentiator_chatters_on_a_parabola() -> None:
    t, x = run_diff("explicit", lambda t: 0.3 * t * t + 2.0 * t + 1.0)
    dz2 = np.abs(np.diff(x[t > 5.0, 2]))
    step = 0.01 * 1.1 * 30.0  # h k_2
    assert np.median(dz2) == pytest.approx(step, rel=1e-9)


def test_implicit_differentiator_increments_are_bounded_in_noise() -> None:
    t, x = run_diff("implicit", lambda t: math.sin(0.7 * t), noise=1e-3)
    assert np.max(np.abs(np.diff(x[:, 2]))) <= 0.01 * 1.1 * 30.0 * (1 + 1e-12)
    d = Differentiator(2, 30.0, KAPPA2, 0.01, "implicit")
    d.update(0.0)
    d.update(0.5)  # a step: outside the dead zone, the a-posteriori error solves the inclusion
    assert abs(d.last_multiplier) == 1.0


def test_first_order_closed_form_root_matches_newton() -> None:
    d = Differentiator(1, 5.0, (1.5, 1.1), 0.01, "implicit")
    for rhs in (1e-12, 3e-7, 0.01, 2.0, 50.0):
        x = d._root(rhs)
        assert x * x + d._q[0] * x == pytest.approx(rhs, rel=1e-12)


@pytest.mark.parametrize("r, expected", [(2, (1.0, 1.5)), (3, (1.0, 2.0, 11.0 / 6.0))])
def test_small_signal_limit_is_a_fixed_linear_feedback(r: int, expected: tuple[float, ...]) -> None:
    """docs/discretization.md section 5: at sigma -> 0 the implicit law with step H is
    u = -sum_i K_i sigma_i / H^(r-i+1), K independent of the gains."""
    for gains in (GAINS[r], tuple(2.0 * g for g in GAINS[r])):
        for horizon in (1.0, 1.3):
            law = ChainLaw(gains, horizon, "implicit", 60)
            for i in range(r):
                s = [0.0] * r
                s[i] = 1e-9
                k = -law(s) / 1e-9 * horizon ** (r - i)
                assert k == pytest.approx(expected[i], rel=2e-3)
