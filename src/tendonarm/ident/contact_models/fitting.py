"""Contact models fitted inside the contact segments: Kelvin-Voigt and Hunt-Crossley.

With the penetration ``delta = q - q_c`` (> 0 in contact) and its rate ``dq``,

- Kelvin-Voigt: ``tau = Ke delta + De dq`` (design.md section 2);
- Hunt-Crossley (Hunt & Crossley 1975): ``tau = k delta^n + lambda delta^n dq``,
  the standard non-linear contact: the stiffness grows with the penetration
  (Hertz: n = 3/2) and the damping vanishes at first touch, so the force has no
  jump at impact.

``tau`` is the offset-corrected torque (:mod:`tendonarm.ident.contact`). The
material parameters are shared by all segments; the contact angle ``q_c`` is one
per segment, because a soft environment (foam) does not recover its surface
between touches (measured on the TU/e foam runs: the segments' contact angles
spread by several mrad, and a shared one costs 3-30 points of fit). The reported
``q_c`` is their sample-weighted mean.

Both fits are physically bounded: Ke, De, k, lambda >= 0 and
:data:`N_RANGE` for n. A bound at which the estimate stops is noted; it is
*binding* when releasing it would cut the residual RMS to less than
:data:`BINDING_RESIDUAL_SHARE` of the bounded one (then the data ask for an
unphysical value and the model is wrong for them).

Kelvin-Voigt is linear in ``(Ke, De, -Ke q_c_i)``: bounded linear least squares
(:func:`scipy.optimize.lsq_linear`). Hunt-Crossley is non-linear in n and the
``q_c_i``: bounded non-linear least squares (bounded Levenberg-Marquardt,
analytic Jacobian) from three starts n = 1, 1.5, 2. Because the
model gives the force algebraically from the measured motion, this is also the
model's output-error fit. Standard deviations are ``sigma^2 (J^T J)^-1`` (J the
Jacobian, ``sigma^2`` the residual variance); they assume white residuals and
are optimistic for a filtered force sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.ident.result import _sum_of_products, nrmse_fit

__all__ = [
    "BINDING_RESIDUAL_SHARE",
    "N_RANGE",
    "ContactData",
    "ContactModelFit",
    "cross_validate",
    "fit_hunt_crossley",
    "fit_kelvin_voigt",
]

#: Sane range of the Hunt-Crossley exponent n.
N_RANGE = (0.5, 3.0)

#: A bound is binding when releasing it leaves less than this share of the residual RMS
#: (the "much better" of :mod:`tendonarm.ident.verdict`: the unbounded model is then
#: another model that explains the data much better).
BINDING_RESIDUAL_SHARE = 0.67

#: Correlation of two parameters beyond which they are not separable by the data.
ILL_POSED_CORRELATION = 0.999

#: Relative standard deviation beyond which a parameter is not determined.
ILL_POSED_RELATIVE_STD = 0.3


@dataclass(frozen=True, eq=False)
class ContactData:
    """The in-contact samples of a log.

    Attributes
    ----------
    t, q, dq, y : ndarray, shape (M,)
        Time [s], angle [rad], smoothed angle rate [rad/s], offset-corrected torque
        [Nm] of the samples in contact, in time order.
    sid : ndarray of int, shape (M,)
        Segment number of each sample (0 .. n_seg - 1).
    n_seg : int
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    y: np.ndarray
    sid: np.ndarray
    n_seg: int

    def subset(self, segments: Any) -> ContactData:
        """The samples of the given segments, renumbered 0..len(segments) - 1."""
        segments = list(segments)
        keep = np.isin(self.sid, segments)
        remap = np.full(self.n_seg, -1, dtype=np.int64)
        remap[segments] = np.arange(len(segments))
        return ContactData(
            self.t[keep], self.q[keep], self.dq[keep], self.y[keep], remap[self.sid[keep]],
            len(segments),
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class ContactModelFit:
    """A contact model fitted to the samples in contact.

    Attributes
    ----------
    model : str
        "kv" or "hc".
    params : dict
        Ke [Nm/rad], De [Nm s/rad] (kv); k [Nm/rad^n], n [-], lambda [Nm s/rad^(n+1)] (hc).
    stds : dict
        Standard deviations of ``params`` and of q_c.
    correlation : dict
        Correlation coefficient of each pair of (material parameters, q_c), keyed "a/b".
    q_c : float
        Contact angle [rad], the sample-weighted mean of ``q_c_segments``.
    q_c_segments : list of float
        Contact angle of each segment [rad].
    fit_percent : float
        NRMSE fit of the in-contact torque [%].
    rss : float
        Residual sum of squares [Nm^2].
    n_obs, n_par : int
    bounds_active : list of str
        Parameters stopped at a physical bound.
    binding : list of str
        Those whose bound is binding (:data:`BINDING_RESIDUAL_SHARE`), each
        with the fit it would have without the bound.
    ill_posed : str or None
        Why the data do not determine the parameters, if they do not.
    yhat : ndarray, shape (M,)
        Predicted torque on the samples in contact [Nm].
    notes : list of str
    """

    model: str
    params: dict
    stds: dict
    correlation: dict
    q_c: float
    q_c_segments: list
    fit_percent: float
    rss: float
    n_obs: int
    n_par: int
    bounds_active: list = field(default_factory=list)
    binding: list = field(default_factory=list)
    ill_posed: str | None = None
    yhat: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    notes: list = field(default_factory=list)

    @property
    def bic(self) -> float:
        """Bayesian information criterion ``m ln(rss/m) + p ln m`` (Schwarz 1978)."""
        m = self.n_obs
        return m * math.log(max(self.rss, 1e-300) / m) + self.n_par * math.log(m)

    @property
    def rms(self) -> float:
        """RMS of the residual [Nm]."""
        return math.sqrt(self.rss / max(self.n_obs, 1))

    def predict(self, q: Any, dq: Any, q_c: float | None = None) -> np.ndarray:
        """Torque of the model for a motion [Nm] (zero where ``q <= q_c``).

        Parameters
        ----------
        q, dq : array_like, shape (M,)
            Angle [rad] and rate [rad/s].
        q_c : float, optional
            Contact angle [rad]; default :attr:`q_c`.
        """
        return _model(self.model, self.params, np.asarray(q, float), np.asarray(dq, float),
                      self.q_c if q_c is None else float(q_c))  # fmt: skip


def _model(model, p, q, dq, q_c):
    d = np.maximum(q - q_c, 0.0)
    if model == "kv":
        return np.where(q > q_c, p["Ke"] * d + p["De"] * dq, 0.0)
    dn = d ** p["n"]
    return dn * (p["k"] + p["lambda"] * dq)


def _binding(fit: float, fit_free: float) -> bool:
    """Whether releasing a bound cuts the residual RMS below the binding share."""
    return (100.0 - fit_free) < BINDING_RESIDUAL_SHARE * (100.0 - fit)


def _weighted_qc(qc: np.ndarray, data: ContactData) -> float:
    w = np.bincount(data.sid, minlength=data.n_seg).astype(float)
    return float(np.sum(w * qc) / np.sum(w))


def _covariance(J: np.ndarray, rss: float, m: int) -> np.ndarray:
    p = J.shape[1]
    scale = np.sqrt(np.einsum("ij,ij->j", J, J))
    scale[scale == 0] = 1.0
    Js = J / scale
    A = Js.T @ Js
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return np.full((p, p), np.inf)
    if not np.all(np.isfinite(inv)) or np.linalg.cond(A) > 1e14:
        return np.full((p, p), np.inf)
    return rss / max(m - p, 1) * inv / np.outer(scale, scale)


def _summaries(names, values, cov, data, qc_seg, qc_col0):
    """stds, correlations and the q_c std (delta method of the weighted mean)."""
    n_mat = len(names)
    stds = {}
    for i, name in enumerate(names):
        stds[name] = (
            math.sqrt(cov[i, i]) if np.isfinite(cov[i, i]) and cov[i, i] >= 0 else math.inf
        )
    w = np.bincount(data.sid, minlength=data.n_seg).astype(float)
    w /= w.sum()
    Cq = cov[qc_col0:, qc_col0:]
    var_qc = float(w @ Cq @ w) if np.all(np.isfinite(Cq)) else math.inf
    stds["q_c"] = math.sqrt(max(var_qc, 0.0)) if math.isfinite(var_qc) else math.inf
    corr = {}
    # the material parameters with each other, and with q_c of the largest segment
    big = qc_col0 + int(np.argmax(w))
    cols = [*range(n_mat), big]
    labels = [*names, "q_c"]
    for a in range(len(cols)):
        for b in range(a + 1, len(cols)):
            i, j = cols[a], cols[b]
            vi, vj = cov[i, i], cov[j, j]
            den = math.sqrt(vi * vj) if (np.isfinite(vi) and np.isfinite(vj)) else 0.0
            corr[f"{labels[a]}/{labels[b]}"] = float(cov[i, j] / den) if den > 0 else math.nan
    return stds, corr


def _ill_posed(names, values, stds, corr) -> str | None:
    for key, c in corr.items():
        if math.isfinite(c) and abs(c) > ILL_POSED_CORRELATION:
            a, b = key.split("/")
            return (
                f"{a} and {b} are not separable (correlation {c:+.5f}): the penetration "
                "does not vary enough"
            )
    for name in names:
        v, s = values[name], stds[name]
        if not math.isfinite(s):
            return f"{name} is not determined (singular information matrix)"
        if (
            name != "lambda"
            and name != "De"
            and abs(v) > 0
            and s / abs(v) > ILL_POSED_RELATIVE_STD
        ):
            return f"{name} is not determined ({v:.4g} +- {s:.3g})"
    return None


# --------------------------------------------------------------------------- bounded LM


def _expand(theta, free):
    full = free["values"].copy()
    full[free["mask"]] = theta
    return full


@dataclass
class _Solution:
    x: np.ndarray
    cost: float
    success: bool
    message: str
    nfev: int


def _levenberg_marquardt(residual, jacobian, x0, lower, upper, max_iter=300, tol=1e-12):
    """Bounded Levenberg-Marquardt (Marquardt's diagonal scaling, steps clipped to the box).

    Written out instead of :func:`scipy.optimize.least_squares`: that one takes an SVD
    of the (m, p) Jacobian per step, which wakes the threaded BLAS; with a few
    thousand samples and 20 segments it took 0.16 s per step on a busy machine. Here
    the work is ``J^T J`` (p, p) by einsum's own loop and a (p, p) solve.
    """
    x = np.clip(x0, lower, upper)
    r = residual(x)
    cost = 0.5 * _sum_of_products(r, r)
    mu = 1e-3
    nfev = 1
    for _ in range(max_iter):
        J = jacobian(x)
        A = np.einsum("ij,ik->jk", J, J)
        g = np.einsum("ij,i->j", J, r)
        d = np.diag(A).copy()
        d[d <= 0] = 1.0
        # variables at a bound that the gradient pushes outwards stay there
        at_lo = (x <= lower) & (g > 0)
        at_hi = (x >= upper) & (g < 0)
        free = ~(at_lo | at_hi)
        improved = False
        while mu < 1e12:
            step = np.zeros_like(x)
            Af = A[np.ix_(free, free)] + mu * np.diag(d[free])
            try:
                step[free] = np.linalg.solve(Af, -g[free])
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            x_new = np.clip(x + step, lower, upper)
            r_new = residual(x_new)
            nfev += 1
            cost_new = 0.5 * _sum_of_products(r_new, r_new)
            if np.isfinite(cost_new) and cost_new < cost:
                improved = True
                done = (cost - cost_new) <= tol * cost or np.all(
                    np.abs(x_new - x) <= 1e-10 * (np.abs(x) + 1e-10)
                )
                x, r, cost = x_new, r_new, cost_new
                mu = max(mu / 3.0, 1e-12)
                break
            mu *= 4.0
        if not improved:
            return _Solution(x, cost, True, "no further decrease", nfev)
        if done:
            return _Solution(x, cost, True, "converged", nfev)
    return _Solution(x, cost, False, f"{max_iter} iterations without converging", nfev)


def _solve_masked(residual, jacobian, data, theta0, lower, upper, mask):
    """Bounded LM over the ``mask``-ed entries of ``theta0``; the others stay as given."""
    free = {"mask": mask, "values": theta0.copy()}
    sol = _levenberg_marquardt(
        lambda x: residual(x, data, free),
        lambda x: jacobian(x, data, free),
        theta0[mask], lower[mask], upper[mask],
    )  # fmt: skip
    return _expand(sol.x, free), sol


# --------------------------------------------------------------------------- Kelvin-Voigt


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
    full = _expand(theta, free)
    d = data.q - full[2:][data.sid]
    return data.y - np.where(d > 0.0, full[0] * d + full[1] * data.dq, 0.0)


def _kv_jacobian(theta, data, free):
    full = _expand(theta, free)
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
    return _solve_masked(_kv_residual, _kv_jacobian, data, theta0, lower, upper, mask)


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
    rss = _sum_of_products(e, e)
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
        cov[:2, :2] = _covariance(J, rss, y.size)
    elif fixed is not None:
        J = J[:, 2:]
        cov = np.zeros((2 + data.n_seg, 2 + data.n_seg))
        cov[2:, 2:] = _covariance(J, rss, y.size)
    else:
        cov = _covariance(J, rss, y.size)
    params = {"Ke": Ke, "De": De}
    stds, corr = _summaries(("Ke", "De"), params, cov, data, qc_seg, 2)
    n_par = (0 if fixed is not None else 2) + (data.n_seg if offset else 0)
    ill = None if fixed is not None or Ke <= 0 else _ill_posed(("Ke",), params, stds, corr)
    return ContactModelFit(
        "kv", params, stds, corr, _weighted_qc(qc_seg, data), [float(v) for v in qc_seg],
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
            if _binding(fit, fit_free):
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
    rss = _sum_of_products(e, e)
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
    cov[np.ix_(cols, cols)] = _covariance(J[:, cols], rss, y.size)
    params = {"Ke": Ke, "De": De}
    stds, corr = _summaries(("Ke", "De"), params, cov, data, qc_seg, 2)
    n_par = int(np.count_nonzero(mask))
    ill = None if fixed is not None or Ke <= 0 else _ill_posed(("Ke",), params, stds, corr)
    return ContactModelFit(
        "kv", params, stds, corr, _weighted_qc(qc_seg, data), [float(v) for v in qc_seg],
        fit, rss, int(y.size), n_par, active, binding, ill, yhat, notes,
    )  # fmt: skip


# --------------------------------------------------------------------------- Hunt-Crossley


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
    full = _expand(theta, free)
    _, _, _, dn, _, g = _hc_parts(full, data)
    return data.y - full[3] - dn * g


def _hc_jacobian(theta, data, free):
    full = _expand(theta, free)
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
    return _solve_masked(_hc_residual, _hc_jacobian, data, theta0, lower, upper, mask)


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
    rss = _sum_of_products(r, r)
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
            if _binding(fit, fit_free):
                binding.append(f"{name} {text} (without it fit {fit_free:.1f} %)")
    cov = np.zeros((P, P))
    cov[np.ix_(cols, cols)] = _covariance(J[:, cols], rss, data.y.size)
    # reorder to (material..., q_c...) for the summaries
    keep = [0, 1, 2] + ([3] if fit_offset else [])
    order = keep + list(range(_NQ, P))
    cov = cov[np.ix_(order, order)]
    stds, corr = _summaries(names, params, cov, data, theta[_NQ:], len(keep))
    ill = None if fixed is not None else _ill_posed(("k", "n", "lambda"), params, stds, corr)
    n_par = int(np.count_nonzero(mask))
    if not sol.success:
        notes.append(f"the optimizer stopped without converging: {sol.message}")
    return ContactModelFit(
        "hc", params, stds, corr, _weighted_qc(theta[_NQ:], data),
        [float(v) for v in theta[_NQ:]], fit, rss, int(data.y.size), n_par, active, binding,
        ill, yhat, notes,
    )  # fmt: skip


# --------------------------------------------------------------------------- held-out


def _folds(data: ContactData, n_blocks: int = 4) -> tuple[ContactData, list[list[int]]]:
    """Data whose segments can be held out, and two complementary folds of segment numbers.

    With one segment (continuous contact) it is cut into ``n_blocks`` blocks of
    time, each then with its own contact angle like a segment.
    """
    if data.n_seg >= 2:
        segs = list(range(data.n_seg))
        return data, [segs[0::2], segs[1::2]]
    m = data.y.size
    sid = np.minimum((np.arange(m) * n_blocks) // m, n_blocks - 1).astype(np.int64)
    blocks = ContactData(data.t, data.q, data.dq, data.y, sid, n_blocks)
    return blocks, [[0, 2], [1, 3]]


def cross_validate(data: ContactData, model: str, *, hinge: bool = True) -> float:
    """RMS torque error [Nm] on held-out segments (two folds).

    The material parameters are fitted on one fold's segments; on each held-out
    segment only its contact angle is fitted (an unseen touch has an unknown
    surface), for both models alike. ``hinge`` as in :func:`fit_kelvin_voigt`.
    """
    blocks, folds = _folds(data)
    sq = 0.0
    m = 0
    for train, test in ((folds[0], folds[1]), (folds[1], folds[0])):
        d_train = blocks.subset(train)
        d_test = blocks.subset(test)
        if model == "kv":
            f = fit_kelvin_voigt(d_train, hinge=hinge)
            g = fit_kelvin_voigt(d_test, fixed=f.params, hinge=hinge)
        else:
            kv = fit_kelvin_voigt(d_train, hinge=hinge)
            f = fit_hunt_crossley(d_train, kv=kv)
            g = fit_hunt_crossley(d_test, fixed=f.params, kv=fit_kelvin_voigt(d_test, hinge=hinge))
        sq += g.rss
        m += g.n_obs
    return math.sqrt(sq / max(m, 1))
