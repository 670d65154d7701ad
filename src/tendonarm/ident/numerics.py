"""Numerical helpers that every part of the identification shares.

The torque-domain fit measure (:func:`nrmse_fit`), a BLAS-free sum of products
(:func:`sum_of_products`, see docs/develop.md "No BLAS in hot paths") and the
conversions of results to JSON (:func:`json_number`, :func:`jsonable`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["json_number", "jsonable", "nrmse_fit", "sum_of_products"]


def nrmse_fit(y: Any, yhat: Any) -> float:
    """MATLAB-style fit: ``100 (1 - ||y - yhat|| / ||y - mean(y)||)`` [%].

    100 % is a perfect fit, 0 % no better than the mean; it can be negative.

    Parameters
    ----------
    y, yhat : array_like, shape (N,)

    Returns
    -------
    float
        NaN if ``yhat`` is not finite or ``y`` is constant.
    """
    y = np.asarray(y, dtype=float)
    yhat = np.asarray(yhat, dtype=float)
    d = y - y.mean()
    den = math.sqrt(sum_of_products(d, d))
    if den == 0 or not np.all(np.isfinite(yhat)):
        return math.nan
    e = y - yhat
    return 100.0 * (1.0 - math.sqrt(sum_of_products(e, e)) / den)


def sum_of_products(a: np.ndarray, b: np.ndarray) -> float:
    """``sum(a * b)`` without BLAS.

    ``np.dot`` of more than ~10^4 doubles wakes OpenBLAS's threads, which then spin
    for milliseconds and, on a busy machine, take the core the caller needs (a fit
    measured 87 ms instead of 8 ms that way); einsum's own loop never does.
    """
    return float(np.einsum("i,i->", a, b))


def json_number(x: Any) -> float | None:
    """JSON-safe float: None for NaN/inf/None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, bool | str) or obj is None:
        return obj
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return json_number(obj)
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    return str(obj)
