"""Co-design drivers: nested (outer scipy loop over plant variables, one certified QP per candidate) and
sweeps over candidate sets on any :class:`concurrent.futures.Executor`."""
from __future__ import annotations

from .nested import CodesignResult, HistoryRecord, NestedCodesign, nested_codesign
from .sweep import sweep

__all__ = ["CodesignResult", "HistoryRecord", "NestedCodesign", "nested_codesign", "sweep"]
