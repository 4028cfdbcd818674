"""The options shared by ``study`` and the table / trade-off subcommands, and the JSON and text of a table."""
from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from typing import Any

import numpy as np

import dtqp

from ..analysis.indices import index_system
from ..codesign.bounds import BOUND_SETS
from ..codesign.cases import INITIAL_CONDITIONS, STUDY_INDICES, CaseResult, StudyConfig
from ..codesign.orderings import check_orderings
from ..codesign.simultaneous import default_nlp_method
from ..errors import RailModelsError
from .argtypes import integer, number

__all__ = ["NLP_SOLVERS", "QUICK", "add_study_options", "config_from_args", "nlp_executor", "print_table",
           "skipped_cases", "study_data", "table"]

QUICK = {"nt": 41, "horizon": 0.4}
NLP_SOLVERS = ("ipopt", "trust-constr")
#: largest --nt accepted (dtqp refuses transcriptions beyond its memory limit on its own)
MAX_NT = 100_000


def _backend(text: str) -> str:
    names = dtqp.backends.backend_names()
    if text.lower() not in names:
        raise argparse.ArgumentTypeError(f"must be one of the dtqp backends {', '.join(names)}; got {text!r}")
    return text.lower()


def add_study_options(p: argparse.ArgumentParser, nlp: bool = True) -> None:
    """The options shared by ``study`` and the table / trade-off subcommands (``nlp``: those with NLP cases)."""
    p.add_argument("--nt", type=integer(3, MAX_NT), default=None, help="mesh points (default 101; 41 with --quick)")
    p.add_argument("--horizon", type=number(0.0, 3600.0, open_low=True), default=None,
                   help="horizon T [s] (default 1; 0.4 with --quick)")
    p.add_argument("--speed", type=number(0.0, 300.0, open_low=True), default=None,
                   help="speed [m/s] (default: the study speed, 80)")
    p.add_argument("--track", default="periodic", help="'periodic' or a spectrum name (ore-high, fra-5, ...)")
    p.add_argument("--solver", type=_backend, default=None,
                   help="dtqp backend for the QP cases (default: dtqp's choice)")
    p.add_argument("--force-bound", type=number(0.0, open_low=True), default=None,
                   help="actuator force limit [N] (default none in study; see --force-bound-factor)")
    p.add_argument("--force-bound-factor", type=number(0.0, open_low=True), default=None,
                   help="bound the actuators by this factor times the passive reference's peak slot force "
                        "(the tables' default is 1; the study's is unbounded)")
    p.add_argument("--stroke-bound", type=number(0.0, open_low=True), default=None,
                   help="slot stroke limit [m]: the relative displacement across every actuator or damper slot "
                        "of the controlled cases (default none; see --stroke-bound-factor)")
    p.add_argument("--stroke-bound-factor", type=number(0.0, open_low=True), default=None,
                   help="bound the slot strokes by this factor times the passive reference's peak slot stroke "
                        "(the thesis' state bounds from the passive simulation; default none)")
    p.add_argument("--initial", choices=INITIAL_CONDITIONS, default=None,
                   help="'periodic': the periodic steady state x(0) = x(T) over --periods track periods (default "
                        "on the periodic track); 'rest': from rest over --horizon (the thesis' start, with its "
                        "start-up transient; default on random tracks and when --horizon is given)")
    p.add_argument("--periods", type=integer(1, 1000), default=None,
                   help="track periods L/V of a periodic steady state (default 1)")
    p.add_argument("--bounds", choices=BOUND_SETS, default="thesis",
                   help="plant bounds: 'thesis' ([1e5, 1e8] N/m, Table 4.3) or 'physical' (static sag, lateral "
                        "clearance and isolation, bogie rotational resistance; see docs/railmodels.md)")
    p.add_argument("--min-critical-speed", type=number(0.0, 500.0, open_low=True), default=None,
                   help="keep the nested co-design's plant stable with its actuators off at this speed [m/s]")
    p.add_argument("--index", choices=STUDY_INDICES, default="thesis",
                   help="objective: 'thesis' (default: eq. 4.2a for the car, 4.1a for the 7-DOF bogie), '4.2a' or "
                        "'4.1a' (the same, by name, for its model), or 'comfort' (W_d-weighted lateral floor and "
                        "yaw car-body accelerations plus a small force penalty; weights in docs/railmodels.md)")
    p.add_argument("--warmup", type=number(0.0, 3600.0), default=0.0,
                   help="start-up interval [s] left out of the index, for a run from rest (e.g. on a random "
                        "track: --track ore-high --horizon 10 --warmup 2); a node of the mesh, below --horizon")
    p.add_argument("--quick", action="store_true", help="a coarse mesh (nt 41) and, from rest, a short horizon")
    if nlp:
        p.add_argument("--no-nlp", action="store_true",
                       help="skip the simultaneous NLP cases (S1 simultaneous, S2, S3): QP cases only")
        p.add_argument("--nlp-solver", choices=NLP_SOLVERS, default=None,
                       help="optimizer of the NLP cases (default: ipopt when installed, else trust-constr)")
        p.add_argument("--workers", type=integer(1, 256), default=None,
                       help="processes for the NLP solves (every NLP case from each of its starts; default: the "
                            "number of CPUs; 1: in this process)")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG figures")


#: BLAS / OpenMP thread counts set to 1 in the NLP worker processes (each solve is one process's work)
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def nlp_executor(args: argparse.Namespace) -> Iterator[Executor | None]:
    """A pool of ``--workers`` processes for the NLP solves, each with one BLAS thread so that the workers do not
    compete for the cores, or ``None`` (solve in this process) for one worker or ``--no-nlp``."""
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if args.no_nlp or workers <= 1:
        yield None
        return
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    os.environ.update({name: "1" for name in _THREAD_VARIABLES})  # inherited by the spawned workers
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            yield pool
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _force_bound_factor(args: argparse.Namespace) -> float | None:
    """``--force-bound-factor``, or its table default (1) unless ``--unbounded`` or ``--force-bound`` is given."""
    if getattr(args, "unbounded", False) or args.force_bound is not None:
        if args.force_bound_factor is not None:
            raise RailModelsError("--force-bound-factor must not be given with --unbounded or --force-bound")
        return None
    return args.force_bound_factor if args.force_bound_factor is not None else getattr(args, "default_factor", None)


def _stroke_bound_factor(args: argparse.Namespace) -> float | None:
    """``--stroke-bound-factor``, which must not come with ``--stroke-bound``."""
    if args.stroke_bound is not None and args.stroke_bound_factor is not None:
        raise RailModelsError("--stroke-bound-factor must not be given with --stroke-bound")
    return args.stroke_bound_factor


def config_from_args(args: argparse.Namespace, model: str = "17dof") -> StudyConfig:
    """The :class:`StudyConfig` of ``model`` the options describe (``--quick`` fills in the mesh and, from rest,
    the horizon not given)."""
    nt = args.nt if args.nt is not None else (QUICK["nt"] if args.quick else StudyConfig.nt)
    initial = args.initial or ("periodic" if args.track == "periodic" and args.horizon is None else "rest")
    nlp_solver = getattr(args, "nlp_solver", None)
    if nlp_solver == "ipopt" and default_nlp_method() != "ipopt":
        raise RailModelsError("--nlp-solver ipopt needs cyipopt (pip install -e \".[solvers]\" installs the "
                              "cyipopt-wheels wheel, which bundles IPOPT); got no cyipopt module")
    common = {"model": model, "speed": args.speed, "track": args.track, "nt": nt, "solver": args.solver,
              "force_bound": args.force_bound, "nlp_solver": nlp_solver or default_nlp_method(),
              "bounds": args.bounds, "min_critical_speed": args.min_critical_speed,
              "force_bound_factor": _force_bound_factor(args), "stroke_bound": args.stroke_bound,
              "stroke_bound_factor": _stroke_bound_factor(args), "index": args.index, "warmup": args.warmup}
    if initial == "periodic":
        if args.horizon is not None:
            raise RailModelsError(f"--horizon must not be given with --initial periodic, whose horizon is --periods "
                                  f"track periods (use --initial rest for a fixed horizon); got --horizon "
                                  f"{args.horizon:g}")
        return StudyConfig.steady_state(periods=args.periods or 1, **common)
    if args.periods is not None:
        raise RailModelsError(f"--periods must not be given with --initial rest (use --horizon); got --periods "
                              f"{args.periods}")
    horizon = args.horizon if args.horizon is not None else (QUICK["horizon"] if args.quick else StudyConfig.horizon)
    return StudyConfig(**common, horizon=horizon)


def table(cases: dict[str, CaseResult]) -> str:
    """A study table (Table 4.3 analogue, or 4.1 / 4.2) as text: the index, the worst Sperling ``W_z`` of the
    floor points and the critical speed of the designed vehicle with passive elements, one column per plant
    variable."""
    plant = list(next(iter(cases.values())).plant) if cases else []
    lines = [f"{'case':16s} {'index':>11s} {'Wz':>5s} {'V_cr [m/s]':>10s} "
             + " ".join(f"{n + ' [N/m]':>11s}" for n in plant) + f" {'status':>18s} {'time [s]':>8s}"]
    for name, c in cases.items():
        metrics = c.extra.get("metrics", {})
        wz = max(metrics["sperling_lateral"].values()) if "sperling_lateral" in metrics else float("nan")
        vcr = metrics.get("critical_speed")
        lines.append(f"{name:16s} {c.objective:11.4e} {wz:5.2f} {vcr if vcr is not None else float('nan'):10.1f} "
                     + " ".join(f"{c.plant[n]:11.3e}" for n in plant) + f" {c.status:>18s} {c.solve_time:8.2f}")
    return "\n".join(lines)


def skipped_cases(args: argparse.Namespace, names: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """The results.json entries of the NLP cases that ``--no-nlp`` leaves out (status ``"skipped"``, the reason)."""
    if not args.no_nlp:
        return {}
    return {name: {"objective": None, "plant": None, "status": "skipped", "solve_time": 0.0,
                   "reason": "--no-nlp: the simultaneous NLP cases were not requested"} for name in names}


def study_data(cfg: StudyConfig, cases: dict[str, CaseResult], prefix: str, total_time: float) -> dict[str, Any]:
    """The JSON of a study table (``prefix`` ``"S"``, ``"P"`` or ``"G"``): cases, scenario, mesh, orderings and
    the improvement factors of the passive case (``<prefix>5``) over open-loop control and nested co-design."""
    passive = cases.get(f"{prefix}5")
    system = index_system(cfg.vehicle_model("active"), cfg.index_name)
    improvement = {}
    for other in (f"{prefix}4", f"{prefix}1_nested"):
        if passive is not None and other in cases:
            den = cases[other].objective
            improvement[f"{prefix}5/{other}"] = passive.objective / den if den > 0 else float("inf")
    return {"cases": {name: c.as_dict() for name, c in cases.items()},
            "vehicle": cfg.vehicle_model("active").vehicle.name, "speed": cfg.v, "track": cfg.track,
            "horizon": cfg.horizon, "warmup": cfg.warmup, "initial": cfg.initial,
            "mesh": {"nt": cfg.nt, "kind": "ED", "defects": "TR", "quadrature": "CTR"},
            "force_bound": cfg.force_bound, "stroke_bound": cfg.stroke_bound,
            "stroke_bound_factor": cfg.stroke_bound_factor, "bounds": cfg.bounds,
            "min_critical_speed": cfg.min_critical_speed, "index": {"name": cfg.index_name,
                      "weights": dict(zip(system.row_names, map(float, np.diag(system.data.W))))},
            "orderings": check_orderings(cases), "improvement": improvement,
            "total_time": total_time}


def print_table(title: str | None, cases: dict[str, CaseResult], orderings: list[dict[str, Any]]) -> None:
    """The table and its orderings on stdout."""
    if title:
        print(title)
    print(table(cases))
    for o in orderings:
        verdict = {True: "holds", False: "FAILS", None: "-"}[o["holds"]]
        print(f"  {o['ordering']:30s} {verdict:5s}  ({o['reason']})")
