"""The example scripts run (smoke tests, with a non-interactive matplotlib backend)."""
from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_bryson_denham_example(tmp_path, capsys):
    sys.path.insert(0, str(EXAMPLES))
    try:
        import bryson_denham
        sol = bryson_denham.main(["--plot", str(tmp_path / "bd.png")])
    finally:
        sys.path.remove(str(EXAMPLES))
    assert abs(sol.objective - 4.0) < 1e-4
    assert (tmp_path / "bd.png").stat().st_size > 0
    assert "from the JSON file" in capsys.readouterr().out


def test_nested_reuse_example(capsys):
    runpy.run_path(str(EXAMPLES / "nested_reuse_and_gradient.py"), run_name="__main__")
    lines = [l for l in capsys.readouterr().out.splitlines() if l.startswith("k =")]
    assert len(lines) == 7 and all("certified: True" in l for l in lines)
