"""Kelvin-Voigt fitted inside the contact segments: :func:`fit_kelvin_voigt`.

``tau = Ke delta + De dq`` (design.md section 2) is linear in ``(Ke, De, -Ke q_c_i)``:
bounded linear least squares, one contact angle per segment (:mod:`.fitting`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tendonarm.ident.contact_models.fitting import (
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

__all__ = ["compensate_regressor_noise", "fit_kelvin_voigt"]


def _kv_design(data: ContactData, offset: bool = True) -> np.ndarray:
    G = np.zeros((data.q.size, 2 + data.n_seg if offset else 2))
    G[:, 0] = data.q
    G[:, 1] = data.dq
    if offset:
        G[np.arange(data.q.size), 2 + data.sid] = 1.0
    return G


def _kv_solve(G, y, bounded):
    import scipy.optimize  # here: 0.25 s of every import

    n = G.shape[1]
    lo = np.full(n, -np.inf)
    if bounded:
        lo[:2] = 0.0
    scale = np.sqrt(np.einsum("ij,ij->j", G, G))
    scale[scale == 0] = 1.0
    sol = scipy.optimize.lsq_linear(G / scale, y, bounds=(lo * scale, np.full(n, np.inf)),
                                    method="bvls", tol=1e-12)  # fmt: skip
    return sol.x / scale


def _kv_residual(theta, data, free):
    """``y - [delta > 0] (Ke delta + De dq)`` for ``theta = (Ke, De, q_c_0, ...)``."""
    full = expand(theta, free)
    d = data.q - full[2:][data.sid]
    return data.y - np.where(d > 0.0, full[0] * d + full[1] * data.dq, 0.0)


def _kv_jacobian(theta, data, free):
    full = expand(theta, free)
    d = data.q - full[2:][data.sid]
    pos = d > 0.0
    J = np.zeros((data.y.size, 2 + data.n_seg))
    J[:, 0] = -np.where(pos, d, 0.0)
    J[:, 1] = -np.where(pos, data.dq, 0.0)
    J[np.arange(data.y.size), 2 + data.sid] = np.where(pos, full[0], 0.0)
    return J[:, free["mask"]]


def _kv_contact_solve(data, theta0, bounded, mask):
    """The contact law with its hinge: no force where ``q <= q_c_i`` (bounded LM).

    The linear least squares of ``Ke q + De dq - Ke q_c_i`` that starts it takes
    every sample for contact, so on a soft environment it reads the onset, where the
    force is still near zero, as pulling below the surface; the hinge lets the
    contact angle fall where the force begins.
    """
    S = data.n_seg
    lower = np.concatenate(([0.0, 0.0] if bounded else [-np.inf, -np.inf], np.full(S, -np.inf)))
    upper = np.full(2 + S, np.inf)
    return solve_masked(_kv_residual, _kv_jacobian, data, theta0, lower, upper, mask)


def _kv_linear_start(G, y, data, bounded):
    """``(Ke, De, q_c_0, ...)`` of the linear least squares (every sample in contact)."""
    lin = _kv_solve(G, y, bounded)
    Ke = (
        lin[0]
        if lin[0] > 0
        else 1e-9 * max(float(np.ptp(y)), 1e-12) / max(float(np.ptp(data.q)), 1e-12)
    )
    return np.concatenate(([lin[0], lin[1]], -lin[2:] / Ke))


def _fit_kv_linear(data: ContactData, fixed: dict | None, offset: bool) -> ContactModelFit:
    """:func:`fit_kelvin_voigt` without the hinge: linear in ``(Ke, De, -Ke q_c_i)``."""
    G = _kv_design(data, offset)
    y = data.y
    if not offset:
        data = ContactData(data.t, data.q, data.dq, data.y, np.zeros(y.size, np.int64), 1)
    if fixed is not None:
        Ke, De = float(fixed["Ke"]), float(fixed["De"])
        r = y - Ke * data.q - De * data.dq
        c = np.bincount(data.sid, weights=r, minlength=data.n_seg) / np.bincount(
            data.sid, minlength=data.n_seg
        )
        theta = np.concatenate(([Ke, De], c))
    else:
        theta = _kv_solve(G, y, bounded=True)
    yhat = G @ theta
    e = y - yhat
    rss = sum_of_products(e, e)
    Ke, De = float(theta[0]), float(theta[1])
    fit = nrmse_fit(y, yhat)
    active, binding, notes = [], [], []
    if fixed is None:
        for i, name in enumerate(("Ke", "De")):
            if theta[i] <= 0.0:
                active.append(name)
        if active:
            free = _kv_solve(G, y, bounded=False)
            _kv_bound_notes(active, free, fit, nrmse_fit(y, G @ free), notes, binding)
    if not offset:
        qc_seg = np.zeros(1)
    elif Ke > 0:
        qc_seg = -theta[2:] / Ke
    else:
        qc_seg = np.full(data.n_seg, math.nan)
    # covariance in the physical parameters (Ke, De, q_c_i): Jacobian of the prediction
    J = np.zeros((y.size, 2 + data.n_seg))
    qc_s = qc_seg[data.sid] if Ke > 0 else np.zeros(y.size)
    J[:, 0] = data.q - qc_s
    J[:, 1] = data.dq
    J[np.arange(y.size), 2 + data.sid] = -Ke
    if not offset:
        J = J[:, :2]
        cov = np.zeros((3, 3))
        cov[:2, :2] = covariance(J, rss, y.size)
    elif fixed is not None:
        J = J[:, 2:]
        cov = np.zeros((2 + data.n_seg, 2 + data.n_seg))
        cov[2:, 2:] = covariance(J, rss, y.size)
    else:
        cov = covariance(J, rss, y.size)
    params = {"Ke": Ke, "De": De}
    stds, corr = parameter_summaries(("Ke", "De"), params, cov, data, qc_seg, 2)
    n_par = (0 if fixed is not None else 2) + (data.n_seg if offset else 0)
    ill = None if fixed is not None or Ke <= 0 else ill_posed_reason(("Ke",), params, stds, corr)
    return ContactModelFit(
        "kv", params, stds, corr, weighted_contact_angle(qc_seg, data), [float(v) for v in qc_seg],
        fit, rss, int(y.size), n_par, active, binding, ill, yhat, notes,
    )  # fmt: skip


def _kv_bound_notes(active, free, fit, fit_free, notes, binding):
    """Notes on Ke, De held at 0, and which bound is binding (``free``: the unbounded fit)."""
    for i, name in enumerate(("Ke", "De")):
        if name in active:
            notes.append(
                f"{name} held at its bound 0 (unbounded: {free[i]:.4g}, fit "
                f"{fit_free:.1f} % instead of {fit:.1f} %)"
            )
            if is_binding(fit, fit_free):
                binding.append(f"{name} >= 0 (unbounded fit {fit_free:.1f} %)")


def fit_kelvin_voigt(
    data: ContactData, *, fixed: dict | None = None, offset: bool = True, hinge: bool = True
) -> ContactModelFit:
    """Bounded least squares of ``tau = Ke (q - q_c_i) + De dq`` while ``q > q_c_i``.

    The model pushes only inside the environment: zero force at angles below a
    segment's contact angle (the hinge of :meth:`ContactModelFit.predict`). The fit
    starts from the linear least squares over all contact samples and then moves the
    contact angles, Ke and De together (bounded Levenberg-Marquardt).

    Parameters
    ----------
    data : ContactData
    fixed : dict, optional
        ``{"Ke": ..., "De": ...}``: only the segments' contact angles are fitted
        (held-out evaluation).
    offset : bool
        Fit the contact angles; False: ``q_c = 0`` (q measured from the contact).
    hinge : bool
        False: the linear law on every sample, for a continuous contact (an elastic
        element loaded both ways, a pre-loaded spring) whose contact angle is where
        the force would vanish, not a surface that the log crosses.

    Returns
    -------
    ContactModelFit

    See Also
    --------
    fit_hunt_crossley : the non-linear contact model.
    fit_least_squares : the thesis's estimator on a log in continuous contact.

    References
    ----------
    .. [1] The thesis (docs/design.md), 5.1 (the Kelvin-Voigt environment).
    """
    if not (hinge and offset):
        return _fit_kv_linear(data, fixed, offset)
    y = data.y
    S = data.n_seg
    mask = np.concatenate(([fixed is None] * 2, np.full(S, offset)))
    if fixed is not None:
        Ke, De = float(fixed["Ke"]), float(fixed["De"])
        r = y - Ke * data.q - De * data.dq
        c = np.bincount(data.sid, weights=r, minlength=S) / np.bincount(data.sid, minlength=S)
        theta0 = np.concatenate(([Ke, De], -c / Ke if Ke > 0 else np.zeros(S)))
        theta, sol = _kv_contact_solve(data, theta0, True, mask)
    else:
        G = _kv_design(data)
        theta, sol = _kv_contact_solve(data, _kv_linear_start(G, y, data, True), True, mask)
    all_free = {"mask": np.ones(2 + S, bool), "values": theta}
    e = _kv_residual(theta, data, all_free)
    yhat = y - e
    rss = sum_of_products(e, e)
    Ke, De = float(theta[0]), float(theta[1])
    fit = nrmse_fit(y, yhat)
    active, binding, notes = [], [], []
    if fixed is None:
        active = [name for i, name in enumerate(("Ke", "De")) if theta[i] <= 0.0]
        if active:
            free, _ = _kv_contact_solve(data, theta, False, mask)
            fit_free = nrmse_fit(y, y - _kv_residual(free, data, all_free))
            _kv_bound_notes(active, free, fit, fit_free, notes, binding)
        if not sol.success:
            notes.append(f"the optimizer stopped without converging: {sol.message}")
    qc_seg = theta[2:] if Ke > 0 else np.full(S, math.nan)
    # covariance in the physical parameters (Ke, De, q_c_i): Jacobian of the prediction
    J = -_kv_jacobian(theta, data, all_free)
    cols = np.flatnonzero(mask)
    cov = np.zeros((2 + S, 2 + S))
    cov[np.ix_(cols, cols)] = covariance(J[:, cols], rss, y.size)
    params = {"Ke": Ke, "De": De}
    stds, corr = parameter_summaries(("Ke", "De"), params, cov, data, qc_seg, 2)
    n_par = int(np.count_nonzero(mask))
    ill = None if fixed is not None or Ke <= 0 else ill_posed_reason(("Ke",), params, stds, corr)
    return ContactModelFit(
        "kv", params, stds, corr, weighted_contact_angle(qc_seg, data), [float(v) for v in qc_seg],
        fit, rss, int(y.size), n_par, active, binding, ill, yhat, notes,
    )  # fmt: skip


def compensate_regressor_noise(
    fit: ContactModelFit,
    data: ContactData,
    rate_var: float,
    angle_var: float = 0.0,
    *,
    hinge: bool = True,
) -> ContactModelFit | None:
    """Kelvin-Voigt corrected for the noise its regressors carry (bias-compensated LS).

    Least squares with a noisy regressor shrinks its coefficient: the rate from a
    quantized angle carries an error of variance ``rate_var``, so ``G^T G`` holds
    ``m rate_var`` more than the true rate's and De (and through the contact angles Ke)
    comes out low. Subtracting the noise's share from the normal equations on the
    samples the law pushes in, ``(G^T G - E) theta = G^T y`` with
    ``E = diag(m angle_var, m rate_var, 0, ...)`` (Stoica & Soderstrom's bias-compensated
    least squares), removes it. The variances come from
    :func:`~tendonarm.ident.diagnostics.sensor_floor.sensor_floor`.

    Parameters
    ----------
    fit : ContactModelFit
        A Kelvin-Voigt fit of ``data`` with its contact angles (no bound active).
    data : ContactData
    rate_var : float
        Mean variance of the rate's error over the contact samples [(rad/s)^2].
    angle_var : float
        Variance of the angle's error [rad^2].
    hinge : bool
        The law pushes only where ``q > q_c_i`` (the samples it pushed in are the
        equations; corrected contact angles that move one in or out give None). False:
        every sample of ``data`` is in contact (a known surface's contacts, chosen by
        the angle), the linear law on all of them.

    Returns
    -------
    ContactModelFit or None
        The corrected fit (its residual, fit and contact angles with it; the
        standard deviations of ``fit``), or None where it does not apply: another
        model, a bound active, a correction that is not positive definite or that
        would make Ke or De unphysical, or contact angles that move a sample into or
        out of contact (the normal equations were those of the samples pushed in).

    References
    ----------
    .. [1] P. Stoica, T. Soderstrom, "Bias correction in least-squares identification",
       Int. J. Control 35(3), 449-457, 1982.
    """
    if fit.model != "kv" or fit.bounds_active or not fit.params["Ke"] > 0:
        return None
    qc = np.asarray(fit.q_c_segments, dtype=float)
    push = data.q > qc[data.sid] if hinge else np.ones(data.q.size, bool)
    G = _kv_design(data)[push]
    m = G.shape[0]
    E = np.zeros((G.shape[1], G.shape[1]))
    E[0, 0], E[1, 1] = m * angle_var, m * rate_var
    M = G.T @ G - E
    if m < G.shape[1] or np.bincount(data.sid[push], minlength=data.n_seg).min() == 0:
        return None  # a segment the law does not push in
    w = np.linalg.eigvalsh(M)
    if not w[0] > 1e-12 * w[-1]:
        return None
    theta = np.linalg.solve(M, G.T @ data.y[push])
    Ke, De = float(theta[0]), float(theta[1])
    if not (Ke > 0.0 and De >= 0.0):
        return None
    qc_seg = -theta[2:] / Ke
    d = data.q - qc_seg[data.sid]
    if hinge and np.any((d > 0.0) != push):
        return None  # the corrected contact angles move a sample in or out of contact
    yhat = np.where(push, Ke * d + De * data.dq, 0.0)
    e = data.y - yhat
    note = (
        f"Ke, De corrected for the rate's error (bias-compensated least squares, the rate's "
        f"error {math.sqrt(rate_var):.3g} rad/s RMS): Ke {fit.params['Ke']:.4g} -> {Ke:.4g}, "
        f"De {fit.params['De']:.4g} -> {De:.4g}"
    )
    return dataclasses.replace(
        fit, params={"Ke": Ke, "De": De}, q_c=weighted_contact_angle(qc_seg, data),
        q_c_segments=[float(v) for v in qc_seg], fit_percent=nrmse_fit(data.y, yhat),
        rss=sum_of_products(e, e), yhat=yhat, notes=[*fit.notes, note],
    )  # fmt: skip
