"""Quarter-car active suspension co-design (after the DT QP Project's example; Allison et al. 2014).

States ``ξ = [z_us − z0, ż_us, z_s − z_us, ż_s]`` (tire deflection, unsprung velocity, suspension
deflection, sprung velocity), control ``u`` the actuator force [N], plant ``θ = (k_s [N/m], b_s [N s/m])``:

    m_us ż_us' = −k_t (z_us − z0) + k_s (z_s − z_us) + b_s (ż_s − ż_us) − u
    m_s  ż_s'  = −k_s (z_s − z_us) − b_s (ż_s − ż_us) + u

driven by the measured road ``IRI_737b`` at 10 m/s (ż0 from a not-a-knot cubic spline of the profile).
Objective ``∫ w1 (z_us − z0)² + w2 z_s''² + w3 u² dt`` with the rattle-space limit |z_s − z_us| ≤ 4 cm.
Run ``python examples/quarter_car.py`` for the nested co-design with exact gradients.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import scipy.interpolate
import scipy.io

import dtqp

M_US, M_S, K_T = 65.0, 325.0, 232.5e3      # unsprung, sprung mass [kg]; tire stiffness [N/m]
W1, W2, W3 = 1e5, 0.5, 1e-5                # weights: tire deflection, sprung acceleration, force
SPEED, TF = 10.0, 3.0                      # [m/s], horizon [s]
RATTLE = 0.04                              # [m]
BOUNDS = [(1e3, 1e5), (1e2, 1e4)]          # k_s [N/m], b_s [N s/m]
DATA = Path(__file__).parent / "data" / "IRI_737b.mat"


@lru_cache(maxsize=1)
def road_rate() -> scipy.interpolate.CubicSpline:
    """ż0(t) [m/s]: derivative of a not-a-knot cubic spline of the road height over t = x / v."""
    data = scipy.io.loadmat(DATA)
    t = data["road_x"].ravel() / SPEED
    return scipy.interpolate.CubicSpline(t, data["road_z"].ravel()).derivative()


def matrices(k_s: float, b_s: float) -> tuple[np.ndarray, np.ndarray]:
    A = np.array([[0, 1, 0, 0],
                  [-K_T / M_US, -b_s / M_US, k_s / M_US, b_s / M_US],
                  [0, -1, 0, 1],
                  [0, b_s / M_S, -k_s / M_S, -b_s / M_S]])
    B = np.array([[0.0], [-1 / M_US], [0.0], [1 / M_S]])
    return A, B


def build(theta: np.ndarray) -> tuple[dtqp.LQProblem, list[dtqp.ProblemDerivative]]:
    """The inner LQ problem for plant ``θ = (k_s, b_s)`` and its exact plant derivatives."""
    k_s, b_s = theta
    A, B = matrices(k_s, b_s)
    C, D = A[3:4], B[3:4]                  # sprung acceleration = C ξ + D u
    dA = {"k_s": np.zeros((4, 4)), "b_s": np.zeros((4, 4))}
    dA["k_s"][1, 2], dA["k_s"][3, 2] = 1 / M_US, -1 / M_S
    dA["b_s"][1, [1, 3]] = [-1 / M_US, 1 / M_US]
    dA["b_s"][3, [1, 3]] = [1 / M_S, -1 / M_S]
    rate = road_rate()
    tire = np.zeros((4, 4))
    tire[0, 0] = W1
    problem = dtqp.LQProblem(
        t0=0.0, tf=TF, A=A, B=B, d=lambda t: np.stack([-rate(t), 0 * t, 0 * t, 0 * t], axis=1)[:, :, None],
        lagrange=[("x", "x", tire + W2 * C.T @ C), ("u", "u", W2 * D.T @ D + W3), ("x", "u", 2 * W2 * C.T @ D)],
        bounds=[("x0", np.zeros(4), np.zeros(4)), ("x", [None, None, -RATTLE, None], [None, None, RATTLE, None])])
    derivatives = []
    for name in ("k_s", "b_s"):
        dC = dA[name][3:4]
        derivatives.append(dtqp.ProblemDerivative(
            A=dA[name], lagrange={0: W2 * (dC.T @ C + C.T @ dC), 2: 2 * W2 * dC.T @ D}))
    return problem, derivatives


def main() -> dtqp.codesign.CodesignResult:
    result = dtqp.codesign.nested_codesign(
        build, [2e4, 1.5e3], BOUNDS, names=["k_s", "b_s"], log_scale=True, transcription={"nt": 601},
        verbose=1)
    return result


if __name__ == "__main__":
    main()


def simultaneous_problem() -> "dtqp.nlp.NLProblem":
    """The same co-design as one NLP: plant ``p = (k_s / 1e4, b_s / 1e3)`` as static parameters.

    ``A`` and the sprung acceleration ``C x + D u`` are affine in ``p``, so ``f = A(p) x + B u + d`` and the
    integrand ``w1 x1² + w2 (C(p) x + D u)² + w3 u²`` get exact Jacobians and gradients.
    """
    from dtqp.nlp import NLProblem

    scale = np.array([1e4, 1e3])
    A0, B = matrices(0.0, 0.0)
    dA = np.stack([matrices(1.0, 0.0)[0] - A0, matrices(0.0, 1.0)[0] - A0]) * scale[:, None, None]
    D = B[3]
    rate = road_rate()

    def A(P):
        return A0 + np.tensordot(P, dA, 1)

    def f(t, X, U, P):
        d = np.zeros_like(X)
        d[:, 0] = -rate(t)
        return X @ A(P).T + U @ B.T + d

    def jac(t, X, U, P):
        n = t.size
        return (np.broadcast_to(A(P), (n, 4, 4)), np.broadcast_to(B, (n, 4, 1)),
                np.einsum("pij,nj->nip", dA, X))

    def accel(X, U, P):
        return X @ A(P)[3] + U[:, 0] * D[0]

    def L(t, X, U, P):
        return W1 * X[:, 0] ** 2 + W2 * accel(X, U, P) ** 2 + W3 * U[:, 0] ** 2

    def L_grad(t, X, U, P):
        a = accel(X, U, P)
        Lx = 2 * W2 * a[:, None] * A(P)[3][None, :]
        Lx[:, 0] += 2 * W1 * X[:, 0]
        Lu = (2 * W2 * a * D[0] + 2 * W3 * U[:, 0])[:, None]
        Lp = 2 * W2 * a[:, None] * np.einsum("pj,nj->np", dA[:, 3, :], X)
        return Lx, Lu, Lp

    lo, hi = np.array(BOUNDS).T / scale
    return NLProblem(0.0, TF, f, 4, 1, 2, jac=jac, L=L, L_grad=L_grad,
                     bounds=[("x0", np.zeros(4), np.zeros(4)), ("p", lo, hi),
                             ("x", [None, None, -RATTLE, None], [None, None, RATTLE, None])])
