"""The comfort index (``StudyConfig.index = "comfort"``): the W_d filter as a state-space system, the augmented LQ
objective against the comfort functions on a simulated passive car, exact plant derivatives (envelope gradient),
and the NLP cases built on the same augmented system."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.linalg import expm

import dtqp
from dtqp.nlp import NLPTranscription
from railmodels import car_17dof, simulate
from railmodels.analysis.comfort import wd_state_space, wd_weighting, weighted_rms_lateral
from railmodels.analysis.indices import COMFORT_SIGNALS, COMFORT_WEIGHTS, index_system, index_system_derivatives
from railmodels.codesign import SECONDARY, STIFFNESS_BOUNDS, MRProblem, PlantProblem, SimultaneousProblem, StudyConfig
from railmodels.errors import RailModelsError
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY

THETA_REF = np.array([THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY])


def test_wd_filter_realizes_the_iso_weighting():
    A, B, C = wd_state_space()
    assert A.shape == (6, 6) and B.shape == (6, 1) and C.shape == (1, 6)
    assert np.max(np.linalg.eigvals(A).real) < 0
    f = np.geomspace(0.05, 400.0, 60)
    H = np.array([(C @ np.linalg.solve(2j * np.pi * fk * np.eye(6) - A, B))[0, 0] for fk in f])
    np.testing.assert_allclose(H, wd_weighting(f), rtol=1e-12)


def test_comfort_system_blocks_and_derivatives_match_finite_differences():
    model = car_17dof(variant="active")
    theta = model.plant()
    system = index_system(model, "comfort", theta)
    n, nf = model.n_states, system.n_filter
    assert nf == 6 * 4 and system.n_states == n + nf
    assert system.row_names[:4] == tuple(f"wd:{s}" for s in (*COMFORT_SIGNALS["17dof"][0], "acc:psi_c"))
    np.testing.assert_allclose(np.diag(system.data.W), [1e4 / 3] * 3 + [400.0] + [1e-6] * 4, rtol=1e-12)
    np.testing.assert_array_equal(system.A[:n, :n], model.state_space(theta).A)
    assert not np.any(system.A[:n, n:]) and not np.any(system.data.D[:4]) and not np.any(system.data.F[:4])
    ders = index_system_derivatives(model, "comfort", theta)
    for p in SECONDARY:
        h = 1e-4 * theta[p]
        up = index_system(model, "comfort", dict(theta, **{p: theta[p] + h}))
        down = index_system(model, "comfort", dict(theta, **{p: theta[p] - h}))
        for get in (lambda s: s.A, lambda s: s.B, lambda s: s.E_w, lambda s: s.data.C, lambda s: s.data.D):
            fd = (get(up) - get(down)) / (2 * h)
            np.testing.assert_allclose(get(ders[p]), fd, rtol=0, atol=1e-7 * max(np.abs(fd).max(), 1e-300))
        assert np.any(ders[p].A[n:, :n])                   # the filter rows B_f C_s move with the plant


def test_lq_objective_is_the_weighted_rms_of_a_simulated_passive_car():
    """Periodic steady state of the passive car: the comfort index of the LQ problem (TR/CTR on the augmented
    system) against ``T (mean_i a_w,i,rms² + k_ψ² ψ''_w,rms²) + ρ_F Σ ∫ F²`` from an exact (first-order-hold)
    simulation of the car alone, filtered by :func:`weighted_rms_lateral` in the frequency domain. The TR error
    falls as h²."""
    cfg = StudyConfig.steady_state(index="comfort")
    case = PlantProblem(cfg, "passive", SECONDARY)
    theta, T = case.theta_dict(THETA_REF), cfg.horizon
    t = np.linspace(0.0, T, 1601)
    A = case.model.state_space(theta).A
    x_T = simulate(case.model, t, case.track, theta=theta).X[-1]
    x0 = np.linalg.solve(np.eye(A.shape[0]) - expm(A * T), x_T)            # the periodic start
    sim = simulate(case.model, t, case.track, theta=theta, x0=x0)
    points, yaw = COMFORT_SIGNALS["17dof"]
    a_w = weighted_rms_lateral(t, np.column_stack([sim.output(o) for o in points]), periodic=True)
    yaw_w = weighted_rms_lateral(t, sim.output(yaw), periodic=True)
    forces = np.column_stack([sim.output(f"damper:{s}") for s in case.model.control_names])
    w = COMFORT_WEIGHTS
    expected = (T * (w["lateral"] * np.mean(a_w ** 2) + w["yaw"] * yaw_w ** 2)
                + w["force"] * np.sum(trapezoid(forces ** 2, t, axis=0)))
    errors = []
    for nt in (51, 101):
        sol = dtqp.solve(PlantProblem(StudyConfig.steady_state(index="comfort", nt=nt), "passive",
                                      SECONDARY)(THETA_REF)[0], nt=nt, defects="TR", quadrature="CTR")
        assert sol.success
        errors.append(sol.objective / expected - 1)
    assert abs(errors[1]) < 2e-3
    assert 3.5 < errors[0] / errors[1] < 4.5                                  # second order in h


@pytest.mark.parametrize("warmup", [0.0, 0.1])
def test_nested_envelope_gradient_with_the_comfort_index_matches_finite_differences(warmup):
    cfg = StudyConfig(nt=41, horizon=0.4, index="comfort", warmup=warmup)
    case = PlantProblem(cfg, "active", SECONDARY)
    inner = dtqp.codesign.NestedCodesign(case, THETA_REF, {"nt": cfg.nt, "defects": "TR", "quadrature": "CTR"})
    _, grad, _ = inner.evaluate(THETA_REF)
    for i in range(3):
        step = 1e-3 * THETA_REF[i]
        up, down = THETA_REF.copy(), THETA_REF.copy()
        up[i] += step
        down[i] -= step
        fd = (inner.evaluate(up, gradient=False)[0] - inner.evaluate(down, gradient=False)[0]) / (2 * step)
        assert grad[i] == pytest.approx(fd, rel=1e-5), i


@pytest.mark.parametrize("device", ["active", "damper"])
def test_nlp_with_the_comfort_index_is_the_lq_problem_at_the_same_plant_and_controls(device):
    """S1 simultaneous at the S4 solution and S2 (c = c_sy, the passive dampers) at the S5 solution: the same
    objective and dynamics as the LQ problem, and the NLP's plant Jacobian is the LQ problem's dA ξ."""
    cfg = StudyConfig.steady_state(nt=41, index="comfort")
    lq = PlantProblem(cfg, "active" if device == "active" else "passive", SECONDARY)
    problem, derivatives = lq(THETA_REF)
    sol = dtqp.solve(problem, nt=cfg.nt, defects="TR", quadrature="CTR")
    nlp = SimultaneousProblem(cfg, SECONDARY, THETA_REF, STIFFNESS_BOUNDS, device)
    c_sy = lq.model.vehicle.suspension.c_sy
    U = sol.U if device == "active" else np.full((sol.t.size, 4), c_sy)
    P = np.ones(3)
    assert trapezoid(nlp.L(sol.t, sol.X, U, P), sol.t) == pytest.approx(sol.objective, rel=1e-12)
    xdot = sol.X @ problem.A.value.T + problem.d(sol.t)[:, :, 0]
    if device == "active":
        xdot = xdot + sol.U @ problem.B.value.T
    np.testing.assert_allclose(nlp.f(sol.t, sol.X, U, P), xdot, rtol=0, atol=1e-10 * np.abs(xdot).max())
    if device == "active":
        fp = nlp.jac(sol.t, sol.X, U, P)[2]
        dA_X = np.stack([sol.X @ (np.asarray(d.A) * s).T for d, s in zip(derivatives, THETA_REF)], axis=2)
        np.testing.assert_allclose(fp, dA_X, rtol=0, atol=1e-12 * np.abs(dA_X).max())


@pytest.mark.parametrize("device", ["active", "mr"])
def test_nlp_derivatives_with_comfort_index_and_warmup_match_finite_differences(device):
    """The objective gradient and Lagrangian Hessian of the transcribed NLP (comfort index, warmup window) against
    central differences: the windows enter L, its gradient and its Hessian alike."""
    cfg = StudyConfig(nt=6, horizon=0.05, index="comfort", warmup=0.02)
    case = (MRProblem(cfg, SECONDARY, [1e8, 1e8, 1e5]) if device == "mr"
            else SimultaneousProblem(cfg, SECONDARY, [1e8, 1e8, 1e5], STIFFNESS_BOUNDS, device))
    tr = NLPTranscription(case.problem(), cfg.nt, "TR", "CTR")
    rng = np.random.default_rng(5)
    U, X, _, _ = tr.layout.unpack(tr.initial_point())
    X = 1e-3 * rng.normal(size=X.shape)
    if device == "mr":
        X[:, case.nx + 8:] = rng.uniform(0.0, 2.0, size=(X.shape[0], 4))
    z = tr.layout.pack({"active": 1e3, "mr": 1.0}[device] * np.abs(rng.normal(size=U.shape)), X,
                       np.array([1.0, 0.7, 3.0]))
    size = np.abs(z) + 1e-3
    g = tr.gradient(z)
    H = tr.lagrangian_hessian(z, 1.0, np.zeros(tr.n_defects)).toarray()
    fd_g, fd_H = np.zeros_like(g), np.zeros_like(H)
    for j in range(tr.n):
        e = np.zeros(tr.n)
        e[j] = 1e-6 * size[j]
        fd_g[j] = (tr.objective(z + e) - tr.objective(z - e)) / (2 * e[j])
        fd_H[:, j] = (tr.gradient(z + e) - tr.gradient(z - e)) / (2 * e[j])
    np.testing.assert_allclose(g * size, fd_g * size, rtol=0, atol=1e-6 * np.max(np.abs(fd_g * size)))
    Dm = np.diag(size)
    ref = 0.5 * (fd_H + fd_H.T)
    assert np.max(np.abs(Dm @ (H - ref) @ Dm)) <= 1e-6 * np.max(np.abs(Dm @ ref @ Dm))
    if device == "active":  # before the window only the slot forces (the actuators' effort) count
        t = np.linspace(0.0, cfg.horizon, cfg.nt)
        U = tr.layout.unpack(z)[0]
        L = case.L(t, X, U, np.ones(3))
        np.testing.assert_allclose(L[:2], COMFORT_WEIGHTS["force"] * np.sum(U[:2] ** 2, axis=1), rtol=1e-12)
        assert np.all(L[2:] > COMFORT_WEIGHTS["force"] * np.sum(U[2:] ** 2, axis=1))


@pytest.mark.parametrize("kwargs, match", [
    ({"index": "jerk"}, r"index must be one of thesis, 4.2a, 4.1a, comfort; got 'jerk'"),
    ({"index": "4.1a"}, r"index '4.1a' is the index of the 7-DOF bogie; got model '17dof'"),
    ({"index": "4.2a", "model": "7dof"}, r"index '4.2a' is the index of the 17-DOF car; got model '7dof'"),
])
def test_index_option_is_validated(kwargs, match):
    with pytest.raises(RailModelsError, match=match):
        StudyConfig(**kwargs)


def test_index_names_resolve_per_model():
    assert StudyConfig().index_name == "4.2a" and StudyConfig(model="7dof").index_name == "4.1a"
    assert StudyConfig(index="4.2a").index_name == "4.2a" and StudyConfig(index="comfort").index_name == "comfort"
    assert StudyConfig(index="comfort").describe()["index"] == "comfort"
