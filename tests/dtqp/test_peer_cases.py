"""The twelve shared peer cases: discrete TR/CTR/ED optima and convergence of HS/CQHS to the references."""
from __future__ import annotations

import json

import pytest

import dtqp
from tests.conftest import PEER_CASES

CASES = sorted(p.stem for p in PEER_CASES.glob("*.json")) if PEER_CASES.is_dir() else []
TR_TOL = {"bryson-ho-116": 1e-6}
HS_TOL = {"bryson-denham": 1e-5, "bryson-ho-116": 1e-5, "betts-biehn-campbell-1": 1e-5}


def _case(name):
    path = PEER_CASES / f"{name}.json"
    return dtqp.load_problem(path), json.loads(path.read_text())["reference"]


def test_all_twelve_cases_present(peer_case_dir):
    assert len(CASES) == 12


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("nt", [100, 1000])
def test_trapezoid_discrete_optimum(name, nt):
    problem, ref = _case(name)
    sol = dtqp.solve(problem, nt=nt, defects="TR", quadrature="CTR", mesh="ED")
    expected = ref["crosscheck"]["dt_verifier_trapezoid_TR_CTR_ED"][f"nt={nt}"]["F"]
    assert sol.status is dtqp.Status.OPTIMAL
    assert sol.certificate.certified, sol.certificate.summary()
    assert abs(sol.objective - expected) <= TR_TOL.get(name, 1e-7) * abs(expected)


@pytest.mark.parametrize("name", CASES)
def test_hermite_simpson_reaches_reference(name):
    problem, ref = _case(name)
    sol = dtqp.solve(problem, nt=1000, defects="HS", quadrature="CQHS")
    assert sol.certificate.certified, sol.certificate.summary()
    expected = ref["objective"]
    assert abs(sol.objective - expected) <= HS_TOL.get(name, 1e-6) * abs(expected)


@pytest.mark.parametrize("name", CASES)
def test_problem_file_round_trip(name, tmp_path):
    problem, _ = _case(name)
    dtqp.save(problem, tmp_path / "p.json")
    again = dtqp.load_problem(tmp_path / "p.json")
    a = dtqp.solve(problem, nt=50)
    b = dtqp.solve(again, nt=50)
    assert abs(a.objective - b.objective) <= 1e-12 * max(1.0, abs(a.objective))
    assert again.metadata["reference"] == problem.metadata["reference"]
