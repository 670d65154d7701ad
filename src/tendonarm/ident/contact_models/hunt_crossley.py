"""Hunt-Crossley fitted inside the contact segments: :func:`fit_hunt_crossley`.

``tau = k delta^n + lambda delta^n dq`` (Hunt & Crossley 1975), bounded non-linear least
squares by :func:`~tendonarm.ident.contact_models.solver.levenberg_marquardt` from three
starts n = 1, 1.5, 2, one contact angle per segment (:mod:`.fitting`).
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm.ident.contact_models.fitting import (
    N_RANGE,
    ContactData,
    ContactModelFit,
    covariance,
    ill_posed_reason,
    is_binding,
    parameter_summaries,
    weighted_contact_angle,
)
from tendonarm.ident.contact_models.solver import expand, solve_masked
from tendonarm.ident.numerics import nrmse_fit, sum_of_products

__all__ = ["fit_hunt_crossley"]

_NQ = 4  # parameters before the contact angles: k, n, lambda, torque offset


def _hc_parts(theta, data):
    k, n, lam = theta[0], theta[1], theta[2]
    d = data.q - theta[_NQ:][data.sid]
    pos = d > 0.0
    dp = np.where(pos, d, 1.0)
    dn = np.where(pos, dp**n, 0.0)
    ln = np.where(pos, np.log(dp), 0.0)
    g = k + lam * data.dq
    return d, pos, dp, dn, ln, g


def _hc_residual(theta, data, free):
    full = expand(theta, free)
    _, _, _, dn, _, g = _hc_parts(full, data)
    return data.y - full[3] - dn * g


def _hc_jacobian(theta, data, free):
    full = expand(theta, free)
    _, pos, dp, dn, ln, g = _hc_parts(full, data)
    n = full[1]
    m = data.y.size
    J = np.zeros((m, _NQ + data.n_seg))
    J[:, 0] = -dn
    J[:, 1] = -dn * ln * g
    J[:, 2] = -dn * data.dq
    J[:, 3] = -1.0
    dqc = np.where(pos, n * dp ** (n - 1.0) * g, 0.0)  # d(pred)/d(q_c) = -n d^(n-1) g
    J[np.arange(m), _NQ + data.sid] = dqc
    return J[:, free["mask"]]


def _hc_solve(data, theta0, lower, upper, mask):
    return solve_masked(_hc_residual, _hc_jacobian, data, theta0, lower, upper, mask)


def _hc_start(data: ContactData, kv: ContactModelFit | None, n0: float) -> np.ndarray:
    """k and lambda by linear least squares for a given n and contact angles."""
    lowest = np.array([data.q[data.sid == i].min() for i in range(data.n_seg)])
    if kv is not None and kv.params["Ke"] > 0 and all(math.isfinite(v) for v in kv.q_c_segments):
        qc = np.array(kv.q_c_segments)
    else:
        qc = lowest
    # a start strictly below every contact sample, so that every sample has delta > 0
    span = max(float(np.ptp(data.q)), 1e-9)
    qc = np.minimum(qc, lowest - 0.02 * span)
    d = np.maximum(data.q - qc[data.sid], 1e-12)
    dn = d**n0
    A = np.c_[dn, dn * data.dq]
    k, lam = np.linalg.lstsq(A, data.y, rcond=None)[0]
    return np.concatenate(([max(k, 1e-9), n0, max(lam, 0.0), 0.0], qc))


def fit_hunt_crossley(
    data: ContactData,
    *,
    kv: ContactModelFit | None = None,
    fixed: dict | None = None,
    fit_offset: bool = False,
    n_range: tuple[float, float] = N_RANGE,
) -> ContactModelFit:
    """Bounded non-linear least squares of ``tau = k delta^n + lambda delta^n dq``.

    Parameters
    ----------
    data : ContactData
    kv : ContactModelFit, optional
        A Kelvin-Voigt fit of the same data, whose contact angles start the search.
    fixed : dict, optional
        ``{"k":, "n":, "lambda":}`` (and ``"torque_offset"``): only the contact
        angles are fitted (held-out evaluation).
    fit_offset : bool
        Also fit a constant torque offset [Nm] (a continuous contact, where no free
        motion shows the sensor's offset; for n != 1 it is separable from q_c).
    n_range : (float, float)
        Bounds of n.

    Returns
    -------
    ContactModelFit
        ``params`` also holds ``torque_offset`` when it was fitted.

    See Also
    --------
    fit_kelvin_voigt : the linear model on the same samples.
    cross_validate : the comparison on held-out segments.
    hunt_crossley_online : the recursive estimators.

    References
    ----------
    .. [1] Hunt & Crossley, ASME J. Appl. Mech. 42(2), 440-445, 1975.
    .. [2] Haddadi & Hashtrudi-Zaad, IEEE Trans. Robotics 28(3), 555-566, 2012.
    """
    S = data.n_seg
    P = _NQ + S
    lower = np.concatenate(([0.0, n_range[0], 0.0, -np.inf], np.full(S, -np.inf)))
    upper = np.concatenate(([np.inf, n_range[1], np.inf, np.inf], np.full(S, np.inf)))
    mat = np.array([True, True, True, fit_offset])  # material parameters (and offset) free
    if fixed is not None:
        mask = np.concatenate((np.zeros(_NQ, bool), np.ones(S, bool)))
        theta0 = _hc_start(data, kv, float(fixed["n"]))
        theta0[:_NQ] = [fixed["k"], fixed["n"], fixed["lambda"], fixed.get("torque_offset", 0.0)]
        theta, sol = _hc_solve(data, theta0, lower, upper, mask)
    else:
        mask = np.concatenate((mat, np.ones(S, bool)))
        best = None
        for n0 in (1.0, 1.5, 2.0):
            n0 = float(np.clip(n0, *n_range))
            theta, sol = _hc_solve(data, _hc_start(data, kv, n0), lower, upper, mask)
            if best is None or sol.cost < best[1].cost:
                best = (theta, sol)
        theta, sol = best
    all_free = {"mask": np.ones(P, bool), "values": theta}
    r = _hc_residual(theta, data, all_free)
    yhat = data.y - r
    rss = sum_of_products(r, r)
    fit = nrmse_fit(data.y, yhat)
    params = {"k": float(theta[0]), "n": float(theta[1]), "lambda": float(theta[2])}
    names = ("k", "n", "lambda")
    if fit_offset:
        params["torque_offset"] = float(theta[3])
        names = (*names, "torque_offset")
    J = -_hc_jacobian(theta, data, all_free)
    cols = np.flatnonzero(mask)
    active, binding, notes = [], [], []
    if fixed is None:
        checks = [("k", 0, 0.0, ">= 0"), ("lambda", 2, 0.0, ">= 0"),
                  ("n", 1, n_range[0], f">= {n_range[0]:g}"),
                  ("n", 1, n_range[1], f"<= {n_range[1]:g}")]  # fmt: skip
        for name, i, bound, text in checks:
            if abs(theta[i] - bound) > 1e-6 * max(1.0, abs(bound)):
                continue
            active.append(name)
            wide_lo, wide_hi = lower.copy(), upper.copy()
            if i == 1:
                wide_lo[1], wide_hi[1] = 0.05, 10.0
            else:
                wide_lo[i] = -np.inf
            th2, _ = _hc_solve(data, theta, wide_lo, wide_hi, mask)
            fit_free = nrmse_fit(data.y, data.y - _hc_residual(th2, data, all_free))
            notes.append(
                f"{name} held at its bound {text} (without it: {name} = {th2[i]:.4g}, "
                f"fit {fit_free:.1f} % instead of {fit:.1f} %)"
            )
            if is_binding(fit, fit_free):
                binding.append(f"{name} {text} (without it fit {fit_free:.1f} %)")
    cov = np.zeros((P, P))
    cov[np.ix_(cols, cols)] = covariance(J[:, cols], rss, data.y.size)
    # reorder to (material..., q_c...) for the summaries
    keep = [0, 1, 2] + ([3] if fit_offset else [])
    order = keep + list(range(_NQ, P))
    cov = cov[np.ix_(order, order)]
    stds, corr = parameter_summaries(names, params, cov, data, theta[_NQ:], len(keep))
    ill = None if fixed is not None else ill_posed_reason(("k", "n", "lambda"), params, stds, corr)
    n_par = int(np.count_nonzero(mask))
    if not sol.success:
        notes.append(f"the optimizer stopped without converging: {sol.message}")
    return ContactModelFit(
        "hc", params, stds, corr, weighted_contact_angle(theta[_NQ:], data),
        [float(v) for v in theta[_NQ:]], fit, rss, int(data.y.size), n_par, active, binding,
        ill, yhat, notes,
    )  # fmt: skip
