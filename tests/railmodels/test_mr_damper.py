"""Spencer modified Bouc-Wen MR damper: checked loops, scaling, Jacobians, smooth |.|."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid

from railmodels import (
    MRDamperParameters,
    RailModelsError,
    bouc_wen_jacobian,
    bouc_wen_rhs,
    mr_force,
    mr_force_gradient,
    mr_parameters,
    rail_damper,
    smooth_abs,
    smooth_abs_error_bound,
    spencer_1997,
    steady_loop,
    steady_loops,
)

# rail-params.md 4.4, Spencer set, x = 0.015 sin(2 pi 2.5 t)
CHECKED = {0.0: (478.1, -622.0, 473.2, 26.77), 0.75: (839.9, -983.7, 835.9, 47.82),
           1.5: (1196.2, -1340.0, 1193.1, 68.49), 2.25: (1547.4, -1691.2, 1544.9, 88.74)}


@pytest.fixture(scope="module")
def spencer_loops():
    return steady_loops(spencer_1997(), 0.015, 2.5, list(CHECKED))


def test_spencer_loops_match_the_checked_values(spencer_loops):
    for loop in spencer_loops:
        fmax, fmin, fv, energy = CHECKED[loop.voltage]
        assert loop.force_max == pytest.approx(fmax, rel=5e-3, abs=0.06)
        assert loop.force_min == pytest.approx(fmin, rel=5e-3, abs=0.06)
        assert loop.force_at_max_velocity == pytest.approx(fv, rel=5e-3, abs=0.06)
        assert loop.energy_per_cycle == pytest.approx(energy, rel=5e-3, abs=0.006)
        # the printed digits are reproduced, far inside the 0.5 % asked for
        assert abs(loop.force_max - fmax) < 0.06 and abs(loop.energy_per_cycle - energy) < 0.006


def test_loops_have_positive_area_growing_with_voltage(spencer_loops):
    e = [lp.energy_per_cycle for lp in spencer_loops]
    f = [lp.force_max for lp in spencer_loops]
    assert e[0] > 0 and np.all(np.diff(e) > 0) and np.all(np.diff(f) > 0)
    lp = spencer_loops[-1]
    # loop area by quadrature on the samples agrees with the integrated energy
    area = trapezoid(lp.force * lp.xdot, lp.t)
    assert area == pytest.approx(lp.energy_per_cycle, rel=1e-4)


def test_rail_damper_is_the_exact_force_scaling(rng):
    sp, rl = spencer_1997(), rail_damper(10.0)
    assert mr_parameters("rail") == rl and mr_parameters("spencer") == sp
    for _ in range(20):
        s = np.array([rng.normal(0, 0.01), rng.normal(0, 0.005), rng.uniform(0, 2.25)])
        x, xd, v = rng.normal(0, 0.01), rng.normal(0, 0.2), rng.uniform(0, 2.25)
        assert np.allclose(bouc_wen_rhs(s, x, xd, v, rl), bouc_wen_rhs(s, x, xd, v, sp), rtol=1e-12)
        assert mr_force(s, x, xd, rl) == pytest.approx(10.0 * mr_force(s, x, xd, sp), rel=1e-12)
    loop = steady_loop(rl, 0.015, 2.5, 2.25)
    assert loop.force_max == pytest.approx(15_474, rel=5e-4)
    assert loop.force_min == pytest.approx(-16_912, rel=5e-4)


@pytest.mark.slow
@pytest.mark.parametrize("case", [(1.0, 0.020, 274.7, -419.4, 1262.6, -1406.6, 99.32),
                                  (2.0, 0.010, 262.3, -406.0, 1257.7, -1401.2, 49.63),
                                  (0.5, 0.050, 397.9, -544.6, 1375.6, -1521.3, 262.96)])
def test_spencer_other_excitations(case):
    f, X, f0max, f0min, fmax, fmin, energy = case
    lo, hi = steady_loops(spencer_1997(), X, f, [0.0, 2.25])
    assert (lo.force_max, lo.force_min) == pytest.approx((f0max, f0min), abs=0.06)
    assert (hi.force_max, hi.force_min) == pytest.approx((fmax, fmin), abs=0.06)
    assert hi.energy_per_cycle == pytest.approx(energy, abs=0.006)


@pytest.mark.parametrize("eps", [0.0, 1e-4])
@pytest.mark.parametrize("n", [2.0, 1.0, 1.5])
def test_jacobians_match_finite_differences(rng, eps, n):
    p = MRDamperParameters(n=n, gamma=2.0e6, beta=3.0e6) if n != 1.0 else MRDamperParameters(
        n=1.0, gamma=300.0, beta=250.0, A=1.2)
    for _ in range(10):
        s = np.array([rng.normal(0, 0.01), rng.normal(0, 0.003), rng.uniform(0.1, 2.0)])
        inp = np.array([rng.normal(0, 0.01), rng.normal(0, 0.2), rng.uniform(0, 2.25)])
        Js, Jin = bouc_wen_jacobian(s, *inp, p, eps)
        dFs, dFin = mr_force_gradient(s, inp[0], inp[1], p)
        for j in range(3):
            h = 1e-7 * max(abs(s[j]), 1e-3)
            e = np.eye(3)[j] * h
            fd = (bouc_wen_rhs(s + e, *inp, p, eps) - bouc_wen_rhs(s - e, *inp, p, eps)) / (2 * h)
            assert np.allclose(Js[:, j], fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()))
            fdF = (mr_force(s + e, inp[0], inp[1], p) - mr_force(s - e, inp[0], inp[1], p)) / (2 * h)
            assert dFs[j] == pytest.approx(fdF, rel=1e-5, abs=1e-6)
            h = 1e-7 * max(abs(inp[j]), 1e-3)
            e = np.eye(3)[j] * h
            fd = (bouc_wen_rhs(s, *(inp + e), p, eps) - bouc_wen_rhs(s, *(inp - e), p, eps)) / (2 * h)
            assert np.allclose(Jin[:, j], fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()))
        assert Jin[2, 2] == p.eta and Js[2, 2] == -p.eta  # u' = -eta (u - v)


def test_smooth_abs_error_is_bounded_and_vanishes(rng):
    r = np.linspace(-0.05, 0.05, 2001)
    for eps in (1e-3, 1e-5):
        a, da = smooth_abs(r, eps)
        err = a - np.abs(r)
        assert err.min() >= 0 and err.max() <= smooth_abs_error_bound(eps) + 1e-18
        assert np.all(np.abs(da) < 1)
        assert np.abs(a ** 2 - r ** 2).max() <= smooth_abs_error_bound(eps, 2.0, 0.05) + 1e-18
    # the smoothed right-hand side converges linearly to the exact one, within the term-wise bound
    p = spencer_1997()
    s = np.vstack([rng.normal(0, 0.01, 50), rng.normal(0, 0.003, 50), rng.uniform(0, 2, 50)])
    x, xd, v = rng.normal(0, 0.01, 50), rng.normal(0, 0.2, 50), rng.uniform(0, 2, 50)
    exact = bouc_wen_rhs(s, x, xd, v, p)
    r = np.abs(xd - exact[0])
    z = np.abs(s[1])
    for eps in (1e-4, 1e-6):
        diff = np.abs(bouc_wen_rhs(s, x, xd, v, p, eps)[1] - exact[1])
        bound = p.gamma * z * ((r + eps) * (z + eps) - r * z) + p.beta * r * ((z + eps) ** 2 - z ** 2)
        assert np.all(diff <= bound * (1 + 1e-9) + 1e-12)


def test_mr_errors():
    with pytest.raises(RailModelsError, match="MRDamperParameters.c0a must be a finite positive number"):
        MRDamperParameters(c0a=0.0)
    with pytest.raises(RailModelsError, match="S must be a finite positive number"):
        spencer_1997().scaled(-1.0)
    with pytest.raises(RailModelsError, match="amplitude must be a finite positive number"):
        steady_loop(spencer_1997(), 0.0, 2.5, 1.0)
    with pytest.raises(RailModelsError, match="params must be one of"):
        mr_parameters("lord")
    with pytest.raises(RailModelsError, match="n_cycles must be an integer >= 2"):
        steady_loop(spencer_1997(), 0.01, 2.5, 1.0, n_cycles=1)


def test_vectorized_jacobians_equal_the_pointwise_ones(rng):
    p = spencer_1997()
    S = np.vstack([rng.normal(0, 0.01, 7), rng.normal(0, 0.003, 7), rng.uniform(0, 2, 7)])
    x, xd, v = rng.normal(0, 0.01, 7), rng.normal(0, 0.2, 7), rng.uniform(0, 2, 7)
    Js, Jin = bouc_wen_jacobian(S, x, xd, v, p, 1e-5)
    dFs, dFin = mr_force_gradient(S, x, xd, p)
    assert Js.shape == Jin.shape == (3, 3, 7) and dFs.shape == (3, 7) and dFin.shape == (2, 7)
    for k in range(7):
        a, b = bouc_wen_jacobian(S[:, k], x[k], xd[k], v[k], p, 1e-5)
        c, d = mr_force_gradient(S[:, k], x[k], xd[k], p)
        assert np.allclose(a, Js[..., k]) and np.allclose(b, Jin[..., k])
        assert np.allclose(c, dFs[:, k]) and np.allclose(d, dFin[:, k])
    assert np.allclose(bouc_wen_rhs(S, x, xd, v, p)[:, 3], bouc_wen_rhs(S[:, 3], x[3], xd[3], v[3], p))


def test_voltage_filter_lags_a_step_command():
    from railmodels import simulate_mr

    p = spencer_1997()
    t = np.linspace(0.0, 0.03, 31)
    sim = simulate_mr(p, t, lambda tt: 0.0, lambda tt: 0.0, lambda tt: 2.0, s0=[0.0, 0.0, 0.0])
    assert np.allclose(sim.states[:, 2], 2.0 * (1 - np.exp(-p.eta * t)), rtol=1e-6, atol=1e-8)
    assert np.allclose(sim.force, -p.k1 * p.x0) and np.allclose(sim.energy, 0.0)  # at rest: preload only
