"""The exact Hessian blocks the rail NLPs supply (linear-damper and active SimultaneousProblem, MR MRProblem):
the Lagrangian Hessian of the transcription against central differences of its analytic gradients."""
from __future__ import annotations

import numpy as np
import pytest

from dtqp.nlp import NLPTranscription
from railmodels.codesign import SECONDARY, STIFFNESS_BOUNDS, MRProblem, SimultaneousProblem, StudyConfig

CFG = StudyConfig(nt=6, horizon=0.05)
THETA = np.array([1e8, 1e8, 1e5])


def _case(device):
    if device == "mr":
        return MRProblem(CFG, SECONDARY, THETA)
    return SimultaneousProblem(CFG, SECONDARY, THETA, STIFFNESS_BOUNDS, device)


@pytest.mark.parametrize("device", ["active", "damper", "mr"])
def test_hessian_blocks_match_differences_of_gradients(device):
    rng = np.random.default_rng(3)
    case = _case(device)
    tr = NLPTranscription(case.problem(), CFG.nt, "TR", "CTR")
    U, X, _, _ = tr.layout.unpack(tr.initial_point())
    X = 1e-3 * rng.normal(size=X.shape)
    if device == "mr":
        X[:, case.nx + 8:] = rng.uniform(0.0, 2.0, size=(X.shape[0], 4))   # filtered voltages [V]
    scale = {"active": 1e3, "damper": 5e4, "mr": 1.0}[device]
    z = tr.layout.pack(scale * np.abs(rng.normal(size=U.shape)), X, np.array([1.0, 0.7, 3.0]))
    nu = rng.normal(size=tr.n_defects)
    H = tr.lagrangian_hessian(z, 1.0, nu).toarray()

    def grad(x):
        return tr.gradient(x) + tr.defects_jacobian(x).T @ nu

    size = np.abs(z) + 1e-3
    ref = np.zeros_like(H)
    for j in range(tr.n):
        e = np.zeros(tr.n)
        e[j] = 1e-6 * size[j]
        ref[:, j] = (grad(z + e) - grad(z - e)) / (2 * e[j])
    ref = 0.5 * (ref + ref.T)
    D = np.diag(size)                                   # compare in units of each variable's size
    assert np.max(np.abs(D @ (H - ref) @ D)) <= 1e-6 * np.max(np.abs(D @ ref @ D))
    assert np.array_equal(H, H.T)


@pytest.mark.parametrize("device", ["active", "damper", "mr"])
def test_declared_sparsity_drops_only_structural_zeros(device):
    """The rail NLPs declare their stage sparsity (dtqp.nlp.detect_sparsity): the sparse defect Jacobian and
    Lagrangian Hessian equal the dense ones at a random point, with far fewer stored entries."""
    rng = np.random.default_rng(5)
    sparse = _case(device).problem()
    assert sparse.sparsity is not None
    trs = NLPTranscription(sparse, CFG.nt, "TR", "CTR")
    trd = NLPTranscription(sparse.replace(sparsity=None), CFG.nt, "TR", "CTR")
    U, X, _, _ = trs.layout.unpack(rng.normal(size=trs.n))
    if device == "mr":
        X[:, -4:] = rng.uniform(0.0, 2.0, size=(X.shape[0], 4))
    z = trs.layout.pack(np.abs(U), 1e-3 * X, np.array([1.0, 0.7, 3.0]))
    nu = rng.normal(size=trs.n_defects)
    Js, Jd = trs.defects_jacobian(z), trd.defects_jacobian(z)
    assert np.array_equal(Js.toarray(), Jd.toarray()) and 3 * Js.nnz < Jd.nnz
    Hs, Hd = trs.lagrangian_hessian(z, 1.0, nu).toarray(), trd.lagrangian_hessian(z, 1.0, nu).toarray()
    assert np.max(np.abs(Hs - Hd)) <= 1e-14 * np.max(np.abs(Hd))
    assert 2 * trs.hessian.nnz < trd.hessian.nnz
