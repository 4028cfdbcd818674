"""Nonlinear dynamic optimization by direct transcription: the NLP extension of dtqp.

``x' = f(t, x, u, p)`` with trapezoidal or Hermite–Simpson defects on the meshes and quadratures of the LQ path;
LQ objective terms, bounds and linear constraints stay quadratic terms and linear constraints. Solved with
scipy ``trust-constr`` (or IPOPT through cyipopt), returning a :class:`dtqp.Solution`. For simultaneous
co-design the plant variables are the static parameters ``p``::

    from dtqp.nlp import NLProblem, solve_nlp
    problem = NLProblem(t0=0, tf=1, f=f, jac=jac, n_states=2, n_controls=1, n_params=1,
                        lagrange=[("u", "u", [[1.0]])], bounds=[("x0", [0, 0], [0, 0]), ("p", [0.1], [10])])
    sol = solve_nlp(problem, nt=51, defects="HS")
    sol.P   # optimal plant
"""
from __future__ import annotations

from .problem import NLProblem
from .solve import progress_printer, solve_nlp
from .sparsity import fd_jacobian, group_columns
from .structure import StageSparsity, detect_sparsity
from .transcription import NLPTranscription

__all__ = ["NLPTranscription", "NLProblem", "StageSparsity", "detect_sparsity", "fd_jacobian", "group_columns",
           "progress_printer", "solve_nlp"]
