"""Track spectra, band variances, realizations and disturbance vectors."""

from __future__ import annotations

import numpy as np
import pytest

from railmodels import (
    PeriodicTrack,
    RailModelsError,
    UnknownNameError,
    bogie_7dof,
    car_17dof,
    disturbance,
    random_track,
    track_spectrum,
)

BAND = (2 * np.pi * 0.024, 2 * np.pi * 0.333)


def test_ore_high_matches_the_gensys_table():
    s = track_spectrum("ORE-high")
    f = np.array([0.02, 0.1, 0.2, 100.0])
    lat = np.array([2.3194e-4, 6.1608e-6, 7.3333e-7, 1.6790e-17])
    ver = np.array([4.0897e-4, 1.0863e-5, 1.2931e-6, 2.9605e-17])
    assert np.allclose(s.psd_per_cycle("alignment", f), lat, rtol=5e-5)
    assert np.allclose(s.psd_per_cycle("vertical", f), ver, rtol=5e-5)
    assert s.psd("alignment", 0.02) * 2 * np.pi == pytest.approx(4.6657e-3, rel=5e-5)
    assert track_spectrum("erri-high") is s


def test_fra_band_rms_matches_the_checked_values():
    s5, s6 = track_spectrum("fra-5"), track_spectrum("fra-6")
    assert np.sqrt(s5.band_variance("alignment", *BAND)) * 1e3 == pytest.approx(3.06242, abs=5e-6)
    assert np.sqrt(s5.band_variance("vertical", *BAND)) * 1e3 == pytest.approx(5.07784, abs=5e-6)
    assert np.sqrt(s6.band_variance("alignment", *BAND)) * 1e3 == pytest.approx(2.04262, abs=5e-6)
    assert np.sqrt(s6.band_variance("vertical", *BAND)) * 1e3 == pytest.approx(2.04262, abs=5e-6)


@pytest.mark.parametrize("name", ["ore-low", "ore-high", "fra-1", "fra-4", "fra-6"])
def test_closed_form_and_quadrature_band_variances_agree(name):
    from scipy.integrate import quad

    s = track_spectrum(name)
    for comp in ("alignment", "vertical", "crosslevel"):
        q, _ = quad(lambda O, c=comp: float(s.psd(c, O)), *BAND, epsrel=1e-12, limit=200)
        assert s.band_variance(comp, *BAND) == pytest.approx(q, rel=1e-9)


@pytest.mark.parametrize("name", ["ore-high", "fra-5"])
def test_realization_variance_equals_band_variance(name):
    s = track_spectrum(name)
    tr = random_track(name, *BAND, n_waves=200, rng=3)
    for comp in ("alignment", "crosslevel"):
        assert tr.variance(comp) == pytest.approx(s.band_variance(comp, *BAND), rel=1e-9)
    # spatial variance over one common period of the bin frequencies (statistical, phases random)
    L = 2 * np.pi / ((BAND[1] - BAND[0]) / 200)
    x = np.linspace(0.0, L, 20001)[:-1]
    y, th, dy, dth = tr.evaluate(x)
    assert np.var(y) == pytest.approx(tr.variance("alignment"), rel=0.01)
    assert np.var(th) == pytest.approx(tr.variance("crosslevel"), rel=0.01)


def test_realization_periodogram_follows_the_spectrum():
    # bins aligned with the FFT grid (no leakage): the periodogram over any run of bins is the
    # analytic band variance of those bins
    s = track_spectrum("ore-high")
    dO = 0.018
    tr = random_track(s, 10 * dO, 110 * dO, n_waves=100, rng=11)
    L = 4 * 2 * np.pi / dO
    x = np.linspace(0.0, L, 14000, endpoint=False)
    dx = x[1]
    y = tr.evaluate(x)[0]
    Y = np.fft.rfft(y)
    O = 2 * np.pi * np.fft.rfftfreq(x.size, dx)
    S_est = 2 * np.abs(Y) ** 2 * dx / x.size / (2 * np.pi)  # one-sided per rad/m
    for lo, hi in ((15, 30), (40, 60), (80, 110)):
        band = (O >= lo * dO) & (O < hi * dO)
        est = np.sum(S_est[band]) * (O[1] - O[0])
        assert est == pytest.approx(s.band_variance("alignment", lo * dO, hi * dO), rel=1e-6)


def test_realizations_are_reproducible_and_seeded():
    a = random_track("fra-5", rng=7).evaluate(np.linspace(0, 50, 11))
    b = random_track("fra-5", rng=np.random.default_rng(7)).evaluate(np.linspace(0, 50, 11))
    c = random_track("fra-5", rng=8).evaluate(np.linspace(0, 50, 11))
    assert np.array_equal(a[0], b[0]) and not np.allclose(a[0], c[0])


def test_periodic_track_is_the_thesis_series():
    tr = PeriodicTrack(alignment_amplitude=2e-3, crosslevel_amplitudes=(1e-3, 2e-4), wavelength=20.0,
                       n_harmonics=400, a=0.75)
    x = np.linspace(0, 40, 2001)
    y, th, dy, dth = tr.evaluate(x)
    Om = 2 * np.pi / 20.0
    # eq. 3.13 is the Fourier series of the cusp A (|cos(Omega x/2)| - 2/pi)
    assert np.allclose(y, 2e-3 * (np.abs(np.cos(Om * x / 2)) - 2 / np.pi), atol=2e-3 * 1e-3)
    assert np.allclose(th, (1e-3 * np.cos(Om * x) + 2e-4 * np.cos(3 * Om * x)) / 0.75)
    assert np.allclose(dth, -(1e-3 * Om * np.sin(Om * x) + 2e-4 * 3 * Om * np.sin(3 * Om * x)) / 0.75)


@pytest.mark.parametrize("track", [PeriodicTrack(), random_track("ore-low", n_waves=50)])
def test_disturbance_vectors_are_delayed_copies_with_exact_rates(track):
    m = car_17dof(speed=80.0)
    t = np.linspace(0, 2, 4001)
    w, wd = m.disturbance(track, t)
    assert w.shape == wd.shape == (t.size, m.n_w)
    for k, tau in enumerate(m.wheelset_delays):
        y_lead = disturbance(track, t - tau, m.speed, [0.0])[0][:, 0]
        assert np.allclose(w[:, k], y_lead)
    # w' is the time derivative of w
    h = 1e-6
    fd = (m.disturbance(track, t + h)[0] - m.disturbance(track, t - h)[0]) / (2 * h)
    assert np.allclose(wd, fd, rtol=1e-5, atol=1e-6 * np.abs(wd).max())
    assert m.disturbance_names[:2] == ("y_a1", "y_a2") and m.disturbance_names[4] == "theta_cl1"
    assert bogie_7dof().n_w == 4


def test_track_errors():
    with pytest.raises(UnknownNameError, match="spectrum name must be one of"):
        track_spectrum("class-9")
    with pytest.raises(RailModelsError, match="wavelength must be a finite positive number"):
        PeriodicTrack(wavelength=0.0)
    with pytest.raises(RailModelsError, match="omega_max must be > omega_min"):
        random_track("fra-5", 1.0, 0.5)
    with pytest.raises(RailModelsError, match="t must be a 1-D array"):
        disturbance(PeriodicTrack(), np.zeros((2, 2)), 10.0, [0.0])


def test_vectorized_evaluation_equals_a_pointwise_reference():
    tr = random_track("fra-4", n_waves=300, rng=5)  # > one block of 256 waves
    x = np.linspace(-20.0, 80.0, 37)
    y, th, dy, dth = tr.evaluate(x.reshape(37, 1))
    for i, xi in enumerate(x):
        ref = np.sum(tr.amp_alignment * np.cos(tr.omegas * xi + tr.phase_alignment))
        dref = -np.sum(tr.amp_crosslevel * tr.omegas * np.sin(tr.omegas * xi + tr.phase_crosslevel))
        assert y[i, 0] == pytest.approx(ref, rel=1e-12, abs=1e-15)
        assert dth[i, 0] == pytest.approx(dref, rel=1e-12, abs=1e-15)
