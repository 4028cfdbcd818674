"""``rail-codesign table-7dof`` and ``table-primary``: the Table 4.1 and 4.2 analogues (plant ``k_px, k_py``).

Both run :func:`railmodels.studies.plant_study` on the primary stiffnesses, starting from the vehicle's own
values (``model.vehicle.suspension.k_px, k_py``), on one TR/CTR mesh:

* **Table 4.1** — the 7-DOF Cooperrider bogie (index 4.1a, 30 m/s): P1 active primary lateral forces (nested
  QP co-design, and the simultaneous NLP), P2 semi-active linear dampers, P3 MR dampers (when the study
  provides them), plus P4 (open-loop control at the reference plant) and P5 (the passive bogie) as the
  S4 / S5 analogues that are not in the thesis' table;
* **Table 4.2** — the 17-DOF composite car (index 4.2a, 80 m/s): G1, G2, G3 (when available), G4, G5.

The orderings P1 ≤ P2 and G1 ≤ G2 (and the others of :func:`railmodels.studies.ordering_rules`) are checked.
Figures (PNG): truck-frame and wheelset accelerations for the bogie (thesis Figs. 4.2, 4.3); car-body
accelerations for the car (Fig. 4.7).

Note on P1: the index 4.1a weighs only the three frame accelerations, and the four primary lateral
actuators (two per wheelset, with vertical lever arms) span the frame's lateral, yaw and roll forces. With
unbounded forces and a frame at rest at ``t = 0`` the optimal control holds the frame still, so P1 and P4
are zero to rounding. ``--force-bound`` gives the thesis-like non-trivial P1.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .cli import Subcommand, _out_dir, _write_json, register
from .studies import PRIMARY, CaseResult, StudyConfig, plant_study
from .study_cli import _configure, case_outputs, config_from_args, nlp_plan, study_data, table


@dataclass(frozen=True)
class TableSpec:
    """One thesis table: the model, the case-name prefix, the output file and the figures."""

    command: str
    model: str
    prefix: str
    filename: str
    title: str
    #: ``{png name: (output names, title)}`` drawn for every case
    figures: dict[str, tuple[tuple[str, ...], str]]

    def labels(self) -> dict[str, str]:
        p = self.prefix
        return {"passive": f"{p}5", "olc": f"{p}4", "nested": f"{p}1_nested", "simultaneous": f"{p}1_simultaneous",
                "damper": f"{p}2", "mr": f"{p}3"}


TABLES = {
    "7dof": TableSpec("table-7dof", "7dof", "P", "table_7dof.json",
                      "Table 4.1 analogue: 7-DOF bogie, plant k_px, k_py",
                      {"fig4_2_truck_accelerations.png": (("acc:y_t1", "acc:psi_t1", "acc:theta_t1"),
                                                          "truck-frame accelerations"),
                       "fig4_3_wheelset_accelerations.png": (("acc:y_w1", "acc:psi_w1", "acc:y_w2", "acc:psi_w2"),
                                                             "wheelset accelerations")}),
    "17dof": TableSpec("table-primary", "17dof", "G", "table_primary.json",
                       "Table 4.2 analogue: 17-DOF car, plant k_px, k_py (primary stiffnesses)",
                       {"fig4_7_carbody_accelerations.png": (("acc:y_c", "acc:psi_c", "acc:theta_c"),
                                                             "car-body accelerations")}),
}


def reference_primary(cfg: StudyConfig) -> list[float]:
    """The vehicle's own primary stiffnesses ``[k_px, k_py]`` [N/m] (the start of every case)."""
    suspension = cfg.vehicle_model("active").vehicle.suspension
    return [float(getattr(suspension, name)) for name in PRIMARY]


def primary_table(cfg: StudyConfig, nlp: bool = True, mr: bool = True, verbose: int = 0) -> dict[str, CaseResult]:
    """The Table 4.1 (``cfg.model == "7dof"``) or 4.2 (``"17dof"``) cases, from the vehicle's primary plant.

    ``nlp=False`` skips the simultaneous NLPs (P1/G1 simultaneous, P2/G2, P3/G3); ``mr=False`` only the MR one.
    """
    labels = TABLES[cfg.model].labels()
    if not mr:
        labels.pop("mr")
    return plant_study(cfg, PRIMARY, reference_primary(cfg), labels, nlp=nlp, verbose=verbose)


def write_table_figures(cfg: StudyConfig, spec: TableSpec, cases: dict[str, CaseResult], out: Path) -> list[str]:
    """The acceleration figures of one table (PNG); returns the file names written."""
    import matplotlib
    import matplotlib.pyplot as plt

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        plt.switch_backend("Agg")
    written = []
    for filename, (names, title) in spec.figures.items():
        fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 2.2 * len(names)))
        for name, c in cases.items():
            if c.solution is None or not c.solution.status.is_optimal:
                continue
            values = case_outputs(cfg, name, c, list(names))
            for ax, nm in zip(axes, names):
                ax.plot(c.solution.t, values[nm][:, 0], label=name)
                ax.set_ylabel(nm.replace("acc:", "") + "''")
        axes[0].legend(fontsize=8, ncol=3)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"{title} ({spec.title.split(':')[0]})")
        fig.tight_layout()
        fig.savefig(out / filename, dpi=110)
        plt.close(fig)
        written.append(filename)
    return written


def _configure_table(p: argparse.ArgumentParser) -> None:
    _configure(p)
    p.add_argument("--no-mr", action="store_true", help="skip the MR-damper NLP (P3 / G3) only")


def _runner(model: str):
    spec = TABLES[model]

    def run(args: argparse.Namespace) -> dict[str, Any]:
        out = _out_dir(args)
        cfg = replace(config_from_args(args), model=model)
        start = time.perf_counter()
        p = spec.prefix
        nlp, skipped = nlp_plan(args, (f"{p}1_simultaneous", f"{p}2", f"{p}3"))
        cases = primary_table(cfg, nlp=nlp, mr=not args.no_mr, verbose=0 if args.quiet else 1)
        data = study_data(cfg, cases, spec.prefix, time.perf_counter() - start)
        data["cases"].update(skipped)
        data["table"] = spec.title
        if not args.no_plot:
            data["figures"] = write_table_figures(cfg, spec, cases, out)
        _write_json(out / spec.filename, data)
        if not args.quiet:
            print(spec.title)
            print(table(cases))
            for o in data["orderings"]:
                print(f"  {o['ordering']:30s} {'holds' if o['holds'] else 'FAILS'}  ({o['reason']})")
        return data
    return run


for _spec in TABLES.values():
    register(Subcommand(_spec.command, f"{_spec.title} (P1-P3 / G1-G3 as in the thesis)", _configure_table,
                        _runner(_spec.model)))


# --------------------------------------------------------------------------- tradeoff
def _configure_tradeoff(p: argparse.ArgumentParser) -> None:
    _configure(p, nlp=False)  # QPs only: --no-nlp / --trust-constr would do nothing here
    p.add_argument("--nested", action="store_true",
                   help="also the nested co-design optimum (k_sx, k_sy, k_sz) at every force bound")
    p.add_argument("--fractions", type=float, nargs="+", default=None,
                   help="force bounds as fractions of the unbounded peak force (default 1 .7 .5 .35 .25 .15 .1 .05 .02)")
    p.add_argument("--weights", type=float, nargs="+", default=None,
                   help="power weights as multiples of J_S4/E_S4 (default 0 1e-3 ... 1e3)")
    p.add_argument("--workers", type=int, default=0,
                   help="run the warm-started chains on a process pool of this size (default: serial)")


def _run_tradeoff(args: argparse.Namespace) -> dict[str, Any]:
    from .tradeoff import DEFAULT_FRACTIONS, DEFAULT_WEIGHTS, plot_tradeoff, tradeoff_study

    if args.force_bound is not None:
        from .errors import RailModelsError

        raise RailModelsError(f"--force-bound must not be given to tradeoff, which sweeps the bound (use "
                              f"--fractions); got {args.force_bound}")
    out = _out_dir(args)
    cfg = config_from_args(args)
    kwargs = {"fractions": args.fractions or DEFAULT_FRACTIONS, "weights": args.weights or DEFAULT_WEIGHTS,
              "nested": args.nested, "verbose": 0 if args.quiet else 1}
    if args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.workers) as pool:
            result = tradeoff_study(cfg, executor=pool, chunks=args.workers, **kwargs)
    else:
        result = tradeoff_study(cfg, **kwargs)
    data = result.as_dict()
    data.update({"vehicle": cfg.vehicle_model("active").vehicle.name, "speed": cfg.v, "track": cfg.track,
                 "horizon": cfg.horizon, "mesh": {"nt": cfg.nt, "kind": "ED", "defects": "TR", "quadrature": "CTR"}})
    _write_json(out / "tradeoff.json", data)
    if not args.no_plot:
        import matplotlib.pyplot as plt

        plt.close(plot_tradeoff(result, out / "tradeoff.png"))
    if not args.quiet:
        print(result.summary())
    return data


register(Subcommand("tradeoff", "active suspension: index versus actuator force bound and force effort "
                    "(warm-started QPs, Pareto front)", _configure_tradeoff, _run_tradeoff))
