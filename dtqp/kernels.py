r"""Compiled loops over the stored entries of a CSC matrix, with NumPy twins of the same result.

The Ruiz equilibration of :mod:`dtqp.scaling` passes over every stored entry of ``H`` and ``A_eq`` several
times: per-column and per-row maxima of ``|diag(r) M diag(c)|`` and the scaled values
``factor · r_i m_ij c_j``. In NumPy each pass is a gather, a product and a reduction over arrays of the size of
``nnz`` (and a scatter for the row maxima); compiled, the column and the row maxima are one pass.

Both implementations evaluate the same floating-point operations in the same order, so their results are
equal bit for bit (maxima are exact under the monotone rounding of a product by one factor; see
:class:`dtqp.scaling._Entries`), and which one runs changes no result.

The compiled ones (numba, the ``fast`` extra) cost a fixed time on their first use in a process (importing
numba and loading the machine code from numba's cache, or compiling it the first time). They are used like a
rental that turns into a purchase: for matrices of at least :data:`MIN_ENTRIES` stored entries once the NumPy
twins have spent :data:`COMPILE_AFTER` seconds on such matrices in this process. A single solve is then never
slowed by the first-use cost, and a loop of solves (co-design, sweeps) spends at most about twice what it would
had it known in advance which to use. ``DTQP_NUMBA=0`` in the environment keeps the NumPy twins.
"""
from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Smallest number of stored entries for which the compiled kernels are used.
MIN_ENTRIES = 200_000
#: Time [s] the NumPy twins spend on matrices of at least :data:`MIN_ENTRIES` entries before the compiled kernels
#: take over (about numba's first-use cost in a process).
COMPILE_AFTER = 0.5

_numpy_time = 0.0  # [s] spent by the NumPy twins on matrices of at least MIN_ENTRIES entries in this process

_LOCK = threading.Lock()
_COMPILED: dict[str, Callable[..., Any]] | None = None


def _compile() -> dict[str, Callable[..., Any]]:
    """The numba kernels (compiled on first use, cached on disk by numba); empty without numba."""
    global _COMPILED
    with _LOCK:
        if _COMPILED is not None:
            return _COMPILED
        if os.environ.get("DTQP_NUMBA", "1").strip() in ("0", "false", "no", "off"):
            _COMPILED = {}
            return _COMPILED
        try:
            import numba
        except ImportError:
            _COMPILED = {}
            return _COMPILED
        jit = numba.njit(cache=True, nogil=True)
        _COMPILED = {"maxima": jit(_maxima_loop), "scaled": jit(_scaled_loop)}
        return _COMPILED


def compiled_available() -> bool:
    """Whether the compiled kernels are available (numba installed and not turned off)."""
    return bool(_compile())


def _kernel(name: str, nnz: int, compiled: bool | None) -> Callable[..., Any] | None:
    """The compiled kernel ``name`` to use for a matrix of ``nnz`` entries (``compiled``: force it on or off;
    ``None``: by size and the time spent so far, see the module docstring), or ``None`` for the NumPy twin."""
    if compiled is False or (compiled is None and (nnz < MIN_ENTRIES or _numpy_time < COMPILE_AFTER)):
        return None
    kernels = _compile()
    if compiled and not kernels:
        raise RuntimeError("the compiled kernels need numba (pip install numba, or the 'fast' extra)")
    return kernels.get(name)


def csc_maxima(absdata: NDArray, indices: NDArray, indptr: NDArray, n_rows: int, r: NDArray, c: NDArray,
               rows: bool = True, compiled: bool | None = None) -> tuple[NDArray, NDArray | None]:
    """Per-column and (with ``rows``) per-row maxima of ``|diag(r) M diag(c)|`` for a CSC matrix ``M`` given by
    ``absdata = |M.data|``, ``indices``, ``indptr``; ``r`` must hold powers of two for the row maxima (see the
    module docstring). Empty columns and rows give 0."""
    kernel = _kernel("maxima", absdata.size, compiled)
    if kernel is not None:
        col, row = kernel(absdata, indices, indptr, n_rows, r, c, rows)
        return col, (row if rows else None)
    return _timed(_maxima_numpy, absdata.size, absdata, indices, indptr, n_rows, r, c, rows)


def csc_scaled(data: NDArray, indices: NDArray, indptr: NDArray, r: NDArray, c: NDArray,
               compiled: bool | None = None) -> tuple[NDArray, NDArray]:
    """The values of ``diag(r) M diag(c)`` for a CSC matrix ``M`` (``data``, ``indices``, ``indptr``) and the
    factor ``r_i c_j`` of every stored entry."""
    kernel = _kernel("scaled", data.size, compiled)
    if kernel is not None:
        return kernel(data, indices, indptr, r, c)
    return _timed(_scaled_numpy, data.size, data, indices, indptr, r, c)


def _timed(twin: Callable[..., Any], nnz: int, *args: Any) -> Any:
    """``twin(*args)``, its time added to what the NumPy twins have spent on large matrices."""
    global _numpy_time
    if nnz < MIN_ENTRIES:
        return twin(*args)
    start = time.perf_counter()
    out = twin(*args)
    _numpy_time += time.perf_counter() - start
    return out


# -- the NumPy twins ------------------------------------------------------------------------------------------
def _maxima_numpy(absdata: NDArray, indices: NDArray, indptr: NDArray, n_rows: int, r: NDArray, c: NDArray,
                  rows: bool) -> tuple[NDArray, NDArray | None]:
    counts = np.diff(indptr)
    col = np.zeros(indptr.size - 1)
    if absdata.size:
        nonempty = counts > 0
        gathered = absdata if np.all(r == 1.0) else absdata * r[indices]  # x · 1 = x: no pass for unit factors
        col[nonempty] = np.maximum.reduceat(gathered, indptr[:-1][nonempty])
    col *= c
    if not rows:
        return col, None
    row = np.zeros(n_rows)
    np.maximum.at(row, indices, absdata if np.all(c == 1.0) else absdata * np.repeat(c, counts))
    return col, row * r


def _scaled_numpy(data: NDArray, indices: NDArray, indptr: NDArray, r: NDArray, c: NDArray
                  ) -> tuple[NDArray, NDArray]:
    scale = r[indices]
    scale *= np.repeat(c, np.diff(indptr))
    return data * scale, scale


# -- the loops numba compiles (plain Python on NumPy arrays; also runnable uncompiled) ---------------------
def _maxima_loop(absdata, indices, indptr, n_rows, r, c, rows):  # pragma: no cover - run compiled
    n_cols = indptr.size - 1
    col = np.zeros(n_cols)
    row = np.zeros(n_rows if rows else 0)
    for j in range(n_cols):
        cj = c[j]
        m = 0.0
        for k in range(indptr[j], indptr[j + 1]):
            i = indices[k]
            a = absdata[k]
            v = a * r[i]
            if v > m:
                m = v
            if rows:
                w = a * cj
                if w > row[i]:
                    row[i] = w
        col[j] = cj * m
    for i in range(row.size):
        row[i] *= r[i]
    return col, row


def _scaled_loop(data, indices, indptr, r, c):  # pragma: no cover - run compiled
    out = np.empty(data.size)
    scale = np.empty(data.size)
    for j in range(indptr.size - 1):
        cj = c[j]
        for k in range(indptr[j], indptr[j + 1]):
            s = r[indices[k]] * cj
            scale[k] = s
            out[k] = data[k] * s
    return out, scale
