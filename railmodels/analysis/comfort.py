r"""Ride comfort of sampled lateral car-body accelerations: Sperling's ride index and the W_d-weighted RMS.

Both measures are evaluated in the frequency domain on the discrete Fourier transform of the record, which is
taken as one period of a periodic signal (exact for a periodic steady state; for other records the
rectangular window leaks power between neighbouring frequencies, but keeps the total by Parseval). With the
record ``a_0 .. a_{N-1}`` at step ``h`` and ``X_k = sum_n a_n exp(-2 pi i k n / N)``, the one-sided amplitude
of the harmonic at ``f_k = k / (N h)`` is ``A_k = 2 |X_k| / N`` (``sqrt 2 |X_k| / N`` for the mean and the
Nyquist bin, so that ``A_k^2 / 2`` is always the bin's mean square).

**Sperling's ride index** (Sperling & Betzhold 1956, Glasers Annalen 80; the continuous weighting as given by
Garg & Dukkipati 1984, *Dynamics of Railway Vehicle Systems*, and used by the ride-comfort literature; [R]:
recalled, checked against the tabulated correction factors below). For a harmonic of amplitude ``A``
[cm/s^2] at ``f`` [Hz], ``W_z = (A B(f))^{0.3}``, with the vertical weighting

.. math::  B_z(f) = 0.588\sqrt{\frac{1.911 f^2 + (0.25 f^2)^2}
                                     {(1 - 0.277 f^2)^2 + (1.563 f - 0.0368 f^3)^2}}

and the lateral weighting ``B_y = 1.25 B_z``. It is the continuous form of Sperling's
``W_z = 0.896 (A^3 F(f) / f)^{1/10}`` with the lateral correction factor ``F = 0.8 f^2`` (0.5-5.4 Hz),
``650 / f^2`` (5.4-26 Hz), ``1`` (above 26 Hz), i.e. ``B^3 = 0.896^{10} F / f``: ``B_y`` stays within 7 % of
it over 1-4 Hz and within 18 % at the band edges 0.5 and 26 Hz (tested), so ``W_z`` within 2 % and 5 %.
A spectrum is combined in the energy form

.. math::  W_z = \Big[\sum_{f_k \in band} \big(A_k B_y(f_k)\big)^2\Big]^{0.15}
               = \Big[2 \int_{band} B_y^2(f) G_a(f)\,df\Big]^{0.15}

(``G_a`` the one-sided PSD in (cm/s^2)^2/Hz), which reduces to ``(A B)^{0.3}`` for one sinusoid and does not
depend on the frequency resolution; the band is Sperling's 0.5-30 Hz. The tenth-power sum
``(sum W_{z,k}^{10})^{1/10}`` of the original method agrees for one harmonic but depends on the resolution for
broad-band signals, so it is not used.

**W_d-weighted RMS** (ISO 2631-1:1997 Annex A, weighting W_d for horizontal accelerations; EN 12299:2009 uses
the same W_d for the lateral floor accelerations). The weighting is the product of the band-limiting
high- and low-pass Butterworth filters and the acceleration-velocity transition:

.. math::
   H_d(s) = \frac{s^2}{s^2 + \omega_1 s / Q_1 + \omega_1^2}\;
            \frac{\omega_2^2}{s^2 + \omega_2 s / Q_1 + \omega_2^2}\;
            \frac{1 + s/\omega_3}{1 + s/(Q_4\omega_4) + s^2/\omega_4^2},

``f_1 = 0.4 Hz``, ``f_2 = 100 Hz``, ``Q_1 = 1/sqrt 2``, ``f_3 = f_4 = 2 Hz``, ``Q_4 = 0.63`` (``omega = 2 pi f``;
no upward step, gain 1). It is applied exactly in the frequency domain, ``a_w = IDFT(H_d(2 pi i f_k) X_k)``, with
``H_d(-f) = conj(H_d(f))``; unlike a bilinear (Tustin) recursion this has no frequency warping and no
start-up transient. The RMS follows by Parseval, ``a_w,rms^2 = sum_k |H_d(f_k)|^2 A_k^2 / 2`` (the mean is
removed by ``H_d(0) = 0``).

**W_d as a state-space filter** (:func:`wd_state_space`, for objectives that weight accelerations inside an
optimal control problem): ``H_d`` is the series of its three second-order sections, each realized with the
states ``z_1 = omega^2 x, z_2 = omega x'`` of ``x'' + (omega / Q) x' + omega^2 x = v`` so that every state has
a static gain of order one,

.. math::  z' = \omega \begin{bmatrix} 0 & 1 \\ -1 & -1/Q \end{bmatrix} z + \begin{bmatrix} 0 \\ \omega
           \end{bmatrix} v,

with the outputs ``v - z_1 - z_2 / Q_1`` (high pass, ``omega_1``), ``z_1`` (low pass, ``omega_2``) and
``z_1 + (omega_4 / omega_3) z_2`` (transition, ``omega_4``, ``Q_4``): six states, strictly proper (relative
degree 3, no feed-through), ``C_f (s I - A_f)^{-1} B_f = H_d(s)`` exactly (tested against
:func:`wd_weighting`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import RailModelsError

__all__ = ["sperling_weighting", "sperling_lateral", "wd_weighting", "wd_state_space", "weighted_lateral",
           "weighted_rms_lateral", "SPERLING_BAND", "WD_PARAMETERS"]

Array = NDArray[np.float64]

SPERLING_BAND = (0.5, 30.0)
"""Frequency band of Sperling's ride index [Hz]."""

WD_PARAMETERS = {"f1": 0.4, "f2": 100.0, "Q1": 1 / math.sqrt(2), "f3": 2.0, "f4": 2.0, "Q4": 0.63}
"""Parameters of the ISO 2631-1 weighting W_d (band limits f1, f2 [Hz] with Q1, transition f3, f4 [Hz], Q4)."""


def sperling_weighting(f: ArrayLike, direction: str = "lateral") -> Array:
    """Sperling's continuous frequency weighting ``B(f)`` (module docstring).

    Parameters
    ----------
    f : frequencies [Hz] (any shape, >= 0)
    direction : ``"lateral"`` (``B_y = 1.25 B_z``) or ``"vertical"`` (``B_z``)

    Returns
    -------
    B : the weighting at ``f`` [-] (same shape)
    """
    if direction not in ("lateral", "vertical"):
        raise RailModelsError(f"direction must be 'lateral' or 'vertical'; got {direction!r}")
    f = np.asarray(f, dtype=float)
    f2 = f * f
    num = 1.911 * f2 + (0.25 * f2) ** 2
    den = (1 - 0.277 * f2) ** 2 + (1.563 * f - 0.0368 * f2 * f) ** 2
    b = 0.588 * np.sqrt(num / den)
    return 1.25 * b if direction == "lateral" else b


def wd_weighting(f: ArrayLike) -> NDArray[np.complex128]:
    """Complex frequency response ``H_d(2 pi i f)`` of the ISO 2631-1 weighting W_d (band limiting included).

    Parameters
    ----------
    f : frequencies [Hz] (any shape; negative frequencies give the conjugate)

    Returns
    -------
    H : the response [-] (same shape); ``|H|`` is the weighting factor of ISO 2631-1 Table 3
    """
    p = WD_PARAMETERS
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w1, w2, w3, w4 = (2 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4"))
    high = s ** 2 / (s ** 2 + w1 * s / p["Q1"] + w1 ** 2)
    low = w2 ** 2 / (s ** 2 + w2 * s / p["Q1"] + w2 ** 2)
    transition = (1 + s / w3) / (1 + s / (p["Q4"] * w4) + (s / w4) ** 2)
    return high * low * transition


def wd_state_space() -> tuple[Array, Array, Array]:
    """A state-space realization ``(A_f, B_f, C_f)`` of the W_d weighting (module docstring).

    Returns
    -------
    A_f : (6, 6) state matrix [1/s]
    B_f : (6, 1) input matrix [1/s]; the input is the acceleration [m/s^2] (or any signal)
    C_f : (1, 6) output matrix [-]; the output ``C_f z`` is the W_d-weighted signal, in the input's unit.
        There is no feed-through: the filter is strictly proper.
    """
    p = WD_PARAMETERS
    w1, w2, w3, w4 = (2 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4"))

    def section(omega: float, q: float) -> tuple[Array, Array]:
        return omega * np.array([[0.0, 1.0], [-1.0, -1.0 / q]]), np.array([[0.0], [omega]])

    (A1, b1), (A2, b2), (A3, b3) = section(w1, p["Q1"]), section(w2, p["Q1"]), section(w4, p["Q4"])
    c1 = np.array([[-1.0, -1.0 / p["Q1"]]])      # high pass: v - z1 - z2/Q1 (feed-through 1)
    c2 = np.array([[1.0, 0.0]])                  # low pass: z1
    c3 = np.array([[1.0, w4 / w3]])              # transition: z1 + (w4/w3) z2
    A = np.zeros((6, 6))
    A[0:2, 0:2] = A1
    A[2:4, 0:2], A[2:4, 2:4] = b2 @ c1, A2       # the low pass is driven by the high pass's output ...
    A[4:6, 2:4], A[4:6, 4:6] = b3 @ c2, A3       # ... and the transition by the low pass's
    B = np.zeros((6, 1))
    B[0:2], B[2:4] = b1, b2                      # the high pass's feed-through drives the low pass directly
    C = np.zeros((1, 6))
    C[:, 4:6] = c3
    return A, B, C


def _record(t: ArrayLike, a: ArrayLike, periodic: bool) -> tuple[Array, float]:
    """Validate a uniformly sampled record; returns ``(a (N, k), h)`` (the repeated end sample dropped when
    ``periodic``)."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    if t.ndim != 1 or t.size < 4:
        raise RailModelsError(f"t must be a 1-D array of at least 4 times [s]; got shape {t.shape}")
    h = (t[-1] - t[0]) / (t.size - 1)
    if not (h > 0 and np.allclose(np.diff(t), h, rtol=1e-6, atol=0.0)):
        raise RailModelsError("t must be increasing and uniformly spaced [s] (the measures use the DFT)")
    if a.ndim not in (1, 2) or a.shape[0] != t.size:
        raise RailModelsError(f"a must have shape ({t.size},) or ({t.size}, n_signals) [m/s^2]; got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise RailModelsError("a must be finite [m/s^2]")
    a2 = a.reshape(t.size, -1)
    return (a2[:-1] if periodic else a2), h


def _amplitudes(a: Array, h: float) -> tuple[Array, Array]:
    """Equivalent one-sided amplitudes ``A_k`` (n_f, k) [unit of a], ``A_k^2 / 2`` = the mean square of
    bin ``k`` (``2 |X_k| / N``; ``sqrt 2 |X_k| / N`` for the mean and the Nyquist bin), and ``f_k`` [Hz]."""
    n = a.shape[0]
    X = np.fft.rfft(a, axis=0)
    amp = np.abs(X) * (2.0 / n)
    amp[0] /= math.sqrt(2)
    if n % 2 == 0:
        amp[-1] /= math.sqrt(2)
    return amp, np.fft.rfftfreq(n, h)


def _shape_out(values: Array, a: ArrayLike) -> float | Array:
    return float(values[0]) if np.ndim(a) == 1 else values


def sperling_lateral(t: ArrayLike, a: ArrayLike, *, band: tuple[float, float] = SPERLING_BAND,
                     periodic: bool = False) -> float | Array:
    """Sperling's ride index ``W_z`` of a lateral acceleration record (energy form, module docstring).

    Parameters
    ----------
    t : (nt,) uniformly spaced times [s]
    a : (nt,) or (nt, n_signals) lateral accelerations [m/s^2]
    band : frequency band [Hz] (default Sperling's 0.5-30 Hz)
    periodic : the record is one period with ``a(t[-1]) = a(t[0])``; the repeated end sample is dropped

    Returns
    -------
    W_z : the ride index [-] (a float, or (n_signals,) for a 2-D ``a``); 1 just noticeable, 2.5 more
    pronounced but not unpleasant, 3 strong but tolerable, 4 extremely unpleasant
    """
    lo, hi = (float(v) for v in band)
    if not (0.0 <= lo < hi):
        raise RailModelsError(f"band must be (f_low, f_high) with 0 <= f_low < f_high [Hz]; got {band!r}")
    x, h = _record(t, a, periodic)
    amp, f = _amplitudes(100.0 * x, h)  # cm/s^2
    inside = (f >= lo) & (f <= hi)
    weighted = (amp[inside] * sperling_weighting(f[inside])[:, None]) ** 2
    return _shape_out(np.sum(weighted, axis=0) ** 0.15, a)


def weighted_lateral(t: ArrayLike, a: ArrayLike, *, periodic: bool = False) -> Array:
    """The W_d-weighted acceleration signal (exact frequency-domain filtering, module docstring).

    Parameters
    ----------
    t : (nt,) uniformly spaced times [s]
    a : (nt,) or (nt, n_signals) lateral accelerations [m/s^2]
    periodic : the record is one period with ``a(t[-1]) = a(t[0])`` (the end sample is filtered as the first)

    Returns
    -------
    a_w : weighted accelerations [m/s^2], the shape of ``a``
    """
    x, h = _record(t, a, periodic)
    n = x.shape[0]
    X = np.fft.rfft(x, axis=0) * wd_weighting(np.fft.rfftfreq(n, h))[:, None]
    if n % 2 == 0:
        X[-1] = X[-1].real  # the Nyquist bin of a real signal stays real
    y = np.fft.irfft(X, n=n, axis=0)
    if periodic:
        y = np.vstack([y, y[:1]])
    return y.reshape(np.shape(a))


def weighted_rms_lateral(t: ArrayLike, a: ArrayLike, *, periodic: bool = False) -> float | Array:
    """RMS of the W_d-weighted lateral acceleration (ISO 2631-1 ``a_w``, EN 12299 lateral) [m/s^2].

    Parameters
    ----------
    t : (nt,) uniformly spaced times [s]
    a : (nt,) or (nt, n_signals) lateral accelerations [m/s^2]
    periodic : the record is one period with ``a(t[-1]) = a(t[0])``; the repeated end sample is dropped

    Returns
    -------
    a_w : weighted RMS [m/s^2] (a float, or (n_signals,) for a 2-D ``a``) over the whole record
    """
    x, h = _record(t, a, periodic)
    amp, f = _amplitudes(x, h)
    return _shape_out(np.sqrt(np.abs(wd_weighting(f)) ** 2 @ (amp ** 2 / 2)), a)
