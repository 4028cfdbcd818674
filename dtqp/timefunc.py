"""Matrix-valued functions of time: constants, vectorized callables and safe expression strings.

A :class:`TimeMatrix` is evaluated on a time vector ``t`` of shape ``(n,)`` and returns an array of shape
``(n, rows, cols)``. Problem data (``A, B, G, d``, objective weights, bounds, constraint coefficients) are all
stored as time matrices, so transcription code never branches on how the user wrote them.

Expression strings (the ``peer-case/v1`` problem-file format) are parsed with :mod:`ast` and evaluated against a
whitelist of numpy functions; anything else — attribute access, calls to other names, subscripts,
comprehensions — is rejected before evaluation.
"""
from __future__ import annotations

import ast
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ExpressionError, ValidationError

_FUNCTIONS: dict[str, Callable[..., Any]] = {
    name: getattr(np, name)
    for name in (
        "sin", "cos", "tan", "exp", "log", "sqrt", "abs", "maximum", "minimum", "where", "sinh", "cosh",
        "tanh", "arctan", "arcsin", "arccos", "arctan2", "log10", "sign", "heaviside", "clip", "floor", "ceil",
    )
}
_CONSTANTS = {"pi": np.pi, "e": np.e, "inf": np.inf}
_ALLOWED_NODES = (
    ast.Expression, ast.BinOp, ast.UnaryOp, ast.Compare, ast.BoolOp, ast.Call, ast.Name, ast.Load,
    ast.Constant, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.Mod, ast.FloorDiv, ast.USub, ast.UAdd,
    ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq, ast.And, ast.Or,
)


def compile_expression(text: str, name: str = "expression") -> Callable[[NDArray[np.float64]], NDArray]:
    """Compile a numpy expression in ``t`` into a vectorized function after checking it against a whitelist.

    Parameters
    ----------
    text : expression such as ``"2*exp(-t)"`` or ``"15 - (t-4)**4"``; names allowed: ``t``, the numpy
        functions in ``dtqp.timefunc.allowed_names()`` and the constants ``pi``, ``e``, ``inf``.
    name : argument name used in error messages.

    Returns
    -------
    A function of ``t`` (array of shape ``(n,)``) returning an array broadcastable to ``(n,)``.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"{name} must be a valid numpy expression in t; got {text!r} ({exc.msg})") from exc
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED_NODES):
            raise ExpressionError(
                f"{name} may use only arithmetic, comparisons and calls of whitelisted numpy functions; "
                f"got {type(node).__name__} in {text!r}")
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS):
            raise ExpressionError(f"{name} may call only {sorted(_FUNCTIONS)}; got {ast.unparse(node.func)!r} "
                                  f"in {text!r}")
        if isinstance(node, ast.Call) and node.keywords:
            raise ExpressionError(f"{name} may not use keyword arguments; got {text!r}")
        if isinstance(node, ast.Name) and node.id not in _FUNCTIONS and node.id not in _CONSTANTS \
                and node.id != "t":
            raise ExpressionError(f"{name} may use the names t, {sorted(_CONSTANTS)} and {sorted(_FUNCTIONS)}; "
                                  f"got unknown name {node.id!r} in {text!r}")
        if isinstance(node, ast.Constant) and not isinstance(node.value, (int, float)):
            raise ExpressionError(f"{name} may contain only numeric constants; got {node.value!r} in {text!r}")
    code = compile(tree, f"<{name}>", "eval")
    namespace = {"__builtins__": {}, **_FUNCTIONS, **_CONSTANTS}

    def evaluate(t: NDArray[np.float64]) -> NDArray:
        return eval(code, namespace, {"t": t})  # noqa: S307 - the AST is whitelisted above

    return evaluate


def allowed_names() -> list[str]:
    """Names a time-expression string may use besides ``t``."""
    return sorted(_FUNCTIONS) + sorted(_CONSTANTS)


@dataclass(frozen=True, eq=False)
class TimeMatrix:
    """A ``(rows, cols)`` matrix that is constant or depends on time.

    Build one with :func:`as_time_matrix`. ``value`` is the constant matrix, or ``None`` when the matrix
    varies; ``func`` maps ``t`` of shape ``(n,)`` to ``(n, rows, cols)``.
    """

    shape: tuple[int, int]
    value: NDArray | None
    func: Callable[[NDArray[np.float64]], NDArray] | None = None
    source: Any = None  # what the user gave (kept for problem files)

    @property
    def is_constant(self) -> bool:
        return self.value is not None

    def __call__(self, t: ArrayLike) -> NDArray:
        """Evaluate at the times ``t``; returns ``(n, rows, cols)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.value is not None:
            return np.broadcast_to(self.value, (t.size, *self.shape))
        out = np.asarray(self.func(t))
        if out.shape == self.shape:
            out = np.broadcast_to(out, (t.size, *self.shape))
        if out.shape != (t.size, *self.shape):
            raise ValidationError(f"time function must return shape {(t.size, *self.shape)} for {t.size} time "
                                  f"points; got {out.shape}")
        return out

    def nonfinite_check(self, t: NDArray[np.float64], name: str) -> None:
        """Raise if the matrix takes a NaN or Inf value at any of the times ``t``."""
        values = self(t)
        if not np.all(np.isfinite(values)):
            k = int(np.argwhere(~np.isfinite(values))[0, 0])
            raise ValidationError(f"{name} must be finite; got a NaN or Inf at t={t[min(k, t.size - 1)]:g}")


def _from_entries(entries: NDArray, name: str) -> TimeMatrix:
    """Build a time matrix from a 2-D object array of numbers and expression strings."""
    shape = entries.shape
    compiled = {}
    const = np.zeros(shape)
    for (i, j), entry in np.ndenumerate(entries):
        if isinstance(entry, str):
            compiled[i, j] = compile_expression(entry, f"{name}[{i}][{j}]")
        elif entry is None:
            const[i, j] = 0.0
        else:
            const[i, j] = float(entry)
    if not compiled:
        return TimeMatrix(shape, const, source=entries.tolist())

    def evaluate(t: NDArray[np.float64]) -> NDArray:
        out = np.broadcast_to(const, (t.size, *shape)).copy()
        for (i, j), f in compiled.items():
            out[:, i, j] = np.broadcast_to(np.asarray(f(t), dtype=float), t.shape)
        return out

    return TimeMatrix(shape, None, evaluate, source=entries.tolist())


def as_time_matrix(data: Any, name: str, shape: tuple[int, int] | None = None,
                   vector: bool = False) -> TimeMatrix:
    """Convert user data into a :class:`TimeMatrix`.

    Parameters
    ----------
    data : a number, array, nested list (entries may be expression strings), a callable ``f(t)`` returning
        ``(n, rows, cols)`` (or ``(n, rows)`` when ``vector``), or an existing time matrix.
    name : argument name for error messages.
    shape : required ``(rows, cols)``; ``None`` accepts any 2-D shape.
    vector : treat 1-D data as a column vector ``(rows, 1)`` instead of a row.
    """
    if isinstance(data, TimeMatrix):
        tm = data
    elif callable(data):
        if shape is None:
            raise ValidationError(f"{name} given as a callable needs a known shape")
        func = data
        rows, cols = shape

        def evaluate(t: NDArray[np.float64]) -> NDArray:
            out = np.asarray(func(t))
            if vector and cols == 1 and out.shape == (t.size, rows):
                out = out[:, :, None]
            return out

        tm = TimeMatrix(shape, None, evaluate, source=data)
    else:
        numeric = isinstance(data, np.ndarray) and data.dtype.kind in "biuf"  # no entry-wise string check
        arr = np.array(data, dtype=float if numeric else object)
        if arr.ndim == 0:
            arr = arr.reshape(1, 1)
        elif arr.ndim == 1:
            arr = arr.reshape(-1, 1) if vector else arr.reshape(1, -1)
        if arr.ndim != 2:
            raise ValidationError(f"{name} must be a 2-D matrix; got an array with {arr.ndim} dimensions")
        if not numeric and any(isinstance(v, str) for v in arr.flat):
            tm = _from_entries(arr, name)
        else:
            try:
                value = np.array(arr, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ValidationError(f"{name} must contain numbers or expression strings; got {data!r}") from exc
            if not np.all(np.isfinite(value)):
                raise ValidationError(f"{name} must be finite; got a NaN or Inf entry")
            value.setflags(write=False)
            tm = TimeMatrix(value.shape, value, source=data)
    if shape is not None and tm.shape != tuple(shape):
        raise ValidationError(f"{name} must have shape {tuple(shape)}; got {tm.shape}")
    return tm


def zeros(shape: tuple[int, int]) -> TimeMatrix:
    """A constant zero time matrix."""
    value = np.zeros(shape)
    value.setflags(write=False)
    return TimeMatrix(shape, value, source=value.tolist())
