"""Bryson–Denham (Bryson & Ho 1975, pp. 120–123) from Python and from a problem file.

min ∫ ½u² dt  s.t.  x1' = x2, x2' = u, x(0) = (0, 1), x(1) = (0, −1), x1(t) ≤ ℓ = 1/9.
The optimum is 4/(9ℓ) = 4. Run ``python examples/bryson_denham.py [--plot out.png]``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import dtqp

ELL = 1 / 9


def build() -> dtqp.LQProblem:
    return dtqp.LQProblem(
        t0=0.0, tf=1.0, A=[[0, 1], [0, 0]], B=[[0], [1]],
        lagrange=[("u", "u", [[0.5]])],
        bounds=[("x0", [0, 1], [0, 1]), ("xf", [0, -1], [0, -1]), ("x", [None, None], [ELL, None])],
        name="bryson-denham")


def main(argv: list[str] | None = None) -> dtqp.Solution:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", type=Path, help="save a plot of x1, x2, u to this PNG")
    args = parser.parse_args(argv)
    sol = dtqp.solve(build(), nt=1000, defects="HS", quadrature="CQHS")
    print(sol.summary())
    print(f"objective {sol.objective:.9f} vs exact 4 (rel err {abs(sol.objective - 4) / 4:.1e})")
    from_file = dtqp.load_problem(Path(__file__).parent / "problems" / "bryson-denham.json")
    sol_file = dtqp.solve(from_file, nt=100)  # DTQP default: TR defects, CTR quadrature, equidistant mesh
    print(f"from the JSON file, TR/CTR/ED nt=100: {sol_file.objective:.10f}")
    if args.plot:
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(3, 1, sharex=True, figsize=(6, 6))
        for a, y, label in zip(ax, (sol.X[:, 0], sol.X[:, 1], sol.U[:, 0]), ("x1", "x2", "u")):
            a.plot(sol.t, y)
            a.set_ylabel(label)
        ax[0].axhline(ELL, ls="--", color="k", lw=0.8)
        ax[-1].set_xlabel("t")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
    return sol


if __name__ == "__main__":
    main()
