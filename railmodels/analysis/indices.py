r"""Performance indices of the thesis as quadratic output-form LQ objective data.

An index is ``J = int sum_i rho_i y_i(t)^2 dt = int (C xi + D u + e(t))^T W (C xi + D u + e(t)) dt`` with
``y_i`` output maps of the model, ``W = diag(rho)`` and ``e(t) = F w(t) + F_d w'(t)``.

* eq. 4.1a (7-DOF bogie): frame lateral, yaw and roll accelerations, ``rho = 1/3`` each.
* eq. 4.2a (17-DOF car): car body lateral, yaw, roll (``rho1 = 1, rho2 = 1, rho3 = 10``), the forces of
  the four secondary lateral slots (``rho4 = 1e-4``), the leading and trailing secondary lateral
  deflections (``rho5 = 1e7``) and the four primary lateral deflections (``rho6 = 1e-5``).
  The thesis writes body *displacements*; ride comfort is about accelerations, so ``body`` selects
  ``"acceleration"`` (default, used by the co-design study) or ``"displacement"`` (the thesis literally).
  The deflections are those of eqs. 4.3a-f, with eqs. 4.3e-f using the *trailing* bogie (the thesis
  prints truck-1 variables there). Left and right lateral elements deflect alike; the right-side element
  stands for each pair.

**Comfort index** (``"comfort"``, :func:`index_system`): the ride index of EN 12299 / ISO 2631-1 made an LQ
objective. The signals ``s`` are the car-body lateral accelerations at the floor over each bogie and at the
centre (``acc:y_floor_t1, acc:y_floor_c, acc:y_floor_t2`` [m/s^2], the points of the study's metrics; the frame
``acc:y_t1`` for the 7-DOF bogie) and the body's yaw acceleration (``acc:psi_c``, ``acc:psi_t1`` [rad/s^2]).
Each passes through its own copy of the W_d weighting, realized as the six-state filter
``(A_f, B_f, C_f)`` of :func:`~railmodels.analysis.comfort.wd_state_space`; with ``s = C_s xi + D_s u + F_s w +
F_{s,d} w'`` (accelerations are rows of the state equation, so they carry ``D`` and ``F``) the augmented state
``xi_a = [xi; xi_f]`` obeys

.. math::
   \xi_f' = A_f \xi_f + B_f (C_s \xi + D_s u + F_s w + F_{s,d} w'),\qquad
   \xi_a' = \begin{bmatrix} A & 0 \\ B_f C_s & A_f \end{bmatrix} \xi_a
          + \begin{bmatrix} B \\ B_f D_s \end{bmatrix} u
          + \begin{bmatrix} E_w \\ B_f F_s \end{bmatrix} w
          + \begin{bmatrix} E_{\dot w} \\ B_f F_{s,d} \end{bmatrix} w'

(block-diagonal ``A_f, B_f, C_f`` over the signals), and the index is output form on ``xi_a``,

.. math::
   J = \int \frac{1}{a_{ref}^2} \Big( \frac{1}{n_p} \sum_{points} a_{w,i}^2 + k_\psi^2\, \ddot\psi_w^2
       + \frac{1}{M_F^2} \sum_{slots} F_{s,j}^2 \Big) dt,\qquad a_{w,i} = C_f \xi_{f,i},

with the constants of :data:`COMFORT_WEIGHTS`: the reference acceleration ``a_ref = 0.01 m/s^2`` (1 cm/s^2, of
the order of the perception threshold of ISO 2631-1 Annex C, [R]: recalled as a weighted peak of 0.015 m/s^2
felt by half of alert persons), so the integrand is dimensionless and ``J / T`` [-] is the mean square of the
W_d-weighted floor accelerations in units of ``a_ref`` (and the objective of a co-design is of order one, as
the optimizers' tolerances expect); ``1 / n_p`` per floor point (``n_p = 3``; 1 on the bogie);
``k_psi = 0.2 m/rad``, the ISO 2631-1 multiplying factor of yaw on a seat ([R]: recalled; the standard weights
rotations with ``W_e``, here ``W_d`` serves all signals so that one filter realization does), which turns the
weighted yaw acceleration into an equivalent lateral one; and the force mass ``M_F = 1e5 kg`` on the slot
forces (``damper:<slot>``: the actuator force, or the passive damper's), i.e. a force ``F`` costs as much as a
weighted acceleration ``F / M_F`` — a car body's mass about three times over. The weights of the rows are
``1 / (n_p a_ref^2) [s^4/m^2]``, ``k_psi^2 / a_ref^2 = 400 s^4/rad^2`` and ``1 / (M_F a_ref)^2 = 1e-6 1/N^2``. The
force term keeps the LQ problem strictly convex in ``u``: the filters are strictly proper, so no acceleration
row reaches ``u`` directly. ``J`` is in s.

The plant enters the augmented matrices only through ``A`` and the acceleration rows ``C_s`` (``B, E_w,
E_{\dot w}`` and so ``D_s, F_s`` do not depend on the suspension), so the derivatives of the augmented system
are ``[dA 0; B_f dC_s 0]`` (:func:`index_system_derivatives`), exact for envelope gradients and NLPs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import trapezoid

from ..validation import check_choice
from ..vehicle.model import LateralModel, Theta
from ..vehicle.outputs import OutputMap, stack_outputs
from .comfort import wd_state_space

__all__ = ["PerformanceIndex", "IndexData", "IndexSystem", "thesis_index", "index_terms", "index_derivatives",
           "index_system", "index_system_derivatives", "COMFORT_CONSTANTS", "COMFORT_SIGNALS", "COMFORT_WEIGHTS",
           "INDICES",
           "THESIS_INDICES"]

Array = NDArray[np.float64]
THESIS_INDICES = ("4.1a", "4.2a")
INDICES = (*THESIS_INDICES, "comfort")
BODY_MEASURES = ("acceleration", "displacement")
#: signals of the comfort index per model: (floor-point lateral accelerations [m/s^2], yaw acceleration [rad/s^2])
COMFORT_SIGNALS = {"17dof": (("acc:y_floor_t1", "acc:y_floor_c", "acc:y_floor_t2"), "acc:psi_c"),
                   "7dof": (("acc:y_t1",), "acc:psi_t1")}
#: constants of the comfort index (module docstring): reference acceleration ``a_ref`` [m/s^2], yaw factor
#: ``k_psi`` [m/rad], force mass ``M_F`` [kg]
COMFORT_CONSTANTS = {"a_ref": 0.01, "k_psi": 0.2, "M_F": 1e5}
#: row weights of the comfort index: ``lateral`` for the floor points together (each ``lateral / n_p``)
#: [s^4/m^2], ``yaw`` [s^4/rad^2], ``force`` per slot force [1/N^2]
COMFORT_WEIGHTS = {"lateral": 1.0 / COMFORT_CONSTANTS["a_ref"] ** 2,
                   "yaw": (COMFORT_CONSTANTS["k_psi"] / COMFORT_CONSTANTS["a_ref"]) ** 2,
                   "force": 1.0 / (COMFORT_CONSTANTS["M_F"] * COMFORT_CONSTANTS["a_ref"]) ** 2}


@dataclass(frozen=True)
class IndexData:
    """Stacked output-form objective data ``(C, D, F, F_d, W)``."""

    C: Array
    """(n_y, n_states)"""
    D: Array
    """(n_y, n_controls)"""
    F: Array
    """(n_y, n_w); ``e(t) = F w(t) + F_d w'(t)``"""
    F_d: Array
    """(n_y, n_w)"""
    W: Array
    """(n_y, n_y) diagonal weights"""

    def e(self, w: Array, wd: Array) -> Array:
        """(nt, n_y) disturbance part ``e(t)`` for ``w, wd`` of shape (nt, n_w)."""
        return np.asarray(w) @ self.F.T + np.asarray(wd) @ self.F_d.T


@dataclass(frozen=True)
class PerformanceIndex:
    """A weighted sum of squared outputs."""

    name: str
    """index name, e.g. ``"4.2a"``"""
    terms: tuple[tuple[OutputMap, float], ...]
    """(output map, weight) pairs"""

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs in order."""
        return tuple(m.name for m, _ in self.terms)

    def stacked(self) -> IndexData:
        """The output-form data ``(C, D, F, F_d, W)``."""
        C, D, F, Fd = stack_outputs([m for m, _ in self.terms])
        return IndexData(C, D, F, Fd, np.diag([w for _, w in self.terms]))

    def integrand(self, X: Array, U: Array | None = None, W: Array | None = None,
                  Wd: Array | None = None) -> Array:
        """(nt,) ``sum rho_i y_i^2`` on a trajectory (omitted inputs count as zero)."""
        return sum(w * m.evaluate(X, U, W, Wd) ** 2 for m, w in self.terms)

    def evaluate(self, t: Array, X: Array, U: Array | None = None, W: Array | None = None,
                 Wd: Array | None = None) -> float:
        """``J`` by the trapezoidal rule on the time grid ``t`` (nt,)."""
        return float(trapezoid(self.integrand(X, U, W, Wd), t))


def index_terms(model: LateralModel, name: str, body: str = "acceleration") -> tuple[tuple[str, float], ...]:
    """(output name, weight) pairs of index ``name`` (``"4.1a"`` or ``"4.2a"``) for ``model``."""
    check_choice("index name", name, THESIS_INDICES)
    check_choice("body", body, BODY_MEASURES)
    if name == "4.1a":
        return tuple((f"acc:{d}", 1 / 3) for d in ("y_t1", "psi_t1", "theta_t1"))
    check_choice("model name for index 4.2a", model.name, ("17dof",))
    k = "acc" if body == "acceleration" else "disp"
    return ((f"{k}:y_c", 1.0), (f"{k}:psi_c", 1.0), (f"{k}:theta_c", 10.0),
            *((f"damper:{s}", 1e-4) for s in model.control_names),
            ("defl:sy_t1_r", 1e7), ("defl:sy_t2_r", 1e7),
            *((f"defl:py_w{i}_r", 1e-5) for i in range(1, 5)))


def thesis_index(model: LateralModel, name: str, theta: Theta = None,
                 body: str = "acceleration") -> PerformanceIndex:
    """Index eq. 4.1a or 4.2a of the thesis for ``model`` at plant ``theta``."""
    terms = index_terms(model, name, body)
    return PerformanceIndex(name, tuple((model.output(o, theta), w) for o, w in terms))


def index_derivatives(model: LateralModel, index: PerformanceIndex, theta: Theta = None
                      ) -> dict[str, tuple[Array, Array, Array, Array]]:
    """``{p: (dC, dD, dF, dF_d)}``: derivatives of the stacked index data with respect to each plant
    variable (``W`` does not depend on the plant)."""
    per_output = [model.output_derivatives(n, theta) for n in index.output_names]
    return {p: stack_outputs([d[p] for d in per_output]) for p in model.plant_names}


@dataclass(frozen=True)
class IndexSystem:
    """A model's state space with the filter states of an index appended, and the index in output form on it.

    ``xi_a' = A xi_a + B u + E_w w + E_wd w'``, ``J = int (C xi_a + D u + e)^T W (C xi_a + D u + e) dt`` with
    ``e = F w + F_d w'`` (``data``); ``xi_a = [xi; xi_f]``, the model's states first. The thesis indices have no
    filter (``n_filter = 0``). From :func:`index_system_derivatives` every array is the derivative with
    respect to one plant variable (``data.W`` zero).
    """

    name: str
    """index name (``"4.1a"``, ``"4.2a"``, ``"comfort"``)"""
    A: Array
    """(n_states, n_states) augmented state matrix"""
    B: Array
    """(n_states, n_controls)"""
    E_w: Array
    """(n_states, n_w)"""
    E_wd: Array
    """(n_states, n_w)"""
    data: IndexData
    """output-form objective on the augmented state, ``C`` of shape (n_y, n_states)"""
    row_names: tuple[str, ...]
    """name of each objective row (``wd:<signal>`` for a W_d-weighted one)"""
    n_filter: int
    """filter states appended to the model's"""

    @property
    def n_states(self) -> int:
        """Augmented state dimension."""
        return self.A.shape[0]

    @property
    def force_rows(self) -> NDArray[np.bool_]:
        """(n_y,) which objective rows are slot forces (``damper:<slot>``: the control effort of an active car)."""
        return np.array([n.startswith("damper:") for n in self.row_names], dtype=bool)


def _filter_blocks(n_signals: int) -> tuple[Array, Array, Array]:
    """Block-diagonal W_d filters, one per signal: ``(A_f (6k, 6k), B_f (6k, k), C_f (k, 6k))``."""
    A_f, B_f, C_f = wd_state_space()
    eye = np.eye(n_signals)
    return np.kron(eye, A_f), np.kron(eye, B_f), np.kron(eye, C_f)


def _comfort_maps(model: LateralModel) -> tuple[tuple[str, ...], tuple[str, ...], Array, tuple[str, ...]]:
    """``(signals, force outputs, W, row names)`` of the comfort index for ``model``."""
    check_choice("model name for the comfort index", model.name, tuple(COMFORT_SIGNALS))
    points, yaw = COMFORT_SIGNALS[model.name]
    forces = tuple(f"damper:{s}" for s in model.control_names)
    w = COMFORT_WEIGHTS
    W = np.diag([w["lateral"] / len(points)] * len(points) + [w["yaw"]] + [w["force"]] * len(forces))
    signals = (*points, yaw)
    return signals, forces, W, tuple(f"wd:{o}" for o in signals) + forces


def _augment(name: str, A: Array, B: Array, E_w: Array, E_wd: Array, signals: Sequence[OutputMap],
             forces: Sequence[OutputMap], W: Array, row_names: tuple[str, ...], derivative: bool = False
             ) -> IndexSystem:
    """The system and objective of the module docstring's comfort index from the model's data, or with
    ``derivative`` from its plant derivatives (the filter's own blocks ``A_f, C_f`` are then zero)."""
    A_f, B_f, C_f = _filter_blocks(len(signals))
    if derivative:
        A_f, C_f = np.zeros_like(A_f), np.zeros_like(C_f)
    C_s, D_s, F_s, Fd_s = stack_outputs(signals)
    C_F, D_F, F_F, Fd_F = stack_outputs(forces)
    n, nf, ns = A.shape[0], A_f.shape[0], len(signals)
    A_a = np.block([[A, np.zeros((n, nf))], [B_f @ C_s, A_f]])
    C = np.block([[np.zeros((ns, n)), C_f], [C_F, np.zeros((len(forces), nf))]])
    no_D, no_F = np.zeros((ns, D_s.shape[1])), np.zeros((ns, F_s.shape[1]))
    data = IndexData(C, np.vstack([no_D, D_F]), np.vstack([no_F, F_F]), np.vstack([no_F, Fd_F]), W)
    return IndexSystem(name, A_a, np.vstack([B, B_f @ D_s]), np.vstack([E_w, B_f @ F_s]),
                       np.vstack([E_wd, B_f @ Fd_s]), data, row_names, nf)


def index_system(model: LateralModel, name: str, theta: Theta = None) -> IndexSystem:
    """The state space of ``model`` at plant ``theta`` with the filter states of index ``name`` (``"4.1a"``,
    ``"4.2a"``: none; ``"comfort"``: the W_d filters of the module docstring) and the index on it."""
    check_choice("index name", name, INDICES)
    ss = model.state_space(theta)
    if name in THESIS_INDICES:
        index = thesis_index(model, name, theta)
        return IndexSystem(name, ss.A, ss.B, ss.E_w, ss.E_wd, index.stacked(), index.output_names, 0)
    signals, forces, W, rows = _comfort_maps(model)
    return _augment(name, ss.A, ss.B, ss.E_w, ss.E_wd, [model.output(o, theta) for o in signals],
                    [model.output(o, theta) for o in forces], W, rows)


def index_system_derivatives(model: LateralModel, name: str, theta: Theta = None) -> dict[str, IndexSystem]:
    """``{p: d(index_system)/d theta_p}`` for every plant variable of ``model``: the derivatives of all arrays
    (the filter's own blocks and ``W`` do not depend on the plant and are zero)."""
    check_choice("index name", name, INDICES)
    ders = model.derivatives(theta)
    if name in THESIS_INDICES:
        index = thesis_index(model, name, theta)
        zero = np.zeros((len(index.terms),) * 2)
        dindex = index_derivatives(model, index, theta)
        return {p: IndexSystem(name, d.A, d.B, d.E_w, d.E_wd, IndexData(*dindex[p], zero), index.output_names, 0)
                for p, d in ders.items()}
    signals, forces, W, rows = _comfort_maps(model)
    per_signal = [model.output_derivatives(o, theta) for o in signals]
    per_force = [model.output_derivatives(o, theta) for o in forces]
    return {p: _augment(name, d.A, d.B, d.E_w, d.E_wd, [s[p] for s in per_signal], [f[p] for f in per_force],
                        np.zeros_like(W), rows, derivative=True) for p, d in ders.items()}
