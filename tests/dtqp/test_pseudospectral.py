"""Pseudospectral (PS) defects: differentiation matrices, assembly, spectral convergence on the peer cases."""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from dtqp.mesh import cgl_nodes, differentiation_matrix, lgl_nodes

SMOOTH_CASES = ["lqr-scalar", "hager-1", "jaddu-shimemura-0", "anderson-moore-64"]


def _perturbed_equidistant(n):
    return np.sort(np.r_[-1, 1, np.linspace(-0.9, 0.9, n - 2) + 0.01 * np.sin(np.arange(n - 2))])


@pytest.mark.parametrize("nodes", [lgl_nodes, cgl_nodes, _perturbed_equidistant])
@pytest.mark.parametrize("n", [2, 5, 16, 40])
def test_differentiation_matrix_exact_on_polynomials(nodes, n):
    tau = nodes(n)
    D = differentiation_matrix(tau)
    tol = 8 * n * np.finfo(float).eps * np.max(np.abs(D))  # rounding of n products of size max|D|
    for k in range(n):
        p = np.polynomial.Chebyshev.basis(k)  # well-conditioned basis of degree k < n (|p| ≤ 1 on [-1, 1])
        np.testing.assert_allclose(D @ p(tau), p.deriv()(tau), atol=tol)
    np.testing.assert_allclose(D @ np.ones(n), 0, atol=tol)


def test_ps_defects_match_a_dense_reference(rng):
    nx, nu, n_p, nt = 2, 1, 1, 9
    A0, B0, G0 = rng.normal(size=(nx, nx)), rng.normal(size=(nx, nu)), rng.normal(size=(nx, n_p))
    prob = dtqp.LQProblem(1.0, 3.0, A=lambda t: A0 * np.cos(t)[:, None, None], B=B0, G=G0,
                          d=lambda t: np.sin(t)[:, None, None] * np.ones((nx, 1)),
                          lagrange=[("u", "u", np.eye(nu)), ("x", "x", np.eye(nx))], n_params=n_p)
    tr = dtqp.transcribe(prob, nt=nt, defects="PS")
    assert tr.quadrature.name == "gauss-lobatto" and tr.qp.structure is None
    z = rng.normal(size=tr.qp.n)
    U, X, P, _ = tr.layout.unpack(z)
    tau = 2 * (tr.t - 1.0) / 2.0 - 1.0
    D = differentiation_matrix(tau)
    F = np.einsum("sij,sj->si", prob.A(tr.t), X) + U @ B0.T + G0 @ P + prob.d(tr.t)[:, :, 0]
    expected = (D @ X - 1.0 * F).ravel()
    np.testing.assert_allclose((tr.qp.Aeq @ z - tr.qp.beq)[tr.qp.eq_groups["defects"]], expected, atol=1e-12)
    assert tr.qp.Aeq[tr.qp.eq_groups["defects"]].nnz == nt * nt * nx + nt * nx * (nx - 1) + nt * nx * (nu + n_p)


def _errors(problem, nts, mesh):
    ref = problem.metadata["reference"]["objective"]
    out = []
    for n in nts:
        sol = dtqp.solve(problem, nt=n, defects="PS", mesh=mesh)
        assert sol.certificate.certified
        out.append(abs(sol.objective - ref) / abs(ref))
    return np.array(out)


@pytest.mark.parametrize("case, nts, slope", [("jaddu-shimemura-0", [5, 8, 11, 14, 17], -0.8),
                                              ("anderson-moore-64", [5, 8, 11, 14], -0.8)])
def test_spectral_convergence_lgl(peer_case_dir, case, nts, slope):
    """log10(error) falls linearly in nt (spectral): fitted slope per node on the semi-log scale."""
    err = _errors(dtqp.load_problem(peer_case_dir / f"{case}.json"), nts, "LGL")
    fitted = np.polyfit(nts, np.log10(err), 1)[0]
    assert fitted < slope
    assert err[-1] < 1e-10


@pytest.mark.parametrize("case", SMOOTH_CASES)
def test_ps_reaches_the_reference_with_few_points(peer_case_dir, case):
    problem = dtqp.load_problem(peer_case_dir / f"{case}.json")
    assert _errors(problem, [20], "LGL")[0] < 1e-10
    assert _errors(problem, [30], "CGL")[0] < 1e-6  # Clenshaw–Curtis: slower, still geometric


def test_ps_certifies_a_cross_term_on_the_feasible_subspace():
    """∫ u·x + u² with x' = u: indefinite stage blocks, convex on the defect null space (all nodes determined)."""
    prob = dtqp.LQProblem(0, 1, A=[[0.0]], B=[[1.0]], lagrange=[("x", "u", [[1.0]]), ("u", "u", [[1.0]])],
                          bounds=[("x0", [1.0], [1.0])])
    sol = dtqp.solve(prob, nt=8, defects="PS")
    assert sol.certificate.convexity.method.startswith("reduced Hessian")
    assert sol.certificate.certified
    assert sol.objective == pytest.approx(-1 / 6, abs=1e-12)


def test_stage_backend_declines_ps(peer_case_dir):
    problem = dtqp.load_problem(peer_case_dir / "lqr-scalar.json")
    tr = dtqp.transcribe(problem, nt=12, defects="PS", mesh="CGL")
    assert tr.quadrature.name == "clenshaw-curtis"
    assert dtqp.default_solver(tr) != "riccati"
    sol = dtqp.solve(tr, solver="riccati")
    assert "riccati cannot take this QP" in sol.message and sol.certificate.certified


def test_ps_quadrature_must_match_the_mesh(peer_case_dir):
    problem = dtqp.load_problem(peer_case_dir / "lqr-scalar.json")
    with pytest.raises(dtqp.ValidationError, match="must be used on the LGL mesh"):
        dtqp.transcribe(problem, nt=10, defects="PS", mesh="CGL", quadrature="G")


# -- multi-interval PS (PS-MI) -----------------------------------------------------------------------
def test_ps_mi_with_one_interval_is_ps(peer_case_dir):
    problem = dtqp.load_problem(peer_case_dir / "jaddu-shimemura-0.json")
    one = dtqp.solve(problem, nt=5, defects="PS-MI")
    assert one.method["quadrature"] == "composite-gauss-lobatto"
    assert one.objective == pytest.approx(dtqp.solve(problem, nt=5, defects="PS").objective, rel=1e-13)


def test_ps_mi_converges_at_high_order_on_any_breakpoints(peer_case_dir):
    problem = dtqp.load_problem(peer_case_dir / "anderson-moore-64.json")
    ref = problem.metadata["reference"]["objective"]
    intervals = [2, 4, 8]
    err = [abs(dtqp.solve(problem, nt=1 + 4 * k, defects="PS-MI").objective - ref) / ref for k in intervals]
    order = -np.polyfit(np.log(intervals), np.log(err), 1)[0]
    assert order > 6  # degree-4 polynomials per interval
    breaks = np.r_[0, np.cumsum(np.linspace(1, 2, 8))]
    mesh = dtqp.mesh.multi_interval_lgl(breaks / breaks[-1] * problem.tf, points=6)
    sol = dtqp.solve(problem, nt=None, defects="PS-MI", mesh=mesh)
    assert sol.certificate.certified and abs(sol.objective - ref) / ref < 1e-9


def test_ps_mi_composite_quadrature_exact_per_interval():
    mesh = dtqp.mesh.multi_interval_lgl([0.0, 0.3, 1.0, 1.2], points=4)
    w, _ = dtqp.quadrature.quadrature("G-MI").weights(mesh)
    # a continuous piecewise polynomial of degree 2·4 − 3 = 5 with a kink at every breakpoint
    P = np.polynomial.Polynomial
    pieces = [(0.0, 0.3, P([0, 0, 0, 0, 0, 1.0])), (0.3, 1.0, P([0, 0, 0, 0, 0, 1.0]) + 3 * P([-0.3, 1]) ** 4)]
    pieces.append((1.0, 1.2, pieces[1][2](1.0) + P([-1, 1]) ** 5 - 2 * P([-1, 1]) ** 2))
    f = np.select([mesh <= b for _, b, _ in pieces], [p(mesh) for _, _, p in pieces])
    exact = sum(p.integ()(b) - p.integ()(a) for a, b, p in pieces)
    assert w @ f == pytest.approx(exact, rel=1e-13)
    with pytest.raises(dtqp.ValidationError, match="needs a composite LGL mesh with at least 3 points"):
        dtqp.quadrature.quadrature("G-MI").weights(np.linspace(0, 1, 6))


def test_ps_mi_certifies_a_cross_term_and_rejects_a_bad_nt():
    prob = dtqp.LQProblem(0, 1, A=[[0.0]], B=[[1.0]], lagrange=[("x", "u", [[1.0]]), ("u", "u", [[1.0]])],
                          bounds=[("x0", [1.0], [1.0])])
    sol = dtqp.solve(prob, nt=13, defects="PS-MI")
    assert sol.certificate.convexity.method.startswith("reduced Hessian") and sol.certificate.certified
    assert sol.objective == pytest.approx(-1 / 6, abs=1e-12)
    with pytest.raises(dtqp.ValidationError, match=r"nt must be 1 \+ 4·\(number of intervals\) for the LGL-MI"):
        dtqp.solve(prob, nt=12, defects="PS-MI")


def _spring(k):
    return dtqp.LQProblem(0, 2, A=[[0, 1], [-k, -0.4]], B=[[0], [1]],
                          lagrange=[("x", "x", np.diag([10.0, 1.0])), ("u", "u", [[0.1]])],
                          mayer=[("xf", "xf", np.eye(2))], bounds=[("x0", [0.1, 0], [0.1, 0]), ("u", [-0.3], [0.3])])


@pytest.mark.parametrize("defects, nt", [("PS", 16), ("PS-MI", 17), ("FO", 41)])
def test_envelope_gradient_and_orderings_for_the_new_methods(defects, nt):
    """Complex-step envelope gradients (active input bound) against central differences; both orderings agree."""
    tr = dtqp.transcribe(_spring(1.0), nt=nt, defects=defects)
    sol = dtqp.solve(tr)
    assert sol.certificate.certified
    grad = dtqp.objective_gradient(tr, sol, [dtqp.ProblemDerivative(A=[[0, 0], [-1, 0]])])[0]
    step = 1e-6
    fd = (dtqp.solve(_spring(1 + step), nt=nt, defects=defects).objective
          - dtqp.solve(_spring(1 - step), nt=nt, defects=defects).objective) / (2 * step)
    assert grad == pytest.approx(fd, rel=1e-5)
    interleaved = dtqp.solve(_spring(1.0), nt=nt, defects=defects, ordering="interleaved")
    assert interleaved.objective == pytest.approx(sol.objective, rel=1e-9)


def test_ps_costates_from_the_defect_multipliers(peer_case_dir):
    """lqr-scalar: H = 11u² + x² + λ(−x + u) gives λ = −22u; PS/LGL: λ_j = −ν_j / w_j (weights on [−1, 1])."""
    problem = dtqp.load_problem(peer_case_dir / "lqr-scalar.json")
    sol = dtqp.solve(problem, nt=12, defects="PS")
    costate = -sol.multipliers.defects[:, 0] / dtqp.mesh.lgl_weights(12)
    np.testing.assert_allclose(costate, -22 * sol.U[:, 0], rtol=1e-9)


@pytest.mark.parametrize("defects, nt, tol", [("PS", 16, 1e-12), ("PS-MI", 17, 1e-6)])
def test_polynomial_interpolation_of_ps_solutions(peer_case_dir, defects, nt, tol):
    """lqr-scalar's closed-form x(t) = Re(c3 cosh((c2 + c1 t)/√r)) between the nodes."""
    problem = dtqp.load_problem(peer_case_dir / "lqr-scalar.json")
    c = problem.metadata["reference"]["solution"]
    c2, c3 = complex(*c["c2"]), complex(*c["c3"])
    t = np.linspace(0, 1, 101)
    exact = np.real(c3 * np.cosh((c2 + c["c1"] * t) / np.sqrt(11.0)))
    sol = dtqp.solve(problem, nt=nt, defects=defects)
    X, U = sol.interpolate(t, kind="polynomial")
    assert np.max(np.abs(X[:, 0] - exact)) < tol < np.max(np.abs(sol.interpolate(t)[0][:, 0] - exact))
    assert U.shape == (101, 1)
    with pytest.raises(dtqp.ValidationError, match="kind must be 'linear', or 'polynomial' for PS and PS-MI"):
        dtqp.solve(problem, nt=11).interpolate(t, kind="polynomial")


@pytest.mark.parametrize("defects", ["PS", "PS-MI"])
def test_collocation_without_controls_is_rejected(peer_case_dir, defects):
    problem = dtqp.load_problem(peer_case_dir / "dt-qp-3.json")  # nu = 0: x' = p + d(t)
    with pytest.raises(dtqp.ValidationError, match=f"defects '{defects}' collocate the dynamics at every node"):
        dtqp.transcribe(problem, nt=9, defects=defects)
