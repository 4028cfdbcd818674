"""``rail-codesign study``: the Table 4.3 study (S1–S5) on the default car, with results.json and figures."""
from __future__ import annotations

import argparse
from pathlib import Path
import time
from typing import Any

from ..codesign.figures import write_study_figures
from ..codesign.studies import secondary_study
from .options import add_study_options, config_from_args, nlp_executor, print_table, skipped_cases, study_data
from .output import write_json
from .registry import Subcommand, register


def _run(args: argparse.Namespace) -> dict[str, Any]:
    out = Path(args.out)
    cfg = config_from_args(args)
    start = time.perf_counter()
    skipped = skipped_cases(args, ("S1_simultaneous", "S2", "S3"))
    with nlp_executor(args) as executor:
        cases = secondary_study(cfg, nlp=not args.no_nlp, verbose=0 if args.quiet else 1, executor=executor)
    data = study_data(cfg, cases, "S", time.perf_counter() - start)
    data["cases"].update(skipped)
    write_json(out / "results.json", data)
    if not args.no_plot:
        write_study_figures(cfg, cases, out)
    if not args.quiet:
        print_table(None, cases, data["orderings"])
    return data


register(Subcommand("study", "the S1-S5 co-design study of the 17-DOF car (thesis Table 4.3)", add_study_options,
                    _run))
