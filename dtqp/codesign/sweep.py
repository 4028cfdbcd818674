"""Evaluate a function over many points — serially, or on any ``concurrent.futures.Executor``.

Sweeps over speeds, plant grids, force limits or multistart points outgrow one machine quickly. Pass an
executor: ``ProcessPoolExecutor`` on one machine, or a Dask cluster's ``Client(...).get_executor()``::

    from dask.distributed import Client
    with Client("tcp://scheduler:8786") as client:        # or Client() for a local cluster
        results = dtqp.codesign.sweep(run_case, speeds, executor=client.get_executor())

The function and its arguments must be picklable (module-level functions, plain data) for process pools
and Dask. Results come back in the order of ``points``.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor
from typing import Any, TypeVar

T = TypeVar("T")


def sweep(function: Callable[[Any], T], points: Iterable[Any], executor: Executor | None = None,
          verbose: int = 0, label: str = "sweep") -> list[T]:
    """``[function(p) for p in points]``, optionally on an executor, with a progress line when verbose.

    Parameters
    ----------
    function : called with one point.
    points : the sweep points.
    executor : ``None`` runs serially in this process; otherwise ``executor.submit`` is used.
    verbose : 0 silent; 1 a progress line on stderr updated as points finish.
    label : prefix of the progress line.
    """
    pts: Sequence[Any] = list(points)
    start = time.perf_counter()
    results: list[Any] = [None] * len(pts)

    def report(done: int) -> None:
        if verbose:
            sys.stderr.write(f"\r{label}: {done}/{len(pts)} done, {time.perf_counter() - start:.1f} s")
            if done == len(pts):
                sys.stderr.write("\n")
            sys.stderr.flush()

    if executor is None:
        for i, p in enumerate(pts):
            results[i] = function(p)
            report(i + 1)
        return results
    futures = {executor.submit(function, p): i for i, p in enumerate(pts)}
    from concurrent.futures import as_completed
    done = 0
    for fut in as_completed(futures):
        results[futures[fut]] = fut.result()
        done += 1
        report(done)
    return results
