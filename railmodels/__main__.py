"""``python -m railmodels`` runs the ``rail-codesign`` command line."""

from __future__ import annotations

import sys

from .cli import main

sys.exit(main())
