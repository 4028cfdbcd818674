"""Multiphase problems: linkage (state jump, shared parameter, interior point), splits, loading, errors."""
from __future__ import annotations

import json

import numpy as np
import pytest

import dtqp
from dtqp.multiphase import MultiphaseProblem, Phase


def _integrator(t0, tf, bounds=(), G=None, n_params=None, lagrange=()):
    """x' = u (+ G p) on [t0, tf] with cost ∫ u² (+ extra terms)."""
    return dtqp.LQProblem(t0, tf, A=[[0.0]], B=[[1.0]], G=G, n_params=n_params,
                          lagrange=[("u", "u", [[1.0]]), *lagrange], bounds=list(bounds))


def _link(phase, left, right, b, kind="eq"):
    return {"phase": phase, "type": kind, "b": b, "terms_left": [{"var": v, "coef": c} for v, c in left],
            "terms_right": [{"var": v, "coef": c} for v, c in right]}


def _jump_problem(kind="eq"):
    """x(0) = 0, x(2) = 1, a jump x0⁽¹⁾ − xf⁽⁰⁾ = 0.5 (or ≤ 0.5): each phase moves 0.25, J = 2 · 0.25²."""
    return MultiphaseProblem([_integrator(0, 1, [("x0", [0], [0])]), _integrator(1, 2, [("xf", [1], [1])])],
                             [_link(0, [("xf", [[-1.0]])], [("x0", [[1.0]])], [0.5], kind)])


@pytest.mark.parametrize("kind", ["eq", "ineq"])
def test_state_jump(kind):
    sol = dtqp.solve(_jump_problem(kind), nt=11)
    tol = 1e-12 if kind == "eq" else 1e-7  # kkt solve vs interior point
    assert sol.certificate.certified
    assert sol.objective == pytest.approx(0.125, abs=tol)
    first, second = sol.phases
    assert second.X[0, 0] - first.X[-1, 0] == pytest.approx(0.5, abs=tol)
    assert first.objective + second.objective == pytest.approx(sol.objective, abs=1e-14)
    assert sol.X.shape == (22, 1) and sol.t.shape == (22,) and sol.t[10] == sol.t[11] == 1.0
    y = sol.multipliers.equality.get("linkage[0]", sol.multipliers.inequality.get("linkage[0]"))
    assert abs(y[0]) == pytest.approx(0.5, rel=1e-6)  # J(jump) = (1 − jump)²/2: |dJ/d jump| = 0.5
    if kind == "ineq":
        assert y[0] > 0  # the jump bound is active


def test_shared_parameter():
    """x' = p + u, then x' = 2p + u, cost ∫u² + p² per phase, x(0) = 0, x(2) = 1, p shared: J = 2/13."""
    phases = [_integrator(0, 1, [("x0", [0], [0])], G=[[1.0]], n_params=1, lagrange=[("p", "p", [[1.0]])]),
              _integrator(1, 2, [("xf", [1], [1])], G=[[2.0]], n_params=1, lagrange=[("p", "p", [[1.0]])])]
    continuity = _link(0, [("xf", [[-1.0]])], [("x0", [[1.0]])], [0.0])
    shared = _link(0, [("p", [[-1.0]])], [("p", [[1.0]])], [0.0])
    sol = dtqp.solve(MultiphaseProblem(phases, [continuity, shared]), nt=6)
    assert sol.certificate.certified
    assert sol.objective == pytest.approx(2 / 13, abs=1e-12)
    np.testing.assert_allclose(sol.P, [3 / 13, 3 / 13], atol=1e-12)
    # without sharing, each phase picks its own parameter and the optimum is lower
    free = dtqp.solve(MultiphaseProblem(phases, [continuity]), nt=6)
    assert free.objective < sol.objective - 1e-3


def test_interior_point_constraint():
    """x(0) = x(2) = 0 and x(1) = 1 (the first phase's final-state bound): J = 1 + 1."""
    phases = [_integrator(0, 1, [("x0", [0], [0]), ("xf", [1], [1])]), _integrator(1, 2, [("xf", [0], [0])])]
    sol = dtqp.solve(MultiphaseProblem(phases, [_link(0, [("xf", [[-1.0]])], [("x0", [[1.0]])], [0.0])]),
                     nt=9, defects="HS")
    assert sol.certificate.certified
    assert sol.objective == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(sol.phases[1].U, -1.0, atol=1e-10)


def test_phases_of_different_dimensions_and_methods():
    """x' = u to x(1) = a, then a double integrator (a, 0) → (1, 0) in 1 s: J = a² + 12 (1 − a)², min 12/13."""
    second = dtqp.LQProblem(1, 2, A=[[0, 1], [0, 0]], B=[[0], [1]], lagrange=[("u", "u", [[1.0]])],
                            bounds=[("x0", [None, 0], [None, 0]), ("xf", [1, 0], [1, 0])])
    link = _link(0, [("xf", [[-1.0]])], [("x0", [[1.0, 0.0]])], [0.0])
    problem = MultiphaseProblem([Phase(_integrator(0, 1, [("x0", [0], [0])]), nt=5, defects="TR"),
                                 Phase(second, nt=9, defects="HS")], [link])
    sol = dtqp.solve(problem)
    assert sol.certificate.certified and sol.objective == pytest.approx(12 / 13, abs=1e-12)
    assert sol.X.shape == (0, 0) and sol.multipliers.defects.shape == (0, 0)  # no concatenated view
    assert sol.phases[0].X[-1, 0] == pytest.approx(12 / 13, abs=1e-12) and sol.phases[1].X.shape == (9, 2)
    assert sol.method["defects"] == "trapezoidal | hermite-simpson"
    with pytest.raises(dtqp.ValidationError, match="scaling.x needs x variables to scale; got a problem without"):
        dtqp.solve(problem, scaling=dtqp.Scaling(x=2.0))
    scaled = dtqp.solve(problem, scaling=dtqp.Scaling(u=2.0))  # equal control dimensions: scaled as one block
    assert scaled.objective == pytest.approx(12 / 13, abs=1e-12)


@pytest.mark.parametrize("defects, tol", [("TR", 1e-4), ("PS", 1e-12)])
def test_multiphase_convex_only_on_the_feasible_subspace(defects, tol):
    """∫ x u + u² over two linked phases of x' = u, x(0) = 1: indefinite stage blocks, reduced Hessian of the
    stacked QP convex; J = (x(2)² − 1)/2 + (x(2) − 1)²/2 is least at x(2) = 1/2, J = −1/4."""
    def phase(t0, tf, bounds):
        return dtqp.LQProblem(t0, tf, A=[[0.0]], B=[[1.0]], lagrange=[("x", "u", [[1.0]]), ("u", "u", [[1.0]])],
                              bounds=bounds)
    link = _link(0, [("xf", [[-1.0]])], [("x0", [[1.0]])], [0.0])
    sol = dtqp.solve(MultiphaseProblem([phase(0, 1, [("x0", [1], [1])]), phase(1, 2, [])], [link]), nt=9,
                     defects=defects)
    assert sol.certificate.convexity.method.startswith("reduced Hessian") and sol.certificate.certified
    assert sol.objective == pytest.approx(-0.25, abs=tol)


def _springs(k0, k1):
    """A spring-mass (stiffness k0, then k1) driven over two phases, x continuous, an input bound active."""
    def phase(t0, tf, k, bounds):
        return dtqp.LQProblem(t0, tf, A=[[0, 1], [-k, -0.4]], B=[[0], [1]],
                              lagrange=[("x", "x", np.diag([10.0, 1.0])), ("u", "u", [[0.1]])],
                              bounds=[("u", [-0.3], [0.3]), *bounds])
    link = _link(0, [("xf", -np.eye(2))], [("x0", np.eye(2))], np.zeros(2))
    return MultiphaseProblem([phase(0, 1, k0, [("x0", [0.1, 0], [0.1, 0])]), phase(1, 2.5, k1, [])], [link])


def test_envelope_gradient_through_the_phases():
    """dV/dk for k in both phases and in the second only, against central differences."""
    dA = dtqp.ProblemDerivative(A=[[0, 0], [-1, 0]])
    tr = dtqp.MultiphaseTranscription(_springs(1.0, 1.0), nt=31, defects="HS")
    sol = dtqp.solve(tr)
    grad = dtqp.objective_gradient(tr, sol, [{0: dA, 1: dA}, {1: dA}])
    step = 1e-6
    value = (lambda k0, k1: dtqp.solve(_springs(k0, k1), nt=31, defects="HS").objective)
    fd_both = (value(1 + step, 1 + step) - value(1 - step, 1 - step)) / (2 * step)
    fd_second = (value(1.0, 1 + step) - value(1.0, 1 - step)) / (2 * step)
    np.testing.assert_allclose(grad, [fd_both, fd_second], rtol=1e-5)
    with pytest.raises(dtqp.ValidationError, match=r"derivatives\[0\] must be a dict \{phase index"):
        dtqp.objective_gradient(tr, sol, [dA])



def test_update_reuses_the_phase_patterns_and_matches_a_fresh_transcription():
    tr = dtqp.MultiphaseTranscription(_springs(1.0, 1.0), nt=31, defects="HS")
    first = dtqp.solve(tr)
    patterns = [dict(ph._patterns) for ph in tr.phases]
    qp = tr.update(_springs(2.0, 0.5))
    assert qp is tr.qp and tr.problem.phases[0].problem.A.value[1, 0] == -2.0
    assert all(ph._patterns[key] is pat[key] for ph, pat in zip(tr.phases, patterns) for key in pat)
    again = dtqp.solve(tr)
    fresh = dtqp.solve(dtqp.MultiphaseTranscription(_springs(2.0, 0.5), nt=31, defects="HS"))
    assert again.certificate.certified and abs(again.objective - first.objective) > 1e-3
    assert again.objective == pytest.approx(fresh.objective, rel=1e-10)
    np.testing.assert_allclose(again.z, fresh.z, atol=1e-9)
    with pytest.raises(dtqp.ValidationError, match="update needs 2 phases"):
        tr.update(MultiphaseProblem([*_springs(1.0, 1.0).phases, _springs(1.0, 1.0).phases[1]]))
    with pytest.raises(dtqp.ValidationError, match=r"update needs the same linkage \(phase, kind, rows\)"):
        tr.update(MultiphaseProblem(_springs(1.0, 1.0).phases))
    with pytest.raises(dtqp.ValidationError, match="phase 1: update needs the same dimensions"):
        bad = _springs(1.0, 1.0)
        tr.update(MultiphaseProblem([bad.phases[0], bad.phases[1].problem.replace(tf=3.0)], bad.linkage))

def _split(problem, cut):
    """The problem on [t0, cut] and [cut, tf], its initial bounds in the first, final ones in the second."""
    first = problem.replace(tf=cut, bounds=[b for b in problem.bounds if b.var not in ("xf", "uf")],
                            mayer=[m for m in problem.mayer if "xf" not in (m.left, m.right)])
    second = problem.replace(t0=cut, bounds=[b for b in problem.bounds if b.var not in ("x0", "u0")],
                             mayer=[m for m in problem.mayer if "x0" not in (m.left, m.right)])
    nx, nu = problem.n_states, problem.n_controls
    links = [_link(0, [("xf", -np.eye(nx))], [("x0", np.eye(nx))], np.zeros(nx))]
    return first, second, links, nu


@pytest.mark.parametrize("case", ["bryson-denham", "lqr-scalar"])
def test_split_trapezoid_equals_single_phase(peer_case_dir, case):
    """TR on one mesh = TR on the two halves with x and u continuity (the same discrete QP)."""
    problem = dtqp.load_problem(peer_case_dir / f"{case}.json")
    first, second, links, nu = _split(problem, 0.4 * problem.tf)
    links.append(_link(0, [("uf", -np.eye(nu))], [("u0", np.eye(nu))], np.zeros(nu)))
    single = dtqp.solve(problem, nt=101)
    multi = dtqp.solve(MultiphaseProblem([Phase(first, nt=41), Phase(second, nt=61)], links))
    assert multi.certificate.certified
    assert multi.objective == pytest.approx(single.objective, rel=1e-10)


def test_split_pseudospectral_reaches_the_single_phase_optimum(peer_case_dir):
    problem = dtqp.load_problem(peer_case_dir / "jaddu-shimemura-0.json")
    first, second, links, _ = _split(problem, 0.3)
    sol = dtqp.solve(MultiphaseProblem([first, Phase(second, mesh="CGL")], links), nt=18, defects="PS")
    assert sol.method["quadrature"] == "gauss-lobatto | clenshaw-curtis"
    assert sol.objective == pytest.approx(problem.metadata["reference"]["objective"], rel=1e-7)


def test_load_problem_reads_phases_and_linkage(peer_case_dir, tmp_path):
    problem = dtqp.load_problem(peer_case_dir / "lqr-scalar.json")
    first, second, links, _ = _split(problem, 0.5)
    data = {"schema": "peer-case/v1", "name": "lqr-scalar split", "reference": {"objective": 1.0},
            "phases": [{k: v for k, v in dtqp.to_dict(p).items() if k not in ("schema", "name", "reference")}
                       for p in (first, second)],
            "linkage": [{**link, "terms_left": [{"var": "xf", "coef": [[-1.0]]}],
                         "terms_right": [{"var": "x0", "coef": [[1.0]]}], "b": [0.0]} for link in links]}
    path = tmp_path / "split.json"
    path.write_text(json.dumps(data))
    loaded = dtqp.load_problem(path)
    assert isinstance(loaded, MultiphaseProblem) and len(loaded.phases) == 2
    assert loaded.metadata["reference"] == {"objective": 1.0}
    sol = dtqp.solve(loaded, nt=20, defects="PS")
    assert sol.objective == pytest.approx(problem.metadata["reference"]["objective"], rel=1e-10)


def test_save_and_load_round_trip(tmp_path):
    problem = _jump_problem("ineq")
    dtqp.save(problem, tmp_path / "jump.json")
    loaded = dtqp.load_problem(tmp_path / "jump.json")
    assert dtqp.to_dict(loaded) == dtqp.to_dict(problem)
    assert dtqp.solve(loaded, nt=11).objective == pytest.approx(0.125, abs=1e-7)


def test_multiphase_errors():
    a, b = _integrator(0, 1), _integrator(1, 2)
    with pytest.raises(dtqp.ValidationError, match="phases must hold at least two phases; got 1"):
        MultiphaseProblem([a])
    with pytest.raises(dtqp.ValidationError, match=r"phases\[1\] must be a Phase or an LQProblem; got str"):
        MultiphaseProblem([a, "b"])
    with pytest.raises(dtqp.ValidationError, match=r"linkage\[0\].phase must be an integer in \[0, 0\]"):
        MultiphaseProblem([a, b], [_link(1, [("xf", [[1.0]])], [], [0.0])])
    with pytest.raises(dtqp.ValidationError, match=r"linkage\[0\].type must be 'eq' or 'ineq'; got 'le'"):
        MultiphaseProblem([a, b], [_link(0, [("xf", [[1.0]])], [], [0.0], kind="le")])
    with pytest.raises(dtqp.ValidationError, match=r"terms_left\[0\].var must be one of \['xf', 'uf', 'p'\]"):
        MultiphaseProblem([a, b], [_link(0, [("x0", [[1.0]])], [], [0.0])])
    with pytest.raises(dtqp.ValidationError, match=r"terms_right\[0\].coef must have shape \(1, 1\); got \(1, 2\)"):
        MultiphaseProblem([a, b], [_link(0, [("xf", [[1.0]])], [("x0", [[1.0, 2.0]])], [0.0])])
    with pytest.raises(dtqp.ValidationError, match=r"linkage\[0\].b must have 1 entries; got 2"):
        MultiphaseProblem([a, b], [_link(0, [("xf", [[1.0]])], [], [0.0, 1.0])])
    with pytest.raises(dtqp.ValidationError, match=r"linkage\[0\] may have keys phase, type, terms_left"):
        MultiphaseProblem([a, b], [{"phase": 0, "terms": []}])
    with pytest.raises(dtqp.ValidationError, match="a multiphase file keeps"):
        dtqp.load_problem({"phases": [dtqp.to_dict(a), dtqp.to_dict(b)], "t0": 0})
