"""Bounded fit of a hysteretic contact law, with intervals that hold for coloured residuals.

:func:`fit_material` fits one law of :data:`~tendonarm.ident.materials.models.MATERIAL_MODELS`
to the in-contact samples (:class:`~tendonarm.ident.contact_models.ContactData`):
the material parameters are shared by every segment, each segment has its own
surface angle ``q_c_i`` (a foam does not recover its surface between touches).
Bounded non-linear least squares (:func:`scipy.optimize.least_squares`, trust
region reflective) from each of the law's starting points; the force being given
by the measured motion, this is also the output-error fit.

A law with the sensor's inertia (``zhc``) also refits a correction to the sensor offset
(one per run: ``offset_groups``; not for a single segment), a nuisance parameter like the
surface angles. The
segmentation takes the offset as the median free-motion torque, but in free motion the
gauge reads ``J_s`` times the acceleration too, and the lever accelerates towards each
contact and decelerates after it: on 100 seeded ``zhc`` lever logs
(scripts/materials_synthetic.py) the offset came out about +0.002 Nm (half the noise's
sd) and J_s -4.6 % (median), its interval covering the truth in 82; with the offset
refitted, -0.1 % and 98 (docs/develop.md, "Synthetic truth of the hysteretic laws").

The Jacobian is by forward differences, the surface angles perturbed all at once
(each moves only its own segment's force), so it costs ``P + 1`` force
evaluations for ``P`` material parameters.

What is reported is what the data determine (:attr:`MaterialFit.undetermined`):
a parameter at a physical bound (a damping, De or lambda, or the sensor's inertia J_s,
at 0 excepted), one other than these whose relative standard deviation (sandwich) exceeds
:data:`~tendonarm.ident.contact_models.fitting.ILL_POSED_RELATIVE_STD`,
and the pairs whose correlation exceeds
:data:`~tendonarm.ident.contact_models.fitting.ILL_POSED_CORRELATION`. The combination
that stays determined when k and n trade off is the secant stiffness at a stated
penetration (:meth:`MaterialFit.stiffness`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.contact_models import ContactData, fit_kelvin_voigt
from tendonarm.ident.contact_models.fitting import (
    ILL_POSED_CORRELATION,
    ILL_POSED_RELATIVE_STD,
)
from tendonarm.ident.contact_models.solver import levenberg_marquardt
from tendonarm.ident.materials.intervals import (
    normal_intervals,
    sandwich_covariance,
    white_covariance,
)
from tendonarm.ident.materials.models import (
    LAWS,
    law_torque,
    segment_slices,
    stiffness_at,
)
from tendonarm.ident.numerics import nrmse_fit

__all__ = ["MaterialFit", "fit_material", "prediction_jacobian"]

#: Confidence level of the reported intervals.
LEVEL = 0.95


@dataclass(frozen=True, eq=False)
class MaterialFit:
    """A hysteretic law fitted to contact segments.

    Attributes
    ----------
    model : str
        "sls", "hcu", "zhc" or "kv".
    params : dict
        Material parameters by name (units in ``MATERIAL_MODELS[model].units``).
    stds_white : dict
        Standard deviations assuming white residuals (today's ±).
    stds : dict
        Sandwich standard deviations (coloured residuals), the ones intervals use.
    intervals : dict
        name -> [low, high], 95 %, from ``stds``, clipped to the physical bounds.
    interval_method : str
        How ``intervals`` were made.
    correlation : dict
        "a/b" -> correlation of two material parameters (sandwich).
    undetermined : list of str
        Parameters (or pairs "a/b") the data do not determine, each with why.
    q_c_segments : list of float
        Surface angle of each segment [rad].
    fit_percent : float
        NRMSE fit of the in-contact torque [%].
    rss : float
        Residual sum of squares [Nm^2].
    n_obs : int
    yhat : ndarray, shape (M,)
        Predicted torque [Nm].
    theta : ndarray, shape (P + S,)
        Material parameters then surface angles.
    cov : ndarray, shape (P + S, P + S)
        Sandwich covariance of ``theta``.
    block : int
        Block length of the sandwich [samples].
    notes : list of str
    sid : ndarray of int, shape (M,)
        Segment number of each sample.
    torque_offsets : list of float
        For a law with the sensor's inertia: the correction [Nm] refitted to the
        segmentation's sensor offset, one per offset group (one per run); empty otherwise.
    """

    model: str
    params: dict
    stds_white: dict
    stds: dict
    intervals: dict
    interval_method: str
    correlation: dict
    undetermined: list
    q_c_segments: list
    fit_percent: float
    rss: float
    n_obs: int
    yhat: np.ndarray = field(repr=False)
    theta: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    block: int = 0
    notes: list = field(default_factory=list)
    sid: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    torque_offsets: list = field(default_factory=list)

    @property
    def rms(self) -> float:
        """RMS of the residual [Nm]."""
        return math.sqrt(self.rss / max(self.n_obs, 1))

    @property
    def n_par(self) -> int:
        """Parameters fitted: the law's and one surface angle per segment."""
        return int(self.theta.size)

    @property
    def bic(self) -> float:
        """Bayesian information criterion ``m ln(rss/m) + p ln m`` (Schwarz 1978)."""
        m = max(self.n_obs, 1)
        return m * math.log(max(self.rss, 1e-300) / m) + self.n_par * math.log(m)

    @property
    def q_c(self) -> float:
        """The sample-weighted mean of the segments' surface angles [rad]."""
        w = np.bincount(self.sid, minlength=len(self.q_c_segments)).astype(float)
        qc = np.asarray(self.q_c_segments, float)
        return float(np.sum(w * qc) / np.sum(w)) if w.sum() > 0 else math.nan

    @property
    def bounds_active(self) -> list[str]:
        """The law's parameters stopped at a physical bound."""
        return [u.split(":")[0] for u in self.undetermined if "at its bound" in u]

    @property
    def binding(self) -> list[str]:
        """Binding bounds (not computed for these laws: a bound is undetermined instead)."""
        return []

    @property
    def ill_posed(self) -> str | None:
        """What the data do not determine, in one line, or None."""
        return "; ".join(self.undetermined) if self.undetermined else None

    def stiffness(self, delta: float) -> tuple[float, float]:
        """Secant stiffness of the loading branch at a penetration, and its sandwich sd.

        Parameters
        ----------
        delta : float
            Penetration [rad], > 0.

        Returns
        -------
        (value, std) : tuple of float
            [Nm/rad] (:func:`~tendonarm.ident.materials.models.stiffness_at`).
        """
        spec = LAWS[self.model]
        p = spec.n_params
        base = stiffness_at(self.model, self.params, delta)
        grad = np.zeros(p)
        for i, name in enumerate(spec.names):
            h = 1e-6 * max(abs(self.params[name]), 1e-6)
            moved = dict(self.params, **{name: self.params[name] + h})
            grad[i] = (stiffness_at(self.model, moved, delta) - base) / h
        C = self.cov[:p, :p]
        var = float(grad @ C @ grad) if np.all(np.isfinite(C)) else math.inf
        return base, math.sqrt(max(var, 0.0))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (parameters, both standard deviations, intervals, undetermined)."""
        out = {
            "model": self.model,
            **{k: float(v) for k, v in self.params.items()},
            **{f"{k}_std": _finite(v) for k, v in self.stds.items()},
            "stds_white": {k: _finite(v) for k, v in self.stds_white.items()},
            "intervals": {k: [_finite(a), _finite(b)] for k, (a, b) in self.intervals.items()},
            "interval_method": self.interval_method,
            "undetermined": list(self.undetermined),
            "correlation": {k: _finite(v) for k, v in self.correlation.items()},
            "q_c_segments": [float(v) for v in self.q_c_segments],
            "fit_percent": float(self.fit_percent),
        }
        if self.torque_offsets:  # a law with the sensor's inertia refits the offset
            out["torque_offset_correction"] = [float(v) for v in self.torque_offsets]
        return out


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def _predict(spec, theta, data, segments, T, groups=None):
    p, S = spec.n_params, data.n_seg
    qc = theta[p : p + S]
    delta = data.q - qc[data.sid]
    F = law_torque(spec, theta[:p], delta, data.dq, segments, T)
    if theta.size > p + S:  # the refitted sensor offsets, one per group of segments
        g = np.zeros(S, np.int64) if groups is None else groups
        F = F + theta[p + S :][g[data.sid]]
    return F


def prediction_jacobian(
    spec, theta, data: ContactData, segments, T, base=None, groups=None
) -> np.ndarray:
    """Forward-difference Jacobian of the predicted torque, shape (M, P + S + G).

    Parameters
    ----------
    spec : MaterialModel
    theta : ndarray, shape (P + S + G,)
        Material parameters, then one surface angle per segment [rad], then (a law
        with the sensor's inertia) one torque offset correction per group [Nm].
    data : ContactData
    segments : list of slice
        The segments' sample ranges in ``data``.
    T : float
        Sample time [s].
    base : ndarray, shape (M,), optional
        The prediction at ``theta`` (computed when not given).
    groups : ndarray of int, shape (S,), optional
        Offset group of each segment (default all 0).

    Returns
    -------
    ndarray, shape (M, P + S + G)
    """
    p, S = spec.n_params, data.n_seg
    base = _predict(spec, theta, data, segments, T, groups) if base is None else base
    J = np.zeros((data.y.size, theta.size))
    for i in range(p):
        h = 1e-6 * max(abs(theta[i]), 1e-3)
        moved = theta.copy()
        moved[i] += h
        J[:, i] = (_predict(spec, moved, data, segments, T, groups) - base) / h
    h = 1e-7
    moved = theta.copy()
    moved[p : p + S] += h  # each surface angle moves its own segment only
    rows = np.arange(data.y.size)
    J[rows, p + data.sid] = (_predict(spec, moved, data, segments, T, groups) - base) / h
    if theta.size > p + S:  # an offset adds 1 to the torque of its group's samples
        g = np.zeros(S, np.int64) if groups is None else groups
        J[rows, p + S + g[data.sid]] = 1.0
    return J


def _solve(spec, data, theta0, lower, upper, segments, T, groups, max_iter=200):
    """Bounded Levenberg-Marquardt of :mod:`~tendonarm.ident.contact_models.solver`.

    Not :func:`scipy.optimize.least_squares`: its trust-region step takes an SVD of the
    (M, P + S) Jacobian, which wakes the threaded BLAS; measured on a loaded 2-core
    machine, 0.32 s per SVD, 97 % of a 31 s fit. The shared solver evaluates the
    Jacobian at the point of its last accepted residual, so that prediction is kept
    and the forward differences start from it.
    """
    last = {}

    def residual(x):
        last["x"], last["yhat"] = x.copy(), _predict(spec, x, data, segments, T, groups)
        return last["yhat"] - data.y

    def jacobian(x):
        base = last["yhat"] if np.array_equal(x, last.get("x")) else None
        return prediction_jacobian(spec, x, data, segments, T, base=base, groups=groups)

    return levenberg_marquardt(residual, jacobian, theta0, lower, upper, max_iter, 1e-10)


def _start_angles(data: ContactData) -> np.ndarray:
    kv = fit_kelvin_voigt(data)
    qc = np.asarray(kv.q_c_segments, float)
    lowest = np.array([data.q[data.sid == i].min() for i in range(data.n_seg)])
    return np.where(np.isfinite(qc), qc, lowest)


def _summaries(spec, cov, white):
    """Sandwich and white standard deviations, and the sandwich correlations of the pairs."""

    def sd(C, i):
        return math.sqrt(C[i, i]) if np.isfinite(C[i, i]) and C[i, i] >= 0 else math.inf

    names = spec.names
    stds = {n: sd(cov, i) for i, n in enumerate(names)}
    stds_white = {n: sd(white, i) for i, n in enumerate(names)}
    corr = {}
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            den = stds[names[i]] * stds[names[j]]
            ok = math.isfinite(den) and den > 0
            corr[f"{names[i]}/{names[j]}"] = float(cov[i, j] / den) if ok else math.nan
    return stds, stds_white, corr


#: Parameters that may be 0 or small and still fine: the dampings and the sensor's inertia.
_MAY_VANISH = ("De", "lambda", "J_s")


def _undetermined(spec, theta, stds, corr, lower, upper) -> list[str]:
    out = []
    for i, name in enumerate(spec.names):
        v, s = theta[i], stds[name]
        at_zero = abs(v - lower[i]) <= 1e-6 * max(1.0, abs(lower[i]))
        if name in _MAY_VANISH and at_zero and lower[i] == 0:
            continue  # no damping resolved: its interval [0, high] says how much could be
        if at_zero or (
            math.isfinite(upper[i]) and abs(v - upper[i]) <= 1e-6 * max(1.0, abs(upper[i]))
        ):
            bound = lower[i] if abs(v - lower[i]) <= abs(v - upper[i]) else upper[i]
            out.append(f"{name}: at its bound {bound:g}")
        elif not math.isfinite(s):
            out.append(f"{name}: not determined (singular information matrix)")
        elif s > ILL_POSED_RELATIVE_STD * abs(v) and name not in _MAY_VANISH:
            # a damping may be small and still be fine (as for Kelvin-Voigt, Hunt-Crossley),
            # so may the sensor's inertia (a measurement term)
            out.append(f"{name}: not determined ({v:.4g} +- {s:.3g}, sandwich)")
    for key, c in corr.items():
        if math.isfinite(c) and abs(c) > ILL_POSED_CORRELATION:
            out.append(f"{key}: not separable (correlation {c:+.5f})")
    return out


def _offset_groups(spec, S: int, groups: Any) -> np.ndarray | None:
    """The offset group of each segment for a law with the sensor's inertia, else None.

    Not for one segment (unless groups are given): a continuous contact, whose offset the
    segmentation did not take from free motion, and whose surface angle cannot be told
    from an offset there (TU/e spring f: a held-out fold's offset went to +0.48 Nm).
    """
    if not spec.inertia or (groups is None and S < 2):
        return None  # one segment: a continuous contact, no free motion biased its offset
    if groups is None:
        return np.zeros(S, np.int64)
    groups = np.asarray(groups, np.int64)
    if groups.size == 0:
        return None  # no offset refitted
    if groups.shape != (S,) or groups.min() < 0:
        raise TendonarmError(f"offset_groups must give each of the {S} segments a group >= 0")
    return np.unique(groups, return_inverse=True)[1].astype(np.int64)


def fit_material(
    data: ContactData,
    model: str,
    *,
    T: float | None = None,
    starts: tuple | None = None,
    q_c0: Any = None,
    fixed: dict | None = None,
    free: tuple = (),
    offset_groups: Any = None,
    pulling: bool = False,
) -> MaterialFit:
    """Fit a hysteretic contact law to contact segments (module docstring).

    Parameters
    ----------
    data : ContactData
        In-contact samples (angle [rad], rate [rad/s], offset-corrected torque [Nm]).
    model : {"sls", "hcu", "zhc", "kv"}
    T : float, optional
        Sample time [s]; default the median step of ``data.t``.
    starts : tuple of tuple of float, optional
        Starting material parameters (default the law's own).
    q_c0 : array_like, shape (S,), optional
        Starting surface angles [rad] (default a Kelvin-Voigt fit's).
    fixed : dict, optional
        Material parameters held (only the surface angles are fitted: a held-out
        evaluation).
    free : tuple of str
        With ``fixed``: the parameters fitted all the same (e.g. the stiffness of
        one run under a shared shape).
    offset_groups : array_like of int, shape (S,), optional
        For a law with the sensor's inertia (``zhc``): the offset group of each
        segment (its run, when runs are fitted together); default one group. Such a
        law refits a correction to the sensor offset per group, with the material
        (module docstring); empty: none refitted.
    pulling : bool
        The law may pull while in contact (not clipped at zero): a simulated contact,
        whose Kelvin-Voigt law pulls when it is left quickly (design.md section 2), as
        :func:`~tendonarm.ident.contact_models.fit_kelvin_voigt`'s hinge does.

    Returns
    -------
    MaterialFit

    Raises
    ------
    TendonarmError
        For an unknown model.
    """
    if model not in LAWS:
        raise TendonarmError(f"material model must be one of {', '.join(LAWS)}, got {model!r}")
    spec = replace(LAWS[model], clip=False) if pulling else LAWS[model]
    p, S = spec.n_params, data.n_seg
    T = float(np.median(np.diff(data.t))) if T is None else float(T)
    segments = segment_slices(np.asarray(data.sid))
    qc0 = _start_angles(data) if q_c0 is None else np.asarray(q_c0, float)
    groups = _offset_groups(spec, S, offset_groups)
    G = 0 if groups is None else int(groups.max()) + 1
    qc0 = np.concatenate((qc0, np.zeros(G)))
    lower = np.concatenate((spec.lower, np.full(S + G, -np.inf)))
    upper = np.concatenate((spec.upper, np.full(S + G, np.inf)))
    fitted = np.ones(p + S + G, bool)
    if fixed is not None:
        held = np.array([float(fixed[n]) for n in spec.names])
        fitted[:p] = [n in free for n in spec.names]
        pin = ~fitted[:p]
        lower[:p][pin] = held[pin] - 1e-12 * np.maximum(np.abs(held[pin]), 1.0)
        upper[:p][pin] = held[pin] + 1e-12 * np.maximum(np.abs(held[pin]), 1.0)
        starts = (tuple(held),)
    best = None
    for start in starts or spec.starts:
        sol = _solve(spec, data, np.concatenate((start, qc0)), lower, upper, segments, T, groups)
        if best is None or sol.cost < best.cost:
            best = sol
    theta = best.x
    yhat = _predict(spec, theta, data, segments, T, groups)
    e = data.y - yhat
    J = prediction_jacobian(spec, theta, data, segments, T, base=yhat, groups=groups)
    cols = np.flatnonzero(fitted)
    cov = np.zeros((theta.size, theta.size))
    sub, block = sandwich_covariance(J[:, cols], e, data.sid)
    cov[np.ix_(cols, cols)] = sub
    white = np.zeros_like(cov)
    white[np.ix_(cols, cols)] = white_covariance(J[:, cols], e)
    params = {n: float(theta[i]) for i, n in enumerate(spec.names)}
    stds, stds_white, corr = _summaries(spec, cov, white)
    intervals = normal_intervals(params, stds, LEVEL)
    for i, n in enumerate(spec.names):
        intervals[n] = [max(intervals[n][0], spec.lower[i]), min(intervals[n][1], spec.upper[i])]
    undetermined = [
        u for u in _undetermined(spec, theta, stds, corr, lower, upper)
        if fixed is None or all(part in free for part in u.split(":")[0].split("/"))
    ]  # fmt: skip
    notes = [] if best.success else [f"the optimizer stopped: {best.message}"]
    return MaterialFit(
        model, params, stds_white, stds, intervals,
        "sandwich",
        corr, undetermined, [float(v) for v in theta[p : p + S]], nrmse_fit(data.y, yhat),
        float(np.einsum("i,i->", e, e)), int(data.y.size), yhat, theta, cov, block, notes,
        np.asarray(data.sid, np.int64), [float(v) for v in theta[p + S :]],
    )  # fmt: skip
