"""Tests of the QP backends: agreement, multiplier conventions, statuses, registry, structure reuse."""
from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import dtqp
from dtqp.backends import (SolverOptions, Status, WarmStart, available_backends, backend_names, get_backend,
                           install_hint)
from dtqp.backends import _REGISTRY
from dtqp.backends._convert import cone_form, join_two_sided, split_two_sided, two_sided
from dtqp.backends.kkt_ import KKTBackend
from dtqp.backends.osqp_ import OSQPBackend
from dtqp.backends.piqp_ import PIQPBackend
from dtqp.backends.qpsolvers_ import derive_status
from dtqp.errors import NonConvexError, SolverNotInstalledError, UnknownNameError, ValidationError
from dtqp.qp import QPData
from tests.conftest import PEER_CASES

ALL = backend_names()
INSTALLED = set(available_backends())
#: Backends whose infeasible / unbounded QPs come back as SOLVER_ERROR (documented in their modules): those that
#: do not detect infeasibility and whose statuses dtqp does not verify either.
NO_INFEASIBILITY_DETECTION = {name for name, cls in _REGISTRY.items()
                              if not getattr(cls, "detects_infeasibility", True)
                              and not getattr(cls, "verifies_status", False)}
#: Backends that report an iteration limit as something other than MAX_ITERATIONS / OPTIMAL_INACCURATE.
MAX_ITER_STATUS = {name: {Status.SOLVER_ERROR} for name, cls in _REGISTRY.items()
                   if not getattr(cls, "detects_infeasibility", True)}


def backend_params() -> list:
    """Every QP backend (the linear-program backend has its own tests below)."""
    return [pytest.param(name, marks=pytest.mark.skipif(name not in INSTALLED, reason=f"{name} not installed"))
            for name in ALL if _REGISTRY[name].supports_quadratic]


def make(name: str):
    if name not in INSTALLED:
        pytest.skip(f"{name} not installed")
    return get_backend(name)


def solve(backend, qp: QPData, options: SolverOptions | None = None, warm_start: WarmStart | None = None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solvers' own "inaccurate" warnings
        return backend.solve(qp, options or SolverOptions(), warm_start)


# ------------------------------------------------------------------------------------------- problem makers
@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_qp(rng: np.random.Generator, n: int = 40, m_eq: int = 8, m_in: int = 10, bounds: bool = True) -> QPData:
    """A strictly convex QP (H = L Lᵀ + I/10), full-row-rank Aeq, inequalities and bounds, some active."""
    L = sp.random(n, n, density=0.08, random_state=rng) + sp.eye(n)
    H = sp.csc_matrix(L @ L.T + 0.1 * sp.eye(n))
    f = 3.0 * rng.standard_normal(n)
    Aeq = sp.csc_matrix(sp.random(m_eq, n, density=0.3, random_state=rng) + sp.eye(m_eq, n))
    z_feas = rng.standard_normal(n)
    Ain = sp.csc_matrix(sp.random(m_in, n, density=0.3, random_state=rng))
    if bounds:
        lb = np.where(rng.uniform(size=n) < 0.6, z_feas - rng.uniform(0.0, 0.3, n), -np.inf)
        ub = np.where(rng.uniform(size=n) < 0.6, z_feas + rng.uniform(0.0, 0.3, n), np.inf)
    else:
        lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    bineq = Ain @ z_feas + rng.uniform(0, 0.2, m_in)
    return QPData(H=H, f=f, c0=1.5, Aeq=Aeq, beq=Aeq @ z_feas, Aineq=Ain, bineq=bineq, lb=lb, ub=ub)


def equality_qp(rng: np.random.Generator, n: int = 40, m_eq: int = 12) -> QPData:
    return random_qp(rng, n=n, m_eq=m_eq, m_in=0, bounds=False)


def empty(n: int) -> tuple[sp.csc_matrix, np.ndarray]:
    return sp.csc_matrix((0, n)), np.zeros(0)


def check_kkt(qp: QPData, r, tol: float = 1e-6) -> None:
    """Stationarity of the returned multipliers, their signs and complementarity with the active bounds."""
    assert r.y_eq is not None and r.y_ineq is not None and r.mu is not None, "backend returned no multipliers"
    grad = qp.H @ r.z + qp.f
    stat = grad + qp.Aeq.T @ r.y_eq + qp.Aineq.T @ r.y_ineq + r.mu
    scale = 1.0 + max(np.abs(grad).max(), np.abs(r.mu).max(initial=0.0), np.abs(r.y_eq).max(initial=0.0))
    assert np.abs(stat).max() <= tol * scale
    mscale = 1.0 + np.abs(r.mu).max(initial=0.0) + np.abs(r.y_ineq).max(initial=0.0)
    assert r.y_ineq.min(initial=0.0) >= -tol * mscale
    slack = qp.bineq - qp.Aineq @ r.z
    assert np.all(np.abs(r.y_ineq * slack) <= 1e-5 * mscale)
    up, lo = r.mu > tol * mscale, r.mu < -tol * mscale  # μ⁺ > 0 only on active upper, μ⁻ > 0 on active lower
    assert np.allclose(r.z[up], qp.ub[up], atol=1e-5)
    assert np.allclose(r.z[lo], qp.lb[lo], atol=1e-5)


def assert_same_optimum(qp: QPData, r, ref) -> None:
    assert r.status is Status.OPTIMAL, r.message
    obj, obj_ref = qp.objective(r.z), qp.objective(ref.z)
    assert abs(obj - obj_ref) <= 1e-6 * max(1.0, abs(obj_ref))
    np.testing.assert_allclose(r.z, ref.z, atol=1e-5, rtol=0)


# --------------------------------------------------------------------------------------------- registry
def test_core_backends_registered_and_installed():
    assert {"clarabel", "osqp", "piqp", "kkt", "cvxpy", "highs", "scs", "proxqp"} <= set(ALL)
    assert {"clarabel", "osqp", "kkt", "cvxpy"} <= INSTALLED
    assert set(available_backends()) <= set(ALL)


def test_names_are_case_insensitive():
    assert get_backend("ClArAbEl").name == "clarabel"
    backend = get_backend("osqp")
    assert get_backend(backend) is backend  # an instance passes through (keeps its cache)


def test_unknown_backend_lists_registered_and_installed():
    with pytest.raises(UnknownNameError, match=r"backend must be one of the registered names \[.*'clarabel'.*\]; "
                                               r"got 'gurobbi'\. Installed: \[.*'kkt'"):
        get_backend("gurobbi")


def test_not_installed_names_package_and_extra(monkeypatch):
    monkeypatch.setattr(PIQPBackend, "available", classmethod(lambda cls: False))
    with pytest.raises(SolverNotInstalledError,
                       match=r"backend 'piqp' must have its package 'piqp' installed; it is not\. "
                             r"Install it with `pip install dtqp-railmodels\[solvers\]`"):
        get_backend("piqp")
    with pytest.raises(UnknownNameError, match=r"not installed: .*piqp \(pip install dtqp-railmodels\[solvers\]\)"):
        get_backend("nope")


def test_not_installed_qpsolvers_backend_names_solver_package(monkeypatch):
    monkeypatch.setattr(_REGISTRY["proxqp"], "available", classmethod(lambda cls: False))
    with pytest.raises(SolverNotInstalledError, match=r"backend 'proxqp' must have its package 'proxsuite' installed"
                                                      r".*`pip install proxsuite`"):
        get_backend("proxqp")


def test_install_hint_of_qpsolvers_backend():
    assert install_hint(_REGISTRY["proxqp"]) == "pip install proxsuite"
    assert install_hint(_REGISTRY["highs"]) == "pip install dtqp-railmodels[solvers]"


# ---------------------------------------------------------------------------------------- conversions
def test_two_sided_and_cone_form_round_trip(rng):
    qp = random_qp(rng, n=12, m_eq=3, m_in=4)
    qp.lb[0] = qp.ub[0] = 0.25  # a fixed variable goes to the zero cone
    ts = two_sided(qp)
    assert ts.m == 3 + 4 + int(np.sum(np.isfinite(qp.lb) | np.isfinite(qp.ub)))
    y = rng.standard_normal(ts.m)
    y_eq, lam, mu = split_two_sided(y, ts, qp.n)
    np.testing.assert_array_equal(join_two_sided(ts, y_eq, lam, mu), y)
    cf = cone_form(ts)
    assert cf.zero.size == 3 + 1
    w = np.abs(rng.standard_normal(cf.b.size))
    np.testing.assert_allclose(cf.A.T @ w, ts.A.T @ cf.two_sided_dual(w, ts.m))


def test_derive_status_from_native_text():
    assert derive_status("scs", False, "infeasible") is Status.INFEASIBLE
    assert derive_status("scs", False, "unbounded_inaccurate") is Status.UNBOUNDED
    assert derive_status("proxqp", False, "proxqp_dual_infeasible") is Status.UNBOUNDED
    assert derive_status("proxqp", False, "proxqp_max_iter_reached") is Status.MAX_ITERATIONS
    assert derive_status("scs", True, "solved_inaccurate") is Status.OPTIMAL_INACCURATE
    assert derive_status("gurobi", False, "3") is Status.INFEASIBLE
    assert derive_status("highs", False, "") is Status.SOLVER_ERROR


# ------------------------------------------------------------------------------- agreement + multipliers
@pytest.mark.parametrize("name", backend_params())
def test_inequality_qp_agrees_with_clarabel(name, rng):
    backend = make(name)
    if not backend.supports_inequalities:
        pytest.skip(f"{name} handles equality-constrained QPs only")
    qp = random_qp(rng)
    ref = solve(get_backend("clarabel"), qp)
    assert ref.status is Status.OPTIMAL
    assert np.sum(np.isclose(ref.z, qp.lb) | np.isclose(ref.z, qp.ub)) >= 2  # some bounds are active
    r = solve(backend, qp)
    assert_same_optimum(qp, r, ref)
    assert r.solve_time > 0.0
    if r.y_eq is not None:
        check_kkt(qp, r)


@pytest.mark.parametrize("name", backend_params())
def test_equality_qp_agrees_with_kkt(name, rng):
    backend = make(name)
    qp = equality_qp(rng)
    ref = solve(KKTBackend(), qp)
    assert ref.status is Status.OPTIMAL
    r = solve(backend, qp)
    assert_same_optimum(qp, r, ref)
    if r.y_eq is not None:
        check_kkt(qp, r)
        np.testing.assert_allclose(r.y_eq, ref.y_eq, atol=1e-4 * (1 + np.abs(ref.y_eq).max()))


# ------------------------------------------------------------------------------------------ statuses
def infeasible_qp(n: int = 6) -> QPData:
    """z₀ + z₁ = 10 with 0 ≤ z ≤ 1."""
    Aeq = sp.csc_matrix((np.ones(2), ([0, 0], [0, 1])), shape=(1, n))
    Ain, bin_ = empty(n)
    return QPData(H=sp.csc_matrix(sp.eye(n)), f=np.ones(n), c0=0.0, Aeq=Aeq, beq=np.array([10.0]), Aineq=Ain,
                  bineq=bin_, lb=np.zeros(n), ub=np.ones(n))


def inconsistent_equality_qp(n: int = 6) -> QPData:
    """Rank-deficient Aeq with inconsistent right-hand side: z₀ + z₁ = 1 and 2 z₀ + 2 z₁ = 3."""
    Aeq = sp.csc_matrix(np.array([[1.0, 1.0] + [0.0] * (n - 2), [2.0, 2.0] + [0.0] * (n - 2)]))
    Ain, bin_ = empty(n)
    return QPData(H=sp.csc_matrix(sp.eye(n)), f=np.ones(n), c0=0.0, Aeq=Aeq, beq=np.array([1.0, 3.0]), Aineq=Ain,
                  bineq=bin_, lb=np.full(n, -np.inf), ub=np.full(n, np.inf))


def unbounded_qp(n: int = 6, with_inequality: bool = True) -> QPData:
    """H = diag(1, ..., 1, 0) with f[-1] = 1 and z[-1] unconstrained below: the objective has no minimum."""
    H = sp.csc_matrix(sp.diags(np.r_[np.ones(n - 1), 0.0]))
    Aeq = sp.csc_matrix((np.ones(1), ([0], [0])), shape=(1, n))
    if with_inequality:
        Ain, bin_ = sp.csc_matrix((np.ones(1), ([0], [1])), shape=(1, n)), np.array([5.0])
        lb, ub = np.r_[-np.ones(n - 1), -np.inf], np.r_[np.ones(n - 1), np.inf]
    else:
        (Ain, bin_), lb, ub = empty(n), np.full(n, -np.inf), np.full(n, np.inf)
    return QPData(H=H, f=np.ones(n), c0=0.0, Aeq=Aeq, beq=np.array([0.5]), Aineq=Ain, bineq=bin_, lb=lb, ub=ub)


@pytest.mark.parametrize("name", backend_params())
def test_primal_infeasible(name):
    backend = make(name)
    if name in NO_INFEASIBILITY_DETECTION:
        pytest.skip(f"{name} does not report infeasibility (documented)")
    qp = infeasible_qp() if backend.supports_inequalities else inconsistent_equality_qp()
    r = solve(backend, qp)
    assert r.status is Status.INFEASIBLE, r.message
    assert r.z is None


@pytest.mark.parametrize("name", backend_params())
def test_unbounded(name):
    backend = make(name)
    if name in NO_INFEASIBILITY_DETECTION:
        pytest.skip(f"{name} does not report unboundedness (documented)")
    r = solve(backend, unbounded_qp(with_inequality=backend.supports_inequalities))
    assert r.status is Status.UNBOUNDED, r.message
    assert r.z is None


@pytest.mark.parametrize("name", backend_params())
def test_iteration_limit(name, rng):
    backend = make(name)
    if name == "kkt":
        pytest.skip("kkt is a direct method (no iterations to limit)")
    r = solve(backend, random_qp(rng), SolverOptions(max_iter=1))
    allowed = MAX_ITER_STATUS.get(name, {Status.MAX_ITERATIONS, Status.OPTIMAL_INACCURATE})
    assert r.status in allowed, r.message


def test_kkt_rejects_inequalities(rng):
    with pytest.raises(ValidationError, match=r"qp must be equality-constrained for the kkt backend .*got 10 "
                                              r"inequality rows.* Use a backend that handles inequalities"):
        KKTBackend().solve(random_qp(rng), SolverOptions())


def test_kkt_wrong_inertia_is_a_numerical_error_status():
    """dtqp.solve rejects non-convex problems before any backend runs, so inside the backend a wrong inertia
    can only mean a factorization that lost accuracy: a status (which triggers dtqp's fallback), not a raise."""
    if not KKTBackend.qdldl_available():
        pytest.skip("qdldl not installed (the splu path cannot check the inertia)")
    qp = unbounded_qp(with_inequality=False)
    qp.H = sp.csc_matrix(sp.diags(np.r_[np.ones(qp.n - 1), -1.0]))
    result = KKTBackend().solve(qp, SolverOptions(native={"method": "qdldl"}))
    assert result.status is Status.NUMERICAL_ERROR
    assert "H must be positive definite on the null space of Aeq" in result.message


def test_kkt_stalled_ldl_is_repeated_with_pivoting_lu(rng, monkeypatch):
    """An LDLᵀ solve (no pivoting) whose refinement stalls above tol is repeated with pivoting LU; pinned to
    qdldl the stalled residual is a numerical error, not a claim that the QP is infeasible."""
    if not KKTBackend.qdldl_available():
        pytest.skip("qdldl not installed")
    qp = equality_qp(rng)
    factor = KKTBackend._factor

    def stalled(self, K_reg, n, m, method):
        solve_reg = factor(self, K_reg, n, m, method)
        return (lambda b: np.zeros_like(b)) if method == "qdldl" else solve_reg

    monkeypatch.setattr(KKTBackend, "_factor", stalled)
    r = KKTBackend().solve(qp, SolverOptions())
    assert r.status is Status.OPTIMAL, r.message
    assert r.info["method"] == "splu" and r.info["fallback_from"][0].startswith("qdldl: relative residual")
    check_kkt(qp, r)
    pinned = KKTBackend().solve(qp, SolverOptions(native={"method": "qdldl"}))
    assert pinned.status is Status.NUMERICAL_ERROR and pinned.z is None
    assert "the refinement stalled with neither a certificate of infeasibility nor one of unboundedness" \
        in pinned.message


def test_kkt_infeasible_and_unbounded_name_their_certificates():
    r = KKTBackend().solve(inconsistent_equality_qp(), SolverOptions())
    assert r.status is Status.INFEASIBLE and "Aeq z = beq is inconsistent" in r.message, r.message
    qp = unbounded_qp(with_inequality=False)
    for case in (qp, dataclasses.replace(qp, Aeq=sp.csc_matrix((0, qp.n)), beq=np.zeros(0))):
        r = KKTBackend().solve(case, SolverOptions())
        assert r.status is Status.UNBOUNDED and "the objective has no minimum" in r.message, r.message


def test_osqp_nonconvex_raises(rng):
    qp = random_qp(rng, n=10, m_eq=2, m_in=2)
    qp.H = sp.csc_matrix(-sp.eye(qp.n))
    with pytest.raises(NonConvexError, match="H must be positive semidefinite for osqp"):
        OSQPBackend().solve(qp, SolverOptions())


def test_kkt_splu_path_matches_qdldl(rng):
    qp = equality_qp(rng)
    r_lu = KKTBackend().solve(qp, SolverOptions(native={"method": "splu"}))
    assert r_lu.status is Status.OPTIMAL
    if KKTBackend.qdldl_available():
        r_ldl = KKTBackend().solve(qp, SolverOptions(native={"method": "qdldl"}))
        np.testing.assert_allclose(r_lu.z, r_ldl.z, atol=1e-9)


@pytest.mark.parametrize("name", backend_params())
def test_unknown_native_option_rejected(name, rng):
    backend = make(name)
    qp = random_qp(rng, n=10, m_eq=2, m_in=2) if backend.supports_inequalities else equality_qp(rng, n=10, m_eq=2)
    with pytest.raises(ValidationError, match=r"options\.native must hold"):
        solve(backend, qp, SolverOptions(native={"definitely_not_an_option": 1}))


def test_piqp_time_limit_warns(rng):
    backend = make("piqp")
    with pytest.warns(UserWarning, match="the piqp backend does not support time_limit"):
        backend.solve(random_qp(rng, n=10, m_eq=2, m_in=2), SolverOptions(time_limit=5.0))


# -------------------------------------------------------------------------------- reuse and warm start
def perturbed(qp: QPData, rng: np.random.Generator) -> QPData:
    """Same sparsity pattern, new values (H stays symmetric positive definite)."""
    H = qp.H.copy()
    H.data *= 1.5
    Aeq, Ain = qp.Aeq.copy(), qp.Aineq.copy()
    Aeq.data *= rng.uniform(0.8, 1.2, Aeq.nnz)
    Ain.data *= 1.1
    return QPData(H=H, f=qp.f + rng.standard_normal(qp.n), c0=qp.c0, Aeq=Aeq, beq=qp.beq * 0.9, Aineq=Ain,
                  bineq=qp.bineq + 0.05, lb=qp.lb - 0.05, ub=qp.ub + 0.05)


@pytest.mark.parametrize("name", ["osqp", "piqp", "clarabel"])
def test_structure_reuse_updates_cached_solver(name, rng):
    backend = make(name)
    qp1 = random_qp(rng)
    qp2 = perturbed(qp1, rng)
    solve(backend, qp1)
    cached = backend.cache.solver
    r2 = solve(backend, qp2)
    assert (backend.cache.setups, backend.cache.updates) == (1, 1)
    assert backend.cache.solver is cached  # the native object was updated, not rebuilt
    assert "updated cached setup" in r2.message
    ref = solve(get_backend("clarabel"), qp2)
    assert ref.message.endswith(f"{ref.info.status}")  # a fresh instance: no cached setup
    assert_same_optimum(qp2, r2, ref)
    check_kkt(qp2, r2)
    solve(backend, random_qp(rng, n=30))  # new pattern: a fresh setup
    assert (backend.cache.setups, backend.cache.updates) == (2, 1)
    solve(backend, qp2, SolverOptions(tol=1e-7))  # new settings: a fresh setup
    assert backend.cache.setups == 3


def test_kkt_structure_reuse(rng):
    if not KKTBackend.qdldl_available():
        pytest.skip("qdldl not installed (splu path has no symbolic reuse)")
    backend = KKTBackend()
    qp1 = equality_qp(rng)
    qp2 = perturbed(qp1, rng)
    solve(backend, qp1)
    cached = backend._solver
    r2 = solve(backend, qp2)
    assert (backend.factorizations, backend.reuses) == (1, 1)
    assert backend._solver is cached and r2.info["reused"]
    assert_same_optimum(qp2, r2, solve(KKTBackend(), qp2))
    ref = solve(get_backend("clarabel"), qp2)
    np.testing.assert_allclose(r2.z, ref.z, atol=1e-6)
    check_kkt(qp2, r2)


@pytest.mark.parametrize("name", backend_params())
def test_warm_start_accepted(name, rng):
    backend = make(name)
    qp = random_qp(rng) if backend.supports_inequalities else equality_qp(rng)
    first = solve(backend, qp)
    assert first.status.is_optimal, first.message
    ws = WarmStart(z=first.z, y_eq=first.y_eq, y_ineq=first.y_ineq, mu=first.mu)
    second = solve(type(backend)(), qp, warm_start=ws)
    assert second.status.is_optimal, second.message
    np.testing.assert_allclose(second.z, first.z, atol=1e-5)
    if name == "osqp":
        assert second.iterations <= first.iterations


# ------------------------------------------------------------------------------ linear programs: linprog
def random_lp(rng: np.random.Generator, n: int = 30, m_eq: int = 6, m_in: int = 12) -> QPData:
    """A bounded, feasible LP (H = 0) with equality rows, inequality rows and box bounds, several active."""
    qp = random_qp(rng, n, m_eq, m_in)
    return QPData(H=sp.csc_matrix((n, n)), f=qp.f, c0=0.5, Aeq=qp.Aeq, beq=qp.beq, Aineq=qp.Aineq,
                  bineq=qp.bineq, lb=np.full(n, -2.0), ub=np.full(n, 3.0))


def test_linprog_agrees_with_clarabel_and_its_multipliers_are_kkt(rng):
    lp = random_lp(rng)
    r = solve(get_backend("linprog"), lp)
    ref = solve(get_backend("clarabel"), lp, SolverOptions(tol=1e-10))
    assert r.status is Status.OPTIMAL and ref.status is Status.OPTIMAL
    assert lp.objective(r.z) == pytest.approx(lp.objective(ref.z), rel=1e-8, abs=1e-8)
    check_kkt(lp, r, tol=1e-9)  # y = -eqlin, λ = -ineqlin, μ = -(upper + lower) marginals
    assert np.sum((r.z == lp.lb) | (r.z == lp.ub)) >= 2  # a vertex: bounds active exactly


def test_linprog_statuses_and_errors(rng):
    backend = get_backend("linprog")
    n = 6
    Ain, bin_ = empty(n)
    infeasible = QPData(H=sp.csc_matrix((n, n)), f=np.ones(n), c0=0.0, Aeq=infeasible_qp(n).Aeq,
                        beq=np.array([10.0]), Aineq=Ain, bineq=bin_, lb=np.zeros(n), ub=np.ones(n))
    assert solve(backend, infeasible).status is Status.INFEASIBLE
    unbounded = QPData(H=sp.csc_matrix((n, n)), f=-np.ones(n), c0=0.0, Aeq=Ain, beq=bin_, Aineq=Ain, bineq=bin_,
                       lb=np.zeros(n), ub=np.full(n, np.inf))
    assert solve(backend, unbounded).status is Status.UNBOUNDED
    assert solve(backend, random_lp(rng), SolverOptions(max_iter=1)).status is Status.MAX_ITERATIONS
    with pytest.raises(ValidationError, match=r"linprog solves linear programs only \(H = 0\); got a Hessian"):
        backend.solve(random_qp(rng), SolverOptions())
    with pytest.raises(ValidationError, match="options.native must hold linprog settings only; got unknown"):
        backend.solve(random_lp(rng), SolverOptions(native={"no_such_option": 1}))


def test_linear_programs_default_to_linprog():
    """The LP peer case: TR/CTR at nt = 100 to the discrete optimum of the shared cross-check, and PS-MI at
    nt = 61 (where Clarabel stopped with NumericalError) certified at the LP optimum."""
    case = PEER_CASES / "bryson-ho-116.json"
    if not case.exists():
        pytest.skip(f"{case} not found")
    problem = dtqp.load_problem(case)
    discrete = json.loads(case.read_text())["reference"]["crosscheck"]["dt_verifier_trapezoid_TR_CTR_ED"]["nt=100"]
    sol = dtqp.solve(problem, nt=100)
    assert sol.backend == "linprog" and sol.certificate.certified
    assert sol.objective == pytest.approx(discrete["F"], rel=1e-9)
    ps = dtqp.solve(problem, nt=61, defects="PS-MI")
    assert ps.backend == "linprog" and ps.certificate.certified
    assert ps.certificate.primal_residual < 1e-9 and ps.certificate.dual_residual < 1e-9
    if "piqp" in INSTALLED:
        assert ps.objective == pytest.approx(dtqp.solve(problem, nt=61, defects="PS-MI", solver="piqp").objective,
                                             rel=1e-8)


UNBOUNDED_LQ = dict(t0=0, tf=1, A=[[0]], B=[[1, 1]], lagrange=[("u", "u", [[1, 0], [0, 0]])],
                    mayer=[("1", "xf", [[-1]])], bounds=[("x0", [0], [0])])
INFEASIBLE_LQ = dict(t0=0, tf=1, A=[[0]], B=[[1]], lagrange=[("u", "u", [[1]])],
                     bounds=[("x0", [0], [0]), ("xf", [1], [1]), ("u", [-0.5], [0.5])])


@pytest.mark.parametrize("name", backend_params())
@pytest.mark.parametrize("case, expected", [(UNBOUNDED_LQ, Status.UNBOUNDED), (INFEASIBLE_LQ, Status.INFEASIBLE)],
                         ids=["unbounded", "infeasible"])
def test_lq_status_is_honest(name, case, expected):
    """Issue 15: HiGHS (through qpsolvers) called an unbounded QP optimal (objective -1e7) and an infeasible one a
    solver error; every backend now reports what the QP is, with a NaN objective and no certificate."""
    import dtqp

    backend = make(name)
    if name in NO_INFEASIBILITY_DETECTION:
        pytest.skip(f"{name} does not report infeasibility (documented)")
    if not backend.supports_inequalities:
        pytest.skip(f"{name} takes no bounds")
    sol = dtqp.solve(dtqp.LQProblem(**case), nt=11, solver=name)
    assert sol.status is expected, sol.message
    assert np.isnan(sol.objective) and not sol.certificate.certified
