"""``rail-codesign table-7dof`` and ``table-primary``: the Table 4.1 and 4.2 analogues (plant ``k_px, k_py``).

Both run :func:`railmodels.codesign.studies.primary_table`, starting from the vehicle's own primary
stiffnesses, on one TR/CTR mesh:

* **Table 4.1** — the 7-DOF Cooperrider bogie (index 4.1a, 30 m/s): P1 active primary lateral forces (nested
  QP co-design, and the simultaneous NLP), P2 semi-active linear dampers, P3 MR dampers, plus P4 (open-loop
  control at the reference plant) and P5 (the passive bogie) as the S4 / S5 analogues that are not in the
  thesis' table;
* **Table 4.2** — the 17-DOF composite car (index 4.2a, 80 m/s): G1, G2, G3, G4, G5.

Note on P1: the index 4.1a weighs only the three frame accelerations, and the four primary lateral
actuators (two per wheelset, with vertical lever arms) span the frame's lateral, yaw and roll forces. With
unbounded forces (``--unbounded``) the optimal control holds the frame still, so P1 and P4 are zero to
rounding. By default the actuators are bounded as in the thesis, by the passive reference's peak slot force
(``--force-bound-factor``), so no active case is degenerate; ``metrics.force_bound_active`` reports where the
bound is active.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import time
from typing import Any

from ..codesign.figures import write_table_figures
from ..codesign.studies import PRIMARY_TABLE_PREFIX, primary_table
from .options import add_study_options, config_from_args, nlp_executor, print_table, skipped_cases, study_data
from .output import write_json
from .registry import Subcommand, register

#: ``{model: (command, output file, title)}``
TABLES = {
    "7dof": ("table-7dof", "table_7dof.json", "Table 4.1 analogue: 7-DOF bogie, plant k_px, k_py"),
    "17dof": ("table-primary", "table_primary.json",
              "Table 4.2 analogue: 17-DOF car, plant k_px, k_py (primary stiffnesses)"),
}


def _configure_table(p: argparse.ArgumentParser) -> None:
    add_study_options(p)
    p.add_argument("--no-mr", action="store_true", help="skip the MR-damper NLP (P3 / G3) only")
    p.add_argument("--unbounded", action="store_true",
                   help="no actuator force bound (the default bounds them by the passive peak slot force; without "
                        "a bound P1 holds the frame still and is zero to rounding)")
    p.set_defaults(default_factor=1.0)


def _runner(model: str):
    _, filename, title = TABLES[model]
    prefix = PRIMARY_TABLE_PREFIX[model]

    def run(args: argparse.Namespace) -> dict[str, Any]:
        out = Path(args.out)
        cfg = config_from_args(args, model)
        start = time.perf_counter()
        skipped = skipped_cases(args, (f"{prefix}1_simultaneous", f"{prefix}2", f"{prefix}3"))
        with nlp_executor(args) as executor:
            cases = primary_table(cfg, nlp=not args.no_nlp, mr=not args.no_mr, verbose=0 if args.quiet else 1,
                                  executor=executor)
        data = study_data(cfg, cases, prefix, time.perf_counter() - start)
        data["cases"].update(skipped)
        data["table"] = title
        if not args.no_plot:
            data["figures"] = write_table_figures(cfg, cases, out, title.split(":")[0])
        write_json(out / filename, data)
        if not args.quiet:
            print_table(title, cases, data["orderings"])
        return data
    return run


for _model, (_command, _, _title) in TABLES.items():
    register(Subcommand(_command, f"{_title} (P1-P3 / G1-G3 as in the thesis)", _configure_table, _runner(_model)))
