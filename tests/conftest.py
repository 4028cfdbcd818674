"""Shared fixtures: seeded generators, the shared peer cases, and a non-interactive matplotlib backend."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("DTQP_SHARED", REPO.parent / "shared"))
PEER_CASES = SHARED / "peer-cases"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def peer_case_dir() -> Path:
    if not PEER_CASES.is_dir():
        pytest.skip(f"shared peer cases not found at {PEER_CASES} (set DTQP_SHARED)")
    return PEER_CASES
