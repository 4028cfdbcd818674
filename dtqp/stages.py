r"""The stage view of a transcribed QP: what a stage-wise (Riccati) solver needs, read off the QP itself.

:class:`StageStructure` is the hook: a small descriptor that :class:`~dtqp.transcription.Transcription` attaches
to every :class:`~dtqp.qp.QPData` it builds (``qp.structure``). It holds no matrices, only the variable
:class:`~dtqp.layout.Layout` (which entries of ``z`` are ``x_k, u_k, um_k, p``) and the defect method, so it
costs nothing to build and cannot disagree with the QP. :func:`dtqp.solve` carries it over to the equilibrated
QP it hands to the backend, together with the :class:`~dtqp.scaling.ScaledQP` that maps between the two
(``source`` / ``scaling``): a stage-wise solver then eliminates on the *unscaled* stage data (exact
elimination does not need equilibration) and returns its point in the coordinates of the QP it was given.
Backends that do not know the field ignore it.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from .layout import Layout

if TYPE_CHECKING:
    from .qp import QPData
    from .scaling import ScaledQP


@dataclass(frozen=True)
class StageStructure:
    """Stage structure of a single-phase one-step transcription (see the module docstring).

    Attributes
    ----------
    layout : index map of ``z`` (``x (n_points, n_states)``, ``u``, ``um``, ``p``).
    method : registry name of the defect method (all registered methods are one-step: each defect involves
        ``x_k, x_{k+1}, u_k, u_{k+1}, um_k, p`` of one interval only).
    source : the unscaled QP the structure was built with, when it is attached to a scaled copy; ``None``
        means "the QP that carries this structure".
    scaling : the scaling that maps ``source`` to the QP carrying this structure (``None`` = identity).
    """

    layout: Layout
    method: str
    source: QPData | None = None
    scaling: ScaledQP | None = None

    def for_scaled(self, qp: QPData, scaled: ScaledQP) -> StageStructure:
        """The structure to attach to ``scaled.qp``: same stages, stage data read from the unscaled ``qp``."""
        return replace(self, source=qp, scaling=scaled)
