r"""Simulation of the MR damper under a prescribed piston motion, and steady-state hysteresis loops.

Integration: scipy ``solve_ivp`` with LSODA (ODEPACK's automatic switch between Adams and BDF steps) and the
analytic Jacobian of :func:`railmodels.devices.mr_damper.bouc_wen_jacobian` for its stiff steps (the Bouc-Wen
equation is stiff where ``A`` and ``gamma`` make ``z`` relax in well under a millisecond, and not stiff in
between: LSODA takes large explicit steps there, where Radau factors at every step). The dissipated energy
``E' = F x'`` is integrated as a fourth state, so the energy per cycle has the accuracy of the integrator, not
of a quadrature on samples.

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

from ..validation import check_nonnegative, check_positive
from ..errors import RailModelsError
from .mr_damper import MRDamperParameters, bouc_wen_jacobian, mr_force, mr_force_gradient, rhs_and_force

__all__ = ["MRSimulation", "simulate_mr", "simulate_mr_batch", "MRLoop", "steady_loop", "steady_loops"]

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


def _integrate(params: MRDamperParameters, t: Array, x: Callable, xdot: Callable,
               vfun: Callable[[float], Array], s0: Array, rtol: float) -> list[MRSimulation]:
    """Integrate ``n_v`` independent dampers (one per entry of ``vfun(t)``) as one stacked system."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise RailModelsError(f"t must be a 1-D increasing array with >= 2 times [s]; got shape {t.shape}")
    n_v = s0.shape[1]

    def rhs(tt: float, s: Array) -> Array:
        S = s.reshape(4, n_v)
        xx, xd = x(tt), xdot(tt)
        d, F = rhs_and_force(S[:3], xx, xd, vfun(tt), params)
        return np.concatenate([d.ravel(), F * xd])

    def jac(tt: float, s: Array) -> Array:
        S = s.reshape(4, n_v)
        xx, xd, vv = x(tt), xdot(tt), vfun(tt)
        J = np.zeros((4, n_v, 4, n_v))
        k = np.arange(n_v)
        J[:3, k, :3, k] = np.moveaxis(bouc_wen_jacobian(S[:3], xx, xd, vv, params)[0], -1, 0)
        J[3, k, :3, k] = mr_force_gradient(S[:3], xx, xd, params)[0].T * xd
        return J.reshape(4 * n_v, 4 * n_v)

    atol = np.repeat([1e-12, 1e-12, 1e-10, 1e-9], n_v)
    sol = solve_ivp(rhs, (t[0], t[-1]), np.vstack([s0, np.zeros(n_v)]).ravel(), method="LSODA",
                    t_eval=t, jac=jac, rtol=rtol, atol=atol)
    if not sol.success:
        raise RailModelsError(f"the MR damper integration must succeed; got {sol.message!r}")
    Y = sol.y.reshape(4, n_v, t.size)
    xs = np.array([x(tt) for tt in t], dtype=float)
    xds = np.array([xdot(tt) for tt in t], dtype=float)
    vs = np.array([vfun(tt) for tt in t], dtype=float)
    out = []
    for k in range(n_v):
        S = Y[:3, k].T
        out.append(MRSimulation(t, xs, xds, vs[:, k], S, mr_force(S.T, xs, xds, params), Y[3, k]))
    return out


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
    rtol : relative tolerance of the integrator
    """
    vf = v if callable(v) else (lambda _t, _v=float(v): _v)
    t0 = float(np.asarray(t, dtype=float).ravel()[0])
    s0 = np.array([0.0, 0.0, vf(t0)] if s0 is None else s0, dtype=float).reshape(3, 1)
    return _integrate(params, t, x, xdot, lambda tt: np.array([vf(tt)]), s0, rtol)[0]


def simulate_mr_batch(params: MRDamperParameters, t: Array, x: Callable[[float], float],
                      xdot: Callable[[float], float], voltages: Sequence[float],
                      rtol: float = 1e-9) -> list[MRSimulation]:
    """:func:`simulate_mr` for several constant voltages at once (vectorized over the voltages: one
    stacked integration), each from rest with ``u(0) = v``."""
    vs = np.array([check_nonnegative("voltages", v, "V") for v in voltages], dtype=float)
    if vs.size == 0:
        raise RailModelsError("voltages must hold at least one voltage [V]; got an empty sequence")
    s0 = np.vstack([np.zeros((2, vs.size)), vs])
    return _integrate(params, t, x, xdot, lambda tt: vs, s0, rtol)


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
    def __init__(self, amp: float, omega: float, derivative: bool) -> None:
        self.amp, self.omega, self.derivative = amp, omega, derivative

    def __call__(self, t: float | Array) -> float | Array:
        if self.derivative:
            return self.amp * self.omega * np.cos(self.omega * t)
        return self.amp * np.sin(self.omega * t)


def _loop_grid(amplitude: float, frequency: float, n_cycles: int, n_points: int
               ) -> tuple[float, float, Array, Array]:
    X = check_positive("amplitude", amplitude, "m")
    f = check_positive("frequency", frequency, "Hz")
    if int(n_cycles) != n_cycles or n_cycles < 2:
        raise RailModelsError(f"n_cycles must be an integer >= 2; got {n_cycles!r}")
    t_loop = (n_cycles - 1) / f + np.linspace(0.0, 1.0 / f, int(n_points))
    return X, 2 * np.pi * f, t_loop, np.concatenate([[0.0], t_loop])


def _to_loop(sim: MRSimulation, X: float, f: float) -> MRLoop:
    F = sim.force[1:]
    i = int(np.argmax(sim.xdot[1:]))
    return MRLoop(float(sim.v[0]), X, f, sim.t[1:], sim.x[1:], sim.xdot[1:], F, float(F.max()),
                  float(F.min()), float(F[i]), float(sim.energy[-1] - sim.energy[1]))


def steady_loops(params: MRDamperParameters, amplitude: float, frequency: float,
                 voltages: Sequence[float], n_cycles: int = 6, n_points: int = 2001) -> list[MRLoop]:
    """Loop metrics on cycle ``n_cycles`` of ``x = X sin(2 pi f t)`` from rest (rail-params.md 4.4),
    one loop per constant voltage (integrated together).

    Parameters
    ----------
    params : damper parameters
    amplitude : X [m]
    frequency : f [Hz]
    voltages : constant command voltages [V]
    n_cycles : the cycle read (>= 2)
    n_points : samples on that cycle
    """
    X, om, _, t = _loop_grid(amplitude, frequency, n_cycles, n_points)
    sims = simulate_mr_batch(params, t, _Sine(X, om, False), _Sine(X, om, True), voltages)
    return [_to_loop(s, X, frequency) for s in sims]


def steady_loop(params: MRDamperParameters, amplitude: float, frequency: float, voltage: float,
                n_cycles: int = 6, n_points: int = 2001) -> MRLoop:
    """:func:`steady_loops` for one voltage [V]."""
    return steady_loops(params, amplitude, frequency, [voltage], n_cycles, n_points)[0]
