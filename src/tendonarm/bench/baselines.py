"""Baseline implementations of the RLS and the off-line fits, written the straightforward way.

All of them do exactly the work of tendonarm's versions, so that their
results can be compared (the benchmark checks the estimates agree):

* :func:`numpy_rls`: RLS with exponential forgetting, one sample at a time
  on numpy arrays (what one writes first with numpy).
* :func:`python_rls`: the same for two parameters in plain Python floats.
* :func:`scipy_svf_ls`: the SVF least squares with ``scipy.signal.lfilter``
  and ``numpy.linalg.lstsq``.
* :func:`scipy_output_error`: the output-error fit with the model simulated
  by ``scipy.signal.lfilter`` (zero-order hold) inside
  ``scipy.optimize.least_squares``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "numpy_rls",
    "python_rls",
    "python_rls_update",
    "scipy_output_error",
    "scipy_svf_ls",
]


def numpy_rls(G: np.ndarray, y: np.ndarray, beta: float, P0: float) -> np.ndarray:
    """Exponentially forgetting RLS (6.1)-(6.4) with numpy, one sample per iteration.

    Parameters
    ----------
    G : ndarray, shape (n_samples, n)
    y : ndarray, shape (n_samples,)
    beta : float
        Forgetting factor.
    P0 : float
        Initial covariance ``P0 * I``.

    Returns
    -------
    alpha : ndarray, shape (n,)
    """
    n = G.shape[1]
    alpha = np.zeros(n)
    P = P0 * np.eye(n)
    for k in range(G.shape[0]):
        g = G[k]
        Pg = P @ g
        K = Pg / (beta + g @ Pg)
        alpha = alpha + K * (y[k] - g @ alpha)
        P = (P - np.outer(K, Pg)) / beta
        P = 0.5 * (P + P.T)
    return alpha


def python_rls_update(s: list, g0: float, g1: float, y: float, beta: float) -> float:
    """One two-parameter RLS step on ``s = [a0, a1, p00, p01, p11]`` in plain floats."""
    a0, a1, p00, p01, p11 = s
    v0 = p00 * g0 + p01 * g1
    v1 = p01 * g0 + p11 * g1
    c = 1.0 / (beta + g0 * v0 + g1 * v1)
    e = y - (g0 * a0 + g1 * a1)
    k0 = c * v0
    k1 = c * v1
    s[0] = a0 + k0 * e
    s[1] = a1 + k1 * e
    s[2] = (p00 - k0 * v0) / beta
    s[3] = (p01 - k0 * v1) / beta
    s[4] = (p11 - k1 * v1) / beta
    return e


def python_rls(g0: list, g1: list, y: list, beta: float, P0: float) -> list:
    """:func:`python_rls_update` over lists of floats; returns ``[a0, a1]``."""
    s = [0.0, 0.0, P0, 0.0, P0]
    upd = python_rls_update
    for u0, u1, yk in zip(g0, g1, y, strict=True):
        upd(s, u0, u1, yk, beta)
    return s[:2]


def _svf_filters(wf: float, T: float):
    """Tustin ``wf^2/(s + wf)^2`` and ``s wf^2/(s + wf)^2`` as (b, a) pairs."""
    import scipy.signal

    b0, a0 = scipy.signal.bilinear([wf**2], [1.0, 2 * wf, wf**2], fs=1.0 / T)
    b1, a1 = scipy.signal.bilinear([wf**2, 0.0], [1.0, 2 * wf, wf**2], fs=1.0 / T)
    return (b0, a0), (b1, a1)


def scipy_svf_ls(q: np.ndarray, tau: np.ndarray, T: float, wf: float, skip: int):
    """``tau_f = Ke q_f + De (s q)_f`` by lfilter and lstsq; rows before ``skip`` dropped.

    Returns
    -------
    (Ke, De) : tuple of float
    """
    import scipy.signal

    (b0, a0), (b1, a1) = _svf_filters(wf, T)
    zi0 = scipy.signal.lfilter_zi(b0, a0)
    zi1 = scipy.signal.lfilter_zi(b1, a1)
    qf, _ = scipy.signal.lfilter(b0, a0, q, zi=zi0 * q[0])
    dqf, _ = scipy.signal.lfilter(b1, a1, q, zi=zi1 * q[0])
    tf, _ = scipy.signal.lfilter(b0, a0, tau, zi=zi0 * tau[0])
    G = np.column_stack([qf, dqf])[skip:]
    sol, *_ = np.linalg.lstsq(G, tf[skip:], rcond=None)
    return float(sol[0]), float(sol[1])


def scipy_output_error(q: np.ndarray, tau: np.ndarray, T: float, start: tuple[float, float]):
    """Output error of ``q = 1/(De s + Ke) tau`` (ZOH, lfilter) by scipy's least_squares.

    Returns
    -------
    (Ke, De, nfev) : tuple
    """
    import scipy.optimize
    import scipy.signal

    def simulate(th):
        Ke, De = th
        a = math.exp(-Ke / De * T)
        b = (1.0 - a) / Ke
        # x(k+1) = a x(k) + b tau(k) from x(0) = q(0): with b = [0, b] the state is x itself
        x, _ = scipy.signal.lfilter([0.0, b], [1.0, -a], tau, zi=np.array([q[0]]))
        return x

    sol = scipy.optimize.least_squares(
        lambda th: q - simulate(th),
        np.asarray(start, dtype=float),
        jac="3-point",
        bounds=([1e-9, 1e-9], [np.inf, np.inf]),
        x_scale=np.abs(np.asarray(start, dtype=float)),
        method="trf",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )
    return float(sol.x[0]), float(sol.x[1]), int(sol.nfev)
