"""Nested co-design on the quarter-car active suspension: exact gradients, optimality, multistart, sweeps."""
from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import dtqp
from dtqp.codesign import CodesignResult, nested_codesign, sweep

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
import quarter_car as qc  # noqa: E402

THETA0 = np.array([2e4, 1.5e3])
NT = {"nt": 301}


@pytest.mark.parametrize("i, step", [(0, 1.0), (1, 0.1)])
def test_envelope_gradient_matches_finite_differences(i, step):
    problem, derivatives = qc.build(THETA0)
    tr = dtqp.transcribe(problem, nt=301)
    sol = dtqp.solve(tr)
    grad = dtqp.objective_gradient(tr, sol, derivatives)
    up, down = THETA0.copy(), THETA0.copy()
    up[i] += step
    down[i] -= step
    fd = (dtqp.solve(qc.build(up)[0], nt=301).objective - dtqp.solve(qc.build(down)[0], nt=301).objective) / (2 * step)
    assert grad[i] == pytest.approx(fd, rel=1e-5)


@pytest.fixture(scope="module")
def exact_result():
    return nested_codesign(qc.build, THETA0, qc.BOUNDS, names=["k_s", "b_s"], log_scale=True, transcription=NT)


def test_nested_exact_gradient_reaches_a_certified_stationary_point(exact_result):
    r = exact_result
    assert r.success and r.inner.certificate.certified
    lo, hi = np.array(qc.BOUNDS).T
    for i in range(2):  # no feasible neighbour is better (bounds respected)
        for f in (0.98, 1.02):
            th = r.theta.copy()
            th[i] = np.clip(th[i] * f, lo[i], hi[i])
            assert dtqp.solve(qc.build(th)[0], nt=301).objective >= r.objective - 1e-9 * r.objective
    assert np.all(r.theta >= lo) and np.all(r.theta <= hi)


def test_log_scale_optimum_on_a_bound_stays_in_the_box():
    """An optimum on the upper bound b_s = 310, whose exp(log(310)) rounds above 310: the plant returned (and every
    plant evaluated) lies in the box."""
    hi = 310.0
    assert np.exp(np.log(hi)) > hi
    r = nested_codesign(qc.build, np.array([2e4, 4e2]), [qc.BOUNDS[0], (qc.BOUNDS[1][0], hi)], log_scale=True,
                        transcription={"nt": 101})
    assert r.success and r.theta[1] == hi
    assert all(h.theta[1] <= hi for h in r.history)


def test_exact_and_finite_difference_outer_gradients_agree(exact_result):
    fd = nested_codesign(qc.build, THETA0, qc.BOUNDS, names=["k_s", "b_s"], log_scale=True, gradient="fd",
                         transcription=NT)
    assert fd.objective == pytest.approx(exact_result.objective, rel=1e-6)
    np.testing.assert_allclose(fd.theta, exact_result.theta, rtol=1e-2)
    assert exact_result.n_inner_solves < fd.n_inner_solves


@pytest.mark.parametrize("method", ["SLSQP", "trust-constr"])
def test_other_outer_methods(method, exact_result):
    r = nested_codesign(qc.build, THETA0, qc.BOUNDS, names=["k_s", "b_s"], log_scale=True, method=method,
                        transcription=NT)
    assert r.objective == pytest.approx(exact_result.objective, rel=1e-5)


def test_multistart_on_a_process_pool(exact_result):
    with ProcessPoolExecutor(max_workers=2) as pool:
        r = nested_codesign(qc.build, THETA0, qc.BOUNDS, log_scale=True, multistart=3, executor=pool,
                            transcription=NT)
    assert r.objective == pytest.approx(exact_result.objective, rel=1e-5)
    assert len(r.outer) == 3 and "Best of 3 starts" in r.message


def test_global_stage_shgo(exact_result):
    r = nested_codesign(qc.build, THETA0, qc.BOUNDS, log_scale=True, global_stage="shgo", transcription=NT)
    assert r.objective == pytest.approx(exact_result.objective, rel=1e-5)


def test_cache_answers_repeated_candidates():
    from dtqp.codesign import NestedCodesign
    inner = NestedCodesign(qc.build, THETA0, NT)
    a = inner.evaluate(THETA0)
    b = inner.evaluate(THETA0)
    assert a[0] == b[0] and inner.history[-1].cached and not inner.history[0].cached


def test_result_save_load_and_plot(exact_result, tmp_path):
    exact_result.save(tmp_path / "r.json")
    back = CodesignResult.load(tmp_path / "r.json")
    assert back.objective == exact_result.objective and back.names == ["k_s", "b_s"]
    assert len(back.history) == len(exact_result.history)
    exact_result.plot_history(tmp_path / "h.png")
    assert (tmp_path / "h.png").stat().st_size > 0


def test_verbose_table(capsys):
    nested_codesign(qc.build, THETA0, qc.BOUNDS, log_scale=True, transcription=NT, verbose=2,
                    outer_options={"maxiter": 2})
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:2] == ["solve", "objective"] and out[-1].startswith("nested co-design")


def _square(x):
    return x * x


def test_sweep_serial_equals_process_pool():
    with ProcessPoolExecutor(max_workers=2) as pool:
        assert sweep(_square, range(6), executor=pool) == sweep(_square, range(6)) == [0, 1, 4, 9, 16, 25]


def test_sweep_and_multistart_on_a_local_dask_cluster(exact_result):
    """dask[distributed] is in the test extra: the sweep and a multistart run on a local cluster of worker
    processes (as on a real cluster: arguments and results are pickled) and agree with the serial runs."""
    import dask.distributed as distributed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        executor = client.get_executor()
        assert sweep(_square, range(4), executor=executor) == [0, 1, 4, 9]
        r = nested_codesign(qc.build, THETA0, qc.BOUNDS, log_scale=True, multistart=3, executor=executor,
                            transcription=NT)
    serial = nested_codesign(qc.build, THETA0, qc.BOUNDS, log_scale=True, multistart=3, transcription=NT)
    assert r.objective == pytest.approx(serial.objective, rel=1e-9)
    assert r.objective <= exact_result.objective * (1 + 1e-9)


@pytest.mark.parametrize("kwargs, match", [
    ({"method": "Nelder-Mead"}, "method must be one of"),
    ({"gradient": "complex"}, "gradient must be 'exact' or 'fd'"),
    ({"global_stage": "anneal"}, "global_stage must be None"),
    ({"names": ["k_s"]}, "names must have 2 entries"),
    ({"bounds": [(1e4, 1e3), (1e2, 1e4)]}, "bounds must have lo <= hi"),
    ({"bounds": [(-1.0, 1e5), (1e2, 1e4)], "log_scale": True}, "log_scale needs a positive"),
    ({"bounds": None, "multistart": 3}, "multistart given as a count needs finite bounds"),
    ({"multistart": np.ones((2, 3))}, "multistart points must have 2 columns"),
])
def test_errors(kwargs, match):
    args = {"bounds": qc.BOUNDS, **kwargs}
    bounds = args.pop("bounds")
    with pytest.raises(dtqp.ValidationError, match=match):
        nested_codesign(qc.build, THETA0, bounds, transcription=NT, **args)


def test_exact_gradient_needs_derivatives():
    with pytest.raises(dtqp.ValidationError, match="needs build to return"):
        nested_codesign(lambda th: qc.build(th)[0], THETA0, qc.BOUNDS, transcription=NT)


def test_nested_and_simultaneous_codesign_agree():
    """The quarter car as one NLP over states, control and plant reaches the nested optimum."""
    from dtqp.nlp import solve_nlp
    nested = nested_codesign(qc.build, THETA0, qc.BOUNDS, log_scale=True, transcription={"nt": 101})
    start = dtqp.solve(qc.build(THETA0)[0], nt=101)
    scaling = dtqp.Scaling(x=np.maximum(np.abs(start.X).max(axis=0), 1e-4), u=max(np.abs(start.U).max(), 1.0))
    sim = solve_nlp(qc.simultaneous_problem(), nt=101, method="trust-constr", scaling=scaling,
                    initial_guess=(start.X, start.U, THETA0 / [1e4, 1e3]))
    assert sim.status is dtqp.Status.OPTIMAL
    assert sim.objective == pytest.approx(nested.objective, rel=1e-7)
    np.testing.assert_allclose(sim.P * [1e4, 1e3], nested.theta, rtol=1e-4)
    assert nested.objective <= sim.objective * (1 + 1e-9)  # the nested inner optimum is global


def test_nested_codesign_of_a_multiphase_problem():
    """Two spring stiffnesses, one per phase (a spring-mass driven to rest over [0, 1] and [1, 2.5], an input
    bound active): the exact-gradient loop on one updated MultiphaseTranscription agrees with differences."""
    from dtqp.multiphase import MultiphaseProblem

    def phase(t0, tf, k, bounds):
        return dtqp.LQProblem(t0, tf, A=[[0, 1], [-k, -0.4]], B=[[0], [1]],
                              lagrange=[("x", "x", np.diag([10.0, 1.0])), ("u", "u", [[0.1]])],
                              bounds=[("u", [-0.3], [0.3]), *bounds])

    link = {"phase": 0, "type": "eq", "b": [0.0, 0.0], "terms_left": [{"var": "xf", "coef": -np.eye(2)}],
            "terms_right": [{"var": "x0", "coef": np.eye(2)}]}
    dA = dtqp.ProblemDerivative(A=[[0, 0], [-1, 0]])

    def build(theta):
        problem = MultiphaseProblem([phase(0, 1, theta[0], [("x0", [0.1, 0], [0.1, 0])]),
                                     phase(1, 2.5, theta[1], [])], [link])
        return problem, [{0: dA}, {1: dA}]

    # tight outer tolerances: the objective is flat in theta[1] (default ones stop both runs early, apart)
    runs = {g: nested_codesign(build, [1.0, 1.0], [(0.2, 5.0)] * 2, gradient=g, transcription={"nt": 41},
                               outer_options={"ftol": 1e-15, "gtol": 1e-10}) for g in ("exact", "fd")}
    exact = runs["exact"]
    assert exact.success and exact.inner.certificate.certified and len(exact.inner.phases) == 2
    assert exact.objective == pytest.approx(runs["fd"].objective, rel=1e-7)
    np.testing.assert_allclose(exact.theta, runs["fd"].theta, rtol=1e-4)
    assert exact.theta[1] == 5.0  # the stiffer second spring, at its bound
    assert exact.n_inner_solves < runs["fd"].n_inner_solves
