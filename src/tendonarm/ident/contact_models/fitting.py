"""Contact models fitted inside the contact segments: Kelvin-Voigt and Hunt-Crossley.

With the penetration ``delta = q - q_c`` (> 0 in contact) and its rate ``dq``,

- Kelvin-Voigt: ``tau = Ke delta + De dq`` (design.md section 2);
- Hunt-Crossley (Hunt & Crossley 1975): ``tau = k delta^n + lambda delta^n dq``,
  the standard non-linear contact: the stiffness grows with the penetration
  (Hertz: n = 3/2) and the damping vanishes at first touch, so the force has no
  jump at impact.

``tau`` is the offset-corrected torque (:mod:`tendonarm.ident.segmentation`). The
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

__all__ = [
    "BINDING_RESIDUAL_SHARE",
    "ILL_POSED_CORRELATION",
    "ILL_POSED_RELATIVE_STD",
    "N_RANGE",
    "ContactData",
    "ContactModelFit",
    "covariance",
    "ill_posed_reason",
    "is_binding",
    "model_torque",
    "parameter_summaries",
    "weighted_contact_angle",
]

#: Sane range of the Hunt-Crossley exponent n.
N_RANGE = (0.5, 3.0)

#: A bound is binding when releasing it leaves less than this share of the residual RMS
#: (the "much better" of :mod:`tendonarm.ident.diagnostics.verdict`: the unbounded model is then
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
        return model_torque(self.model, self.params, np.asarray(q, float), np.asarray(dq, float),
                      self.q_c if q_c is None else float(q_c))  # fmt: skip


def model_torque(model, p, q, dq, q_c):
    d = np.maximum(q - q_c, 0.0)
    if model == "kv":
        return np.where(q > q_c, p["Ke"] * d + p["De"] * dq, 0.0)
    dn = d ** p["n"]
    return dn * (p["k"] + p["lambda"] * dq)


def is_binding(fit: float, fit_free: float) -> bool:
    """Whether releasing a bound cuts the residual RMS below the binding share."""
    return (100.0 - fit_free) < BINDING_RESIDUAL_SHARE * (100.0 - fit)


def weighted_contact_angle(qc: np.ndarray, data: ContactData) -> float:
    w = np.bincount(data.sid, minlength=data.n_seg).astype(float)
    return float(np.sum(w * qc) / np.sum(w))


def covariance(J: np.ndarray, rss: float, m: int) -> np.ndarray:
    """``sigma^2 (J^T J)^-1`` of the columns that move the prediction, shape (P, P).

    A column of zeros (the contact angle of a segment in which the law never
    pushes: any angle above its samples fits it equally) is undetermined alone,
    inf in its row and column; it does not make the whole matrix singular (it
    did: an intermittent Kelvin-Voigt fit with one such segment reported Ke as
    "not determined (singular information matrix)" while the other columns
    determined it). A singular matrix of the remaining columns is inf throughout.
    """
    p = J.shape[1]
    out = np.full((p, p), np.inf)
    scale = np.sqrt(np.einsum("ij,ij->j", J, J))
    live = scale > 0
    if not np.any(live):
        return out
    Js = J[:, live] / scale[live]
    A = Js.T @ Js
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return out
    if not np.all(np.isfinite(inv)) or np.linalg.cond(A) > 1e14:
        return out
    keep = np.ix_(live, live)
    out[keep] = (
        rss / max(m - int(np.count_nonzero(live)), 1) * inv / np.outer(scale[live], scale[live])
    )
    return out


def parameter_summaries(names, values, cov, data, qc_seg, qc_col0):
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


def ill_posed_reason(names, values, stds, corr) -> str | None:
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
