r"""Simulation of the MR damper under a prescribed piston motion, and steady-state hysteresis loops.

Integration: scipy ``solve_ivp`` with the implicit Radau method and the analytic Jacobian of
:func:`railmodels.mr_damper.bouc_wen_jacobian` (the Bouc-Wen equation is stiff: ``A`` and ``gamma`` make
``z`` relax in well under a millisecond). The dissipated energy ``E' = F x'`` is integrated as a fourth
state, so the energy per cycle has the accuracy of the integrator, not of a quadrature on samples.

:func:`steady_loop` reproduces the rail-params.md 4.4 protocol: ``x = X sin(2 pi f t)`` from rest
(``y = z = 0``), the filtered voltage held at the command (``u(0) = v``), and the loop read on cycle
``n_cycles`` (6th by default).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from ._validate import check_nonnegative, check_positive
from .errors import RailModelsError
from .mr_damper import MRDamperParameters, bouc_wen_jacobian, bouc_wen_rhs, mr_force, mr_force_gradient

__all__ = ["MRSimulation", "simulate_mr", "MRLoop", "steady_loop", "steady_loops"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MRSimulation:
    """Damper response on a time grid."""

    t: Array
    """(nt,) times [s]"""
    x: Array
    """(nt,) piston displacement [m]"""
    xdot: Array
    """(nt,) piston velocity [m/s]"""
    v: Array
    """(nt,) command voltage [V]"""
    states: Array
    """(nt, 3) ``[y, z, u]``"""
    force: Array
    """(nt,) damper force [N]"""
    energy: Array
    """(nt,) dissipated energy since t[0], ``int F x' dt`` [J]"""


def simulate_mr(params: MRDamperParameters, t: Array, x: Callable[[float], float],
                xdot: Callable[[float], float], v: Callable[[float], float] | float,
                s0: Sequence[float] | None = None, rtol: float = 1e-9) -> MRSimulation:
    """Integrate the damper for the piston motion ``x(t), x'(t)`` and command voltage ``v(t)``.

    Parameters
    ----------
    params : damper parameters
    t : (nt,) increasing output times [s]; integration runs from ``t[0]``
    x, xdot : piston displacement [m] and velocity [m/s] as functions of time
    v : command voltage [V], a constant or a function of time
    s0 : initial ``[y, z, u]`` (default ``[0, 0, v(t0)]``)
    rtol : relative tolerance of Radau
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise RailModelsError(f"t must be a 1-D increasing array with >= 2 times [s]; got shape {t.shape}")
    vf = v if callable(v) else (lambda _t, _v=float(v): _v)
    s0 = np.array([0.0, 0.0, vf(t[0])] if s0 is None else s0, dtype=float)

    def rhs(tt: float, s: Array) -> Array:
        xx, xd = x(tt), xdot(tt)
        d = bouc_wen_rhs(s[:3], xx, xd, vf(tt), params)
        return np.append(d, mr_force(s[:3], xx, xd, params) * xd)

    def jac(tt: float, s: Array) -> Array:
        xx, xd = x(tt), xdot(tt)
        J = np.zeros((4, 4))
        J[:3, :3] = bouc_wen_jacobian(s[:3], xx, xd, vf(tt), params)[0]
        J[3, :3] = mr_force_gradient(s[:3], xx, xd, params)[0] * xd
        return J

    sol = solve_ivp(rhs, (t[0], t[-1]), np.append(s0, 0.0), method="Radau", t_eval=t, jac=jac,
                    rtol=rtol, atol=np.array([1e-12, 1e-12, 1e-10, 1e-9]))
    if not sol.success:
        raise RailModelsError(f"the MR damper integration must succeed; got {sol.message!r}")
    S = sol.y[:3].T
    xs = np.array([x(tt) for tt in t]) if not hasattr(x, "vectorized") else x(t)
    xds = np.array([xdot(tt) for tt in t]) if not hasattr(xdot, "vectorized") else xdot(t)
    vs = np.array([vf(tt) for tt in t])
    return MRSimulation(t, xs, xds, vs, S, mr_force(S.T, xs, xds, params), sol.y[3])


@dataclass(frozen=True)
class MRLoop:
    """Steady-state loop under ``x = X sin(2 pi f t)`` at constant voltage."""

    voltage: float
    """command voltage [V]"""
    amplitude: float
    """X [m]"""
    frequency: float
    """f [Hz]"""
    t: Array
    """(n,) times of the loop cycle [s]"""
    x: Array
    """(n,) displacement [m]"""
    xdot: Array
    """(n,) velocity [m/s]"""
    force: Array
    """(n,) force [N]"""
    force_max: float
    """largest force on the cycle [N]"""
    force_min: float
    """smallest force on the cycle [N]"""
    force_at_max_velocity: float
    """force at the largest positive velocity [N]"""
    energy_per_cycle: float
    """dissipated energy per cycle, loop area [J]"""

    def as_dict(self) -> dict[str, float]:
        """Scalar loop metrics (JSON-ready)."""
        return {"voltage": self.voltage, "force_max": self.force_max, "force_min": self.force_min,
                "force_at_max_velocity": self.force_at_max_velocity,
                "energy_per_cycle": self.energy_per_cycle}


class _Sine:
    vectorized = True

    def __init__(self, amp: float, omega: float, derivative: bool) -> None:
        self.amp, self.omega, self.derivative = amp, omega, derivative

    def __call__(self, t: float | Array) -> float | Array:
        if self.derivative:
            return self.amp * self.omega * np.cos(self.omega * t)
        return self.amp * np.sin(self.omega * t)


def steady_loop(params: MRDamperParameters, amplitude: float, frequency: float, voltage: float,
                n_cycles: int = 6, n_points: int = 2001) -> MRLoop:
    """Loop metrics on cycle ``n_cycles`` of ``x = X sin(2 pi f t)`` from rest (rail-params.md 4.4).

    Parameters
    ----------
    amplitude : X [m];  frequency : f [Hz];  voltage : constant command voltage [V]
    n_cycles : the cycle read (>= 2);  n_points : samples on that cycle
    """
    X = check_positive("amplitude", amplitude, "m")
    f = check_positive("frequency", frequency, "Hz")
    v = check_nonnegative("voltage", voltage, "V")
    if int(n_cycles) < 2:
        raise RailModelsError(f"n_cycles must be an integer >= 2; got {n_cycles!r}")
    T, om = 1.0 / f, 2 * np.pi * f
    t_loop = (n_cycles - 1) * T + np.linspace(0.0, T, int(n_points))
    t = np.concatenate([[0.0], t_loop])
    sim = simulate_mr(params, t, _Sine(X, om, False), _Sine(X, om, True), v)
    F = sim.force[1:]
    i = int(np.argmax(sim.xdot[1:]))
    return MRLoop(v, X, f, t_loop, sim.x[1:], sim.xdot[1:], F, float(F.max()), float(F.min()),
                  float(F[i]), float(sim.energy[-1] - sim.energy[1]))


def steady_loops(params: MRDamperParameters, amplitude: float, frequency: float,
                 voltages: Sequence[float], **kwargs: int) -> list[MRLoop]:
    """:func:`steady_loop` for each voltage."""
    return [steady_loop(params, amplitude, frequency, v, **kwargs) for v in voltages]
