"""Least squares on state-variable-filtered signals: :func:`fit_least_squares`.

``tau_f = Ke q_f + De (s q)_f (- Ke q_c)`` (:mod:`tendonarm.ident.signals.regressors`),
with the covariance of the SVF-coloured residual (thesis 5.3).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from tendonarm.ident.diagnostics.result import IdentificationResult
from tendonarm.ident.numerics import sum_of_products
from tendonarm.ident.offline.context import LogContext, log_context, make_result, svf_cut_for
from tendonarm.ident.options import LogOptionError
from tendonarm.ident.signals import regressors as rg
from tendonarm.ident.signals.svf import svf_adjoint_kernel

__all__ = [
    "fit_least_squares",
    "gram",
    "physical_stds",
    "svf_least_squares",
    "weighted_covariance",
]


def gram(X: np.ndarray, Y: np.ndarray | None = None) -> np.ndarray:
    """``X^T Y`` (``X^T X`` without Y) for tall, thin X and Y, shapes (N, n) -> (n, n).

    Column by column through :func:`sum_of_products`: a matrix product of
    ~10^4 rows would go to (threaded) BLAS (see there). The columns are read in
    place (einsum buffers a strided column in small pieces): no copy of X or Y.
    """
    n, m = X.shape[1], (X if Y is None else Y).shape[1]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            if Y is None and j < i:
                out[i, j] = out[j, i]
            else:
                out[i, j] = sum_of_products(X[:, i], (X if Y is None else Y)[:, j])
    return out


def _adjoint_filter(X: np.ndarray, reg: rg.Regression) -> np.ndarray:
    """``H^T X`` for the SVF ``H`` that filtered y (rows outside start:stop are zero).

    Shape (n, X.shape[1]), in Fortran order (each column contiguous, for :func:`gram`).
    """
    Phi, g0, g1 = reg.filter
    out = np.empty((reg.Gamma.shape[0], X.shape[1]), order="F")
    for j in range(X.shape[1]):
        svf_adjoint_kernel(X[:, j], reg.start, Phi, g0, g1, out[:, j])
    return out


def weighted_covariance(
    G: np.ndarray, w: np.ndarray | None, sigma2: float, reg: rg.Regression | None
) -> np.ndarray:
    """Sandwich covariance of the (weighted) LS estimate for white noise of variance sigma2.

    ``cov = sigma2 S^-1 M S^-1`` with ``S = G^T W G`` and ``M = (H^T W G)^T (H^T W G)``
    where H is the SVF that coloured the noise in y (identity for unfiltered y);
    ``w`` None: all rows weigh 1.
    """
    WG = G if w is None else G * w[:, None]
    scale = np.sqrt(np.diag(gram(G)))
    scale[scale == 0] = 1.0
    outer = np.outer(scale, scale)
    S = gram(WG, G) / outer
    if reg is not None and reg.filter is not None:
        M = gram(_adjoint_filter(WG, reg)) / outer
    else:
        M = gram(WG) / outer
    try:
        Si = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return np.full((G.shape[1], G.shape[1]), np.nan)
    return sigma2 * (Si @ M @ Si) / np.outer(scale, scale)


def physical_stds(alpha, cov, offset):
    """Standard deviations of (Ke, De, q_c) from the SVF parameters [Ke, De, -Ke q_c]."""
    Ke_std = math.sqrt(max(cov[0, 0], 0.0))
    De_std = math.sqrt(max(cov[1, 1], 0.0))
    if not offset:
        return Ke_std, De_std, None
    Ke, c = alpha[0], alpha[2]
    J = np.array([c / Ke**2, 0.0, -1.0 / Ke])  # q_c = -c / Ke
    return Ke_std, De_std, math.sqrt(max(float(J @ cov @ J), 0.0))


def svf_least_squares(ctx: LogContext, offset: bool, svf_cut, derivative: str):
    wf = svf_cut_for(ctx.f99, ctx.T) if svf_cut is None else float(svf_cut)
    reg = rg.svf_regression(ctx.q, ctx.tau, ctx.T, wf, offset, derivative=derivative)
    G, y = reg.valid()
    if G.shape[0] < G.shape[1] + 2:
        raise LogOptionError(
            f"too few samples after the SVF settles ({G.shape[0]}); use a longer log or a "
            "larger {svf_cut}"
        )
    scale = np.sqrt(np.diag(gram(G)))
    scale[scale == 0] = 1.0
    # min |G a - y| from the R factor of [G / scale, y], accumulated over row blocks
    # (no (N, n) copy): R = [[R_11, r], [0, rho]] gives R_11 (scale a) = r. lstsq on R_11
    # with the rank cut-off lstsq would use on G (same singular values).
    k = G.shape[1]
    R = rg.r_factor(G, scale, y)
    rcond = np.finfo(float).eps * max(G.shape)
    sol, *_ = np.linalg.lstsq(R[:k, :k], R[:k, k], rcond=rcond)
    alpha = sol / scale
    return reg, alpha


def fit_least_squares(
    t: Any,
    q: Any,
    tau: Any,
    offset: bool = False,
    svf_cut: float | None = None,
    *,
    derivative: str = "central",
    resample: bool = False,
) -> IdentificationResult:
    """Least squares on state-variable-filtered signals: ``tau_f = Ke q_f + De (s q)_f``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time [s], uniformly sampled.
    q : array_like, shape (N,)
        Joint angle [rad].
    tau : array_like, shape (N,)
        External torque [Nm].
    offset : bool
        Estimate the contact angle q_c (regressor 1).
    svf_cut : float, optional
        SVF bandwidth ``wf`` [rad/s]; default :func:`default_svf_cut`.
    derivative : {"central", "svf"}
        How ``(s q)_f`` is formed (:func:`~tendonarm.ident.signals.regressors.svf_regression`).
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.

    Returns
    -------
    IdentificationResult
        Standard deviations from the sandwich covariance
        ``sigma^2 S^-1 (H^T G)^T (H^T G) S^-1`` (``S = G^T G``), which accounts for
        the SVF ``H`` colouring the white sensor noise in ``tau_f``; ``sigma^2``
        is the variance of the torque residual.

    See Also
    --------
    fit_output_error, fit_recursive : the thesis's other estimators.
    state_variable_filter : the SVF of the regression.

    References
    ----------
    .. [1] The thesis (docs/design.md), 5.3.
    .. [2] Young, Automatica 17(1), 23-39, 1981 (the SVF).
    .. [3] Garnier, Mensler & Richard, Int. J. Control 76(13), 1337-1357, 2003.
    .. [4] Ljung, System Identification, 2nd ed., 1999, chapter 7.
    """
    ctx = log_context(t, q, tau, resample)
    reg, alpha = svf_least_squares(ctx, offset, svf_cut, derivative)
    reg = dataclasses.replace(reg, y=np.empty(0))  # free y_f (a log's length): not needed now
    Ke, De, q_c = rg.svf_to_physical(alpha, offset)
    Ke, De = float(Ke), float(De)
    q_c = None if q_c is None else float(q_c)
    G, _ = reg.valid()
    n_par = G.shape[1]
    cov = weighted_covariance(G, None, ctx.sigma2(Ke, De, q_c, n_par), reg)
    details = {
        "svf_cut": reg.svf_cut,
        "derivative": derivative,
        "condition_number": rg.regression_condition(G),
        "rows": int(G.shape[0]),
    }
    return make_result(ctx, "ls", Ke, De, q_c, physical_stds(alpha, cov, offset), details)
