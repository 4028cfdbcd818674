"""Figures of the co-design tables, drawn the way the thesis shows them (PNG; matplotlib imported lazily).

Table 4.3: the secondary lateral damper forces of the leading and trailing bogie (thesis Fig. 4.10), the
performance-index integrand over time (Fig. 4.11), car-body lateral and yaw accelerations (Fig. 4.7) and the
control trajectories. Tables 4.1 / 4.2: truck-frame and wheelset accelerations of the bogie (Figs. 4.2,
4.3) and car-body accelerations of the car (Fig. 4.7).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .cases import CaseResult, StudyConfig
from .evaluation import case_device, case_integrand, case_outputs

#: ``{model: {png name: (output names, quantity)}}`` of the primary-plant tables
TABLE_FIGURES: dict[str, dict[str, tuple[tuple[str, ...], str]]] = {
    "7dof": {"fig4_2_truck_accelerations.png": (("acc:y_t1", "acc:psi_t1", "acc:theta_t1"),
                                                "truck-frame accelerations"),
             "fig4_3_wheelset_accelerations.png": (("acc:y_w1", "acc:psi_w1", "acc:y_w2", "acc:psi_w2"),
                                                   "wheelset accelerations")},
    "17dof": {"fig4_7_carbody_accelerations.png": (("acc:y_c", "acc:psi_c", "acc:theta_c"),
                                                   "car-body accelerations")},
}


def _pyplot() -> Any:
    """``matplotlib.pyplot``, switched to the Agg backend unless a file backend is already selected."""
    import matplotlib
    import matplotlib.pyplot as plt

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        plt.switch_backend("Agg")
    return plt


def _solved(cases: dict[str, CaseResult]) -> list[tuple[str, CaseResult]]:
    return [(name, c) for name, c in cases.items() if c.solution is not None and c.solution.status.is_optimal]


def _label(ax: Any, ylabel: str) -> None:
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)


def _save_figure(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)


def _output_figure(cfg: StudyConfig, cases: dict[str, CaseResult], names: tuple[str, ...], title: str,
                   path: Path) -> None:
    """One panel per named output, one line per solved case."""
    fig, axes = _pyplot().subplots(len(names), 1, sharex=True, figsize=(8, 2.4 * len(names)), squeeze=False)
    axes = axes[:, 0]
    for name, c in _solved(cases):
        values = case_outputs(cfg, name, c, list(names))
        for ax, nm in zip(axes, names):
            ax.plot(c.solution.t, values[nm][:, 0], label=name)
            ax.set_ylabel(nm)
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    _save_figure(fig, path)


def write_study_figures(cfg: StudyConfig, cases: dict[str, CaseResult], out: Path) -> None:
    """The Table 4.3 figures (see the module docstring) as PNG files in ``out``."""
    _output_figure(cfg, cases, ("damper:sy_t1_r", "damper:sy_t2_r"), "secondary lateral force [N]",
                   out / "fig4_10_damper_forces.png")
    _output_figure(cfg, cases, ("acc:y_c", "acc:psi_c"), "car-body acceleration",
                   out / "fig4_7_carbody_accelerations.png")
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3))
    for name, c in _solved(cases):
        ax.semilogy(c.solution.t, np.maximum(case_integrand(cfg, name, c), 1e-16), label=name)
    _label(ax, "index integrand")
    _save_figure(fig, out / "fig4_11_index_integrand.png")
    fig, ax = plt.subplots(figsize=(8, 3))
    vax = None
    for name, c in _solved(cases):
        if not c.solution.U.size:
            continue
        device = case_device(c)
        if device == "mr":  # voltages on their own axis
            vax = ax.twinx() if vax is None else vax
            vax.plot(c.solution.t, c.solution.U[:, 0], "k--", label=f"{name}: v [V], slot sy_t1_r")
            vax.set_ylabel("MR voltage [V]")
            vax.legend(fontsize=8, loc="lower right")
            continue
        label = "c [N s/m]" if device == "damper" else "u [N]"
        ax.plot(c.solution.t, c.solution.U[:, 0], label=f"{name}: {label}, slot sy_t1_r")
    _label(ax, "control")
    _save_figure(fig, out / "controls.png")


def write_table_figures(cfg: StudyConfig, cases: dict[str, CaseResult], out: Path, title: str) -> list[str]:
    """The acceleration figures of Table 4.1 (``cfg.model == "7dof"``) or 4.2 (``"17dof"``) as PNG files in
    ``out``, each titled with its quantity and ``title``; returns the file names written."""
    for filename, (names, quantity) in TABLE_FIGURES[cfg.model].items():
        _output_figure(cfg, cases, names, f"{quantity} ({title})", out / filename)
    return list(TABLE_FIGURES[cfg.model])
