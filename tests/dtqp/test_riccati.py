"""The stage-structure hook and the ``riccati`` backend (structure-exploiting LQ solve)."""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from dtqp.stages import StageStructure


def spring_problem(k: float = 2.0, c: float = 0.3, bounds: tuple = ()) -> dtqp.LQProblem:
    """Mass-spring-damper driven to rest: x' = [[0, 1], [−k, −c]] x + [0, 1] u."""
    return dtqp.LQProblem(0, 3, A=[[0, 1], [-k, -c]], B=[[0], [1]],
                          lagrange=[("x", "x", np.diag([1.0, 0.5])), ("u", "u", [[0.2]])],
                          mayer=[("xf", "xf", np.eye(2))], bounds=[("x0", [1.0, 0.0], [1.0, 0.0]), *bounds])


def test_transcription_attaches_stage_structure():
    tr = dtqp.transcribe(spring_problem(), nt=20, defects="HS")
    s = tr.qp.structure
    assert isinstance(s, StageStructure)
    assert s.layout is tr.layout and s.method == "hermite-simpson"
    assert s.source is None and s.scaling is None
    assert tr.update(spring_problem(k=3.0)).structure.layout is tr.layout
