"""Command line ``rail-codesign`` (also ``python -m railmodels``).

Each subcommand is one :class:`Subcommand` in :data:`SUBCOMMANDS`: a function that adds its arguments
and a function that runs it. Add one with :func:`register` (the co-design layer registers ``study``).
Every subcommand writes into ``--out DIR`` only and prints one summary line (``--quiet`` silences it).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Subcommand", "SUBCOMMANDS", "register", "build_parser", "main"]


@dataclass(frozen=True)
class Subcommand:
    """One ``rail-codesign`` subcommand."""

    name: str
    """command name, e.g. ``"mr-loops"``"""
    help: str
    """one-line help"""
    configure: Callable[[argparse.ArgumentParser], None]
    """adds the arguments to its parser"""
    run: Callable[[argparse.Namespace], dict]
    """runs it and returns the JSON-ready result it wrote"""


SUBCOMMANDS: dict[str, Subcommand] = {}


def register(command: Subcommand) -> Subcommand:
    """Add ``command`` to :data:`SUBCOMMANDS` (replacing one of the same name)."""
    SUBCOMMANDS[command.name] = command
    return command


def _out_dir(args: argparse.Namespace) -> Path:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")


def _save(plot: Callable[..., object], *args: object) -> None:
    """Draw with a :mod:`railmodels.plotting` helper (which saves to the last argument), then close."""
    import matplotlib.pyplot as plt

    plt.close(plot(*args))


# --------------------------------------------------------------------------- mr-loops
def _configure_mr(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", choices=("spencer", "rail"), default="spencer",
                   help="parameter set: Spencer 1997 or the rail-sized x10 scaling (default spencer)")
    p.add_argument("--amplitude", type=float, default=6.35e-3, help="displacement amplitude [m] (6.35e-3)")
    p.add_argument("--frequency", type=float, default=10.0, help="excitation frequency [Hz] (10)")
    p.add_argument("--voltages", type=float, nargs="+", default=[0.0, 0.75, 1.5, 2.25],
                   help="constant command voltages [V] (0 0.75 1.5 2.25)")
    p.add_argument("--no-plot", action="store_true", help="do not write mr_loops.png")


def _run_mr(args: argparse.Namespace) -> dict:
    from .mr_damper import mr_parameters
    from .mr_loops import steady_loops

    out = _out_dir(args)
    loops = steady_loops(mr_parameters(args.params), args.amplitude, args.frequency, args.voltages)
    data = {"params": args.params, "amplitude": args.amplitude, "frequency": args.frequency,
            "cycle": 6, "loops": [lp.as_dict() for lp in loops]}
    _write_json(out / "mr_loops.json", data)
    if not args.no_plot:
        from .plotting import plot_mr_loops

        _save(plot_mr_loops, loops, out / "mr_loops.png")
    return data


# --------------------------------------------------------------------------- stability
def _configure_stability(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", choices=("7dof", "17dof"), default="17dof", help="model (default 17dof)")
    p.add_argument("--v-min", type=float, default=1.0, help="lowest speed of the sweep [m/s]")
    p.add_argument("--v-max", type=float, default=200.0, help="highest speed of the sweep [m/s]")
    p.add_argument("--n-grid", type=int, default=60, help="number of sweep speeds")
    p.add_argument("--no-plot", action="store_true", help="do not write stability.png")


def _run_stability(args: argparse.Namespace) -> dict:
    from .model import build_model
    from .stability import critical_speed, speed_sweep
    from .vehicles import STUDY_SPEED

    out = _out_dir(args)
    model = build_model(args.model)
    crit = critical_speed(model, v_min=args.v_min, v_max=args.v_max, n_grid=args.n_grid)
    speeds = np.linspace(args.v_min, args.v_max, args.n_grid)
    sweep = speed_sweep(model, speeds)
    data = {"model": args.model, "vehicle": model.vehicle.name, "critical_speed": crit.speed,
            "critical_frequency": crit.frequency, "found": crit.found, "message": crit.message,
            "study_speed": STUDY_SPEED[args.model], "speeds": speeds.tolist(),
            "least_damping_ratio": sweep.least_damping.tolist(), "max_real_part": sweep.max_real.tolist(),
            "min_least_damping_ratio": float(sweep.least_damping.min())}
    _write_json(out / "stability.json", data)
    if not args.no_plot:
        from .plotting import plot_stability_map

        _save(plot_stability_map, sweep, crit.speed if crit.found else None, out / "stability.png")
    return data


# --------------------------------------------------------------------------- passive
def _configure_passive(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", choices=("7dof", "17dof"), default="17dof", help="model (default 17dof)")
    p.add_argument("--speed", type=float, default=None, help="speed [m/s] (default: the study speed)")
    p.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (5)")
    p.add_argument("--dt", type=float, default=2e-3, help="time step [s] (0.002)")
    p.add_argument("--track", default="periodic",
                   help="'periodic' (thesis eqs. 3.12-3.13, defaults) or a spectrum name (ore-high, fra-5)")
    p.add_argument("--seed", type=int, default=0, help="seed of a random track (0)")
    p.add_argument("--no-plot", action="store_true", help="do not write passive.png")


def _run_passive(args: argparse.Namespace) -> dict:
    from .indices import index_terms
    from .model import build_model
    from .simulate import simulate
    from .track import PeriodicTrack, random_track

    out = _out_dir(args)
    model = build_model(args.model, speed=args.speed)
    track = PeriodicTrack() if args.track == "periodic" else random_track(args.track, rng=args.seed)
    t = np.arange(0.0, args.duration + 0.5 * args.dt, args.dt)
    sim = simulate(model, t, track)
    index = "4.1a" if args.model == "7dof" else "4.2a"
    bodies = ("acceleration",) if index == "4.1a" else ("acceleration", "displacement")
    rms = {name: float(np.sqrt(np.mean(sim.output(name) ** 2)))
           for name, _ in index_terms(model, index)}
    data = {"model": args.model, "vehicle": model.vehicle.name, "speed": model.speed,
            "track": args.track, "duration": args.duration, "dt": args.dt,
            "indices": {f"{index}:{b}": sim.index(index, body=b) for b in bodies}, "rms": rms}
    _write_json(out / "passive.json", data)
    if not args.no_plot:
        from .plotting import plot_time_histories

        names = (["acc:y_t1", "acc:psi_t1", "acc:theta_t1"] if args.model == "7dof"
                 else ["acc:y_c", "acc:psi_c", "acc:theta_c", "defl:sy_t1_r"])
        _save(plot_time_histories, sim, names, out / "passive.png")
    return data


register(Subcommand("mr-loops", "steady-state MR damper hysteresis loops (thesis Fig. 4.1)",
                    _configure_mr, _run_mr))
register(Subcommand("stability", "critical speed and damping over a speed grid", _configure_stability,
                    _run_stability))
register(Subcommand("passive", "passive response to the default track, with the thesis indices",
                    _configure_passive, _run_passive))


def build_parser() -> argparse.ArgumentParser:
    """The ``rail-codesign`` parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="rail-codesign",
        description="Rail-vehicle models for suspension co-design: MR damper loops, stability, passive response.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for cmd in SUBCOMMANDS.values():
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        cmd.configure(p)
        if not any(a.dest == "out" for a in p._actions):
            p.add_argument("--out", required=True, help="output directory (created if missing)")
        p.add_argument("--quiet", action="store_true", help="print nothing")
        p.set_defaults(_run=cmd.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rail-codesign`` with ``argv`` (default: the process arguments); returns the exit code."""
    from .errors import RailModelsError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        data = args._run(args)
    except RailModelsError as e:
        parser.exit(2, f"rail-codesign {args.command}: error: {e}\n")
    if not args.quiet:
        keys = [k for k in ("critical_speed", "study_speed", "indices", "loops") if k in data]
        summary = {k: data[k] for k in keys if k != "loops"}
        if "loops" in data:
            summary["loops"] = [(lp["voltage"], round(lp["force_max"], 1), round(lp["force_min"], 1))
                                for lp in data["loops"]]
        print(f"rail-codesign {args.command}: wrote {args.out}" + (f" {json.dumps(summary)}" if summary else ""))
    return 0


from . import study_cli  # noqa: E402,F401  (registers the co-design subcommands)
from . import tables_cli  # noqa: E402,F401  (registers table-7dof, table-primary)
