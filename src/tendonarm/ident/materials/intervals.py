"""Confidence intervals that hold when the residuals are coloured.

A fit's usual standard deviations, ``sigma^2 (J^T J)^-1``, assume white
residuals. A force sensor behind a 40 Hz low-pass (the TU/e lever), or a model
error that lasts a whole press, leaves residuals correlated over tens to
hundreds of samples; the usual ± is then too narrow by about the square root of
their correlation time in samples.

- :func:`sandwich_covariance`: the sandwich (Huber 1967, White 1980)
  ``A^-1 B A^-1`` with ``A = J^T J`` and ``B`` the covariance of the score
  ``sum_t J_t e_t`` estimated from sums over blocks of consecutive samples
  inside each contact segment (the batch-means form of a HAC estimator,
  Newey & West 1987; blocks are :data:`BLOCK_CORRELATION_TIMES` correlation times
  long, so that blocks are nearly independent: batch means leave out the covariance
  of neighbouring blocks, which for an AR(1) residual of integrated correlation time
  ``tau`` lowers the variance by about ``2 sum_l l rho_l / (tau L)``, 13 % for the
  TU/e lever's 40 Hz noise at 4 ``tau`` and 6 % at 8; on 100 seeded lever logs of
  each hysteretic law, blocks of 4 ``tau`` (cut to 5.3 by four blocks per contact
  angle) covered the truth in 86-97 of 100 seeds, blocks of 8 ``tau`` in 91-97,
  scripts/materials_synthetic.py and docs/develop.md).
- :func:`correlation_time`: the residual's integrated correlation time in
  samples, which sets the block length.
- :func:`normal_intervals`: ``value ± z sd`` with z for a stated confidence.

- :func:`segment_bootstrap`: whole contact segments resampled with replacement and
  refitted (Efron & Tibshirani 1993, ch. 8: resampling the independent units; here the
  contacts, whose residuals are correlated within and hardly between), percentile
  intervals. It makes no assumption on the residuals' correlation inside a contact, at
  the price of one refit per draw.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "BLOCK_CORRELATION_TIMES",
    "BOOTSTRAP_MIN_SEGMENTS",
    "MIN_BLOCKS_PER_PARAMETER",
    "correlation_time",
    "normal_intervals",
    "resample_segments",
    "sandwich_covariance",
    "segment_bootstrap",
    "white_covariance",
]

#: Block length of the sandwich in residual correlation times (module docstring).
BLOCK_CORRELATION_TIMES = 8.0

#: Fewest blocks per parameter of the sandwich (its block length is cut to give them).
MIN_BLOCKS_PER_PARAMETER = 4

#: Fewest contact segments a segment bootstrap resamples (fewer: the sandwich is kept).
BOOTSTRAP_MIN_SEGMENTS = 5


def correlation_time(e: Any, sid: Any, max_lag: int = 2000) -> float:
    """Integrated correlation time of a residual [samples], ``1 + 2 sum rho_l``.

    The sum runs to the first lag whose autocorrelation is below 0.05; the
    autocorrelation is taken within segments only.

    Parameters
    ----------
    e : array_like, shape (M,)
        Residual.
    sid : array_like of int, shape (M,)
        Segment number of each sample.
    max_lag : int
        Longest lag looked at [samples].

    Returns
    -------
    float
        >= 1.
    """
    e = np.asarray(e, float)
    sid = np.asarray(sid)
    e = e - np.mean(e)
    var = float(np.einsum("i,i->", e, e)) / max(e.size, 1)
    if var <= 0:
        return 1.0
    total = 1.0
    for lag in range(1, min(max_lag, e.size // 4)):
        same = sid[lag:] == sid[:-lag]
        if not np.any(same):
            break
        rho = float(np.einsum("i,i->", e[lag:][same], e[:-lag][same])) / (
            np.count_nonzero(same) * var
        )
        if rho < 0.05:
            break
        total += 2.0 * rho
    return total


def _blocks(sid: np.ndarray, length: int) -> np.ndarray:
    """Block number of each sample: runs of ``length`` samples inside each segment."""
    start = np.concatenate(([True], sid[1:] != sid[:-1]))
    first = np.maximum.accumulate(np.where(start, np.arange(sid.size), 0))
    within = np.arange(sid.size) - first
    key = sid.astype(np.int64) * (sid.size + 1) + within // max(length, 1)
    return np.unique(key, return_inverse=True)[1]


def _inverse(A: np.ndarray) -> np.ndarray:
    """Inverse of an information matrix; a parameter that moves nothing (a zero column,
    e.g. the surface of a segment the law never touches) is inf alone, not everything."""
    out = np.full(A.shape, np.inf)
    live = np.abs(np.diag(A)) > 0
    B = A[np.ix_(live, live)]
    scale = np.sqrt(np.diag(B))
    Bs = B / np.outer(scale, scale)
    if B.size == 0 or np.linalg.cond(Bs) > 1e14:
        return out
    out[np.ix_(live, live)] = np.linalg.inv(Bs) / np.outer(scale, scale)
    return out


def _shared(J: np.ndarray, sid: np.ndarray) -> int:
    """How many parameters the blocks are sized for (each taking
    :data:`MIN_BLOCKS_PER_PARAMETER` blocks): those that move more than one segment, and a
    quarter of one for each that moves a single segment (a segment's own contact angle
    needs one more block, not four: 5 material parameters and 10 contact angles had been
    given blocks of 5 correlation times instead of 8)."""
    if np.unique(sid).size < 2:
        return max(J.shape[1], 1)
    moves = np.zeros((int(sid.max()) + 1, J.shape[1]))
    np.add.at(moves, sid, np.abs(J))
    many = int(np.count_nonzero(np.count_nonzero(moves, axis=0) > 1))
    return max(many + (J.shape[1] - many + MIN_BLOCKS_PER_PARAMETER - 1)
               // MIN_BLOCKS_PER_PARAMETER, 1)  # fmt: skip


def white_covariance(J: Any, e: Any) -> np.ndarray:
    """The usual ``sigma^2 (J^T J)^-1`` (white residuals), shape (P, P).

    Parameters
    ----------
    J : array_like, shape (M, P)
        Jacobian of the prediction with respect to the parameters.
    e : array_like, shape (M,)
        Residual.

    Returns
    -------
    ndarray, shape (P, P)
        inf where ``J^T J`` is singular.
    """
    J = np.asarray(J, float)
    e = np.asarray(e, float)
    m, p = J.shape
    rss = float(np.einsum("i,i->", e, e))
    return rss / max(m - p, 1) * _inverse(np.einsum("ij,ik->jk", J, J))


def sandwich_covariance(
    J: Any, e: Any, sid: Any, block: int | None = None
) -> tuple[np.ndarray, int]:
    """Sandwich covariance of least-squares parameters with block-summed scores.

    Parameters
    ----------
    J : array_like, shape (M, P)
        Jacobian of the prediction with respect to the parameters.
    e : array_like, shape (M,)
        Residual.
    sid : array_like of int, shape (M,)
        Segment number of each sample (blocks never straddle two segments).
    block : int, optional
        Block length [samples]; default :data:`BLOCK_CORRELATION_TIMES` x
        :func:`correlation_time`, at
        least 10, at most half the shortest segment, and short enough to give
        :data:`MIN_BLOCKS_PER_PARAMETER` blocks per parameter that moves several
        segments and one per parameter of a single segment.

    Returns
    -------
    cov : ndarray, shape (P, P)
        inf where ``J^T J`` is singular.
    block : int
        The block length used [samples].
    """
    J = np.asarray(J, float)
    e = np.asarray(e, float)
    sid = np.asarray(sid, np.int64)
    p = J.shape[1]
    if block is None:
        shortest = int(np.min(np.bincount(sid)[np.unique(sid)]))
        block = int(
            min(
                max(10, math.ceil(BLOCK_CORRELATION_TIMES * correlation_time(e, sid))),
                max(shortest // 2, 10),
            )
        )
        # at least 4 blocks per parameter: the score's covariance from fewer is rank
        # deficient (a quasi-static spring in one contact gave 2 blocks and Ke/De
        # correlated -1.0 where the white correlation was 0.0003)
        block = int(max(1, min(block, e.size // (MIN_BLOCKS_PER_PARAMETER * _shared(J, sid)))))
    b = _blocks(sid, block)
    g = J * e[:, None]
    G = np.zeros((int(b.max()) + 1, p))
    np.add.at(G, b, g)
    n_blocks = G.shape[0]
    meat = np.einsum("ij,ik->jk", G, G) * n_blocks / max(n_blocks - p, 1)
    Ainv = _inverse(np.einsum("ij,ik->jk", J, J))
    live = np.isfinite(np.diag(Ainv))
    cov = np.full((p, p), np.inf)
    if np.any(live):
        Al = Ainv[np.ix_(live, live)]
        cov[np.ix_(live, live)] = Al @ meat[np.ix_(live, live)] @ Al
    return cov, block


def normal_intervals(values: dict, stds: dict, level: float = 0.95) -> dict:
    """``{name: [value - z sd, value + z sd]}`` for a two-sided normal interval.

    Parameters
    ----------
    values, stds : dict
        Parameter values and standard deviations by name.
    level : float
        Confidence level, in (0, 1).

    Returns
    -------
    dict
        name -> [low, high] (infinite where the sd is).
    """
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + level / 2.0))
    out = {}
    for name, v in values.items():
        s = stds.get(name, math.inf)
        s = s if s is not None and math.isfinite(s) else math.inf
        out[name] = [v - z * s, v + z * s]
    return out


def resample_segments(data: Any, pick: Any) -> Any:
    """The contact samples of the segments ``pick`` (repeats allowed), renumbered 0..len - 1.

    Parameters
    ----------
    data : ContactData
    pick : array_like of int
        Segment numbers of ``data``, in the order wanted.

    Returns
    -------
    ContactData
        Each picked segment its own segment, in time order of the picks.
    """
    from tendonarm.ident.contact_models import ContactData

    sid = np.asarray(data.sid)
    rows = [np.flatnonzero(sid == int(i)) for i in pick]
    idx = np.concatenate(rows)
    new = np.concatenate([np.full(r.size, j, np.int64) for j, r in enumerate(rows)])
    t = np.concatenate([data.t[r] - data.t[r[0]] + 10.0 * j for j, r in enumerate(rows)])
    return ContactData(t, data.q[idx], data.dq[idx], data.y[idx], new, len(rows))


def segment_bootstrap(
    refit: Any, data: Any, names: Any, *, n_boot: int = 200, level: float = 0.95, rng: Any = 0
) -> tuple[dict, int]:
    """Percentile intervals of parameters refitted on contact segments drawn with replacement.

    Parameters
    ----------
    refit : callable
        ``refit(data, pick) -> dict`` of the parameters fitted to ``data`` (the
        resampled segments; ``pick`` their numbers in the original data, for starting
        values).
    data : ContactData
        The contact samples, at least :data:`BOOTSTRAP_MIN_SEGMENTS` segments.
    names : sequence of str
        The parameters to give intervals of.
    n_boot : int
        Number of draws.
    level : float
        Confidence level, in (0, 1).
    rng : int or numpy.random.Generator
        Seed of the draws.

    Returns
    -------
    intervals : dict
        name -> [low, high], the ``(1 -+ level) / 2`` quantiles of the draws.
    n_ok : int
        The draws whose refit succeeded (a refit that raises is left out).
    """
    gen = np.random.default_rng(rng)
    S = int(data.n_seg)
    draws = []
    for _ in range(n_boot):
        pick = gen.integers(0, S, S)
        try:
            p = refit(resample_segments(data, pick), pick)
        except Exception:
            continue
        draws.append([float(p[n]) for n in names])
    a = (1.0 - level) / 2.0
    out = {}
    D = np.asarray(draws, float).reshape(-1, len(names))
    for j, n in enumerate(names):
        col = D[:, j][np.isfinite(D[:, j])]
        out[n] = [float(np.quantile(col, a)), float(np.quantile(col, 1 - a))] if col.size else [
            -math.inf, math.inf]  # fmt: skip
    return out, len(draws)
