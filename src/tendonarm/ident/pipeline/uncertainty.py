"""What a contact fit determines: intervals that hold for coloured residuals, and the rest.

:func:`fit_uncertainty` gives every fit of :func:`~tendonarm.ident.identify_contact`

- ``intervals``: parameter -> [low, high], 95 %, from the block sandwich covariance of
  :func:`~tendonarm.ident.materials.intervals.sandwich_covariance` (scores summed over
  blocks of a few residual correlation times inside each contact segment), clipped to
  the physical bounds; ``interval_method`` says so. For Kelvin-Voigt and Hunt-Crossley
  the Jacobian is taken by forward differences of their law in the material parameters
  and each segment's contact angle (the hysteretic laws carry their own);
- ``undetermined``: the parameters the data do not determine, judged on those same
  intervals: one at a physical bound (except a damping at zero, :data:`DAMPING`), a
  stiffness or exponent whose sandwich relative standard deviation exceeds
  :data:`~tendonarm.ident.contact_models.fitting.ILL_POSED_RELATIVE_STD` (a damping may
  be small), a pair correlated beyond
  :data:`~tendonarm.ident.contact_models.fitting.ILL_POSED_CORRELATION`;
- ``stiffness``: where k or n of a Hunt-Crossley law is undetermined, the combination
  that is: the secant stiffness of the loading branch ``k delta^(n-1)`` at the median
  penetration, with its sandwich standard deviation.

Today's estimator on a log in continuous contact keeps its own covariance
(``interval_method`` "white residuals": the thesis's estimator, whose residuals are those
of the filtered regression) and its verdict's checks; ``undetermined`` is then empty.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm.ident.contact_models.fitting import (
    ILL_POSED_CORRELATION,
    ILL_POSED_RELATIVE_STD,
    N_RANGE,
    ContactData,
)

__all__ = ["DAMPING", "LEVEL", "MAX_JACOBIAN", "fit_uncertainty"]

#: A damping at its bound 0 is a result (none resolved: the interval [0, high] says how
#: much there could be), not an undetermined parameter; every other bound is.
DAMPING = ("De", "lambda")

#: Confidence level of the intervals.
LEVEL = 0.95

#: Largest Jacobian (samples x parameters) a Kelvin-Voigt or Hunt-Crossley sandwich builds
#: (8 bytes each: 160 MB); a longer log keeps the white covariance and says so.
MAX_JACOBIAN = 2e7

_BOUNDS = {"Ke": (0.0, math.inf), "De": (0.0, math.inf), "k": (0.0, math.inf),
           "n": N_RANGE, "lambda": (0.0, math.inf)}  # fmt: skip
_SPREAD_CHECKED = ("Ke", "k", "n")  # a damping may be near zero and still be fine


def _predict(model, names, theta, data, hinge):
    p = dict(zip(names, theta[: len(names)], strict=True))
    qc = np.asarray(theta[len(names) :])[data.sid]
    d = data.q - qc
    if model == "kv":
        f = p["Ke"] * d + p["De"] * data.dq
        f = np.where(d > 0.0, f, 0.0) if hinge else f
    else:
        dn = np.maximum(d, 0.0) ** p["n"]
        f = dn * (p["k"] + p["lambda"] * data.dq)
    return f + p.get("torque_offset", 0.0)


def _jacobian(model, names, theta, data, hinge):
    base = _predict(model, names, theta, data, hinge)
    J = np.zeros((data.y.size, theta.size))
    for i in range(len(names)):
        h = 1e-6 * max(abs(theta[i]), 1e-3)
        moved = theta.copy()
        moved[i] += h
        J[:, i] = (_predict(model, names, moved, data, hinge) - base) / h
    moved = theta.copy()
    moved[len(names) :] += 1e-7  # each contact angle moves its own segment only
    J[np.arange(data.y.size), len(names) + data.sid] = (
        _predict(model, names, moved, data, hinge) - base
    ) / 1e-7
    return J


def _sandwich(fit, data: ContactData, hinge: bool):
    """(names, values, cov) of a Kelvin-Voigt or Hunt-Crossley fit's material parameters."""
    from tendonarm.ident.materials.intervals import sandwich_covariance

    names = list(fit.params)
    qc = np.asarray(fit.q_c_segments, float)
    if qc.size != data.n_seg:  # q measured from the contact (no angle fitted)
        qc = np.zeros(data.n_seg)
    values = np.array([fit.params[n] for n in names], float)
    p = len(names)
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(qc))):
        return names, values, np.full((p, p), np.inf)
    theta = np.concatenate((values, qc))
    J = _jacobian(fit.model, names, theta, data, hinge)
    free = np.array([n not in fit.bounds_active for n in names] + [fit.n_par > 2 or
                     fit.model == "hc"] * data.n_seg)  # fmt: skip
    cov = np.full((theta.size, theta.size), np.inf)
    cols = np.flatnonzero(free)
    cov[np.ix_(cols, cols)] = sandwich_covariance(J[:, cols], data.y - fit.yhat, data.sid)[0]
    return names, values, cov[:p, :p]


def _stiffness(model, params, C, delta):
    """Secant stiffness k delta^(n-1) and its sd [unit of Ke] (C over k, n, ...; a
    parameter held at its bound, inf in C, counts as known)."""
    k, n = params["k"], params["n"]
    value = k * delta ** (n - 1.0)
    g = np.array([delta ** (n - 1.0), value * math.log(delta)])
    sub = C[:2, :2]
    ok = np.isfinite(np.diag(sub))
    if not np.any(ok):
        return value, math.inf
    var = float(g[ok] @ sub[np.ix_(ok, ok)] @ g[ok])
    return value, math.sqrt(max(var, 0.0)) if math.isfinite(var) else math.inf


def _judged(names, values, stds, C, at_bound):
    out = [f"{n}: at its bound" for n in at_bound if n not in DAMPING]
    for i, n in enumerate(names):
        if n in at_bound or n == "torque_offset":  # a damping at 0: its interval [0, hi]
            continue
        s = stds[n]
        if not math.isfinite(s):
            out.append(f"{n}: not determined (singular information matrix)")
        elif n in _SPREAD_CHECKED and s > ILL_POSED_RELATIVE_STD * abs(values[i]):
            out.append(f"{n}: not determined ({values[i]:.4g} +- {s:.3g}, sandwich)")
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if "torque_offset" in (names[i], names[j]):
                continue
            den = stds[names[i]] * stds[names[j]]
            c = C[i, j] / den if math.isfinite(den) and den > 0 else math.nan
            if math.isfinite(c) and abs(c) > ILL_POSED_CORRELATION:
                out.append(f"{names[i]}/{names[j]}: not separable (correlation {c:+.5f})")
    return out


def fit_uncertainty(fit, data: ContactData, *, hinge: bool = True, base=None,
                    method: str = "sandwich", n_boot: int = 200, T: float | None = None,
                    ) -> dict:  # fmt: skip
    """Intervals, their method, what is undetermined and the determined stiffness of a fit.

    With ``method="bootstrap"`` the intervals are :func:`_bootstrapped` instead (at least
    :data:`~tendonarm.ident.materials.intervals.BOOTSTRAP_MIN_SEGMENTS` segments; fewer keep
    the sandwich and say why in ``interval_method``).

    Parameters
    ----------
    fit : ContactModelFit or MaterialFit or None
        The reported fit (None: today's estimator ``base`` is reported).
    data : ContactData
        The samples it was fitted to.
    hinge : bool
        The Kelvin-Voigt law has its hinge (intermittent contact).
    base : IdentificationResult, optional
        Today's estimator's result, when ``fit`` is None.
    method : {"sandwich", "bootstrap"}
        How the intervals are made.
    n_boot : int
        Draws of the segment bootstrap.
    T : float, optional
        Sample time [s] (the hysteretic laws' refits).

    Returns
    -------
    dict
        ``{"intervals": {name: [low, high]}, "interval_method": str,
        "undetermined": [str], "stiffness": {"delta", "value", "std"} or None}``.
    """
    out = _sandwich_uncertainty(fit, data, hinge, base)
    if method == "bootstrap" and fit is not None:
        out = _bootstrapped(out, fit, data, hinge, n_boot, T)
    return out


def _bootstrapped(out: dict, fit, data: ContactData, hinge: bool, n_boot: int, T) -> dict:
    """The segment bootstrap's percentile intervals in place of the sandwich's, and
    "not determined" judged on them (a bootstrap sd: the interval's width over 2 z)."""
    from scipy.stats import norm

    from tendonarm.ident.contact_models import fit_hunt_crossley, fit_kelvin_voigt
    from tendonarm.ident.materials.fit import fit_material
    from tendonarm.ident.materials.intervals import BOOTSTRAP_MIN_SEGMENTS, segment_bootstrap

    if data.n_seg < BOOTSTRAP_MIN_SEGMENTS:
        return {
            **out,
            "interval_method": f"sandwich (a segment bootstrap needs "
            f"{BOOTSTRAP_MIN_SEGMENTS} contact segments, this log has {data.n_seg})",
        }
    names = [n for n in fit.params if n != "torque_offset"]
    if fit.model == "kv":

        def refit(d, pick):
            return fit_kelvin_voigt(d, hinge=hinge).params
    elif fit.model == "hc":

        def refit(d, pick):
            return fit_hunt_crossley(d, kv=fit_kelvin_voigt(d)).params
    else:
        start = (tuple(fit.theta[: len(fit.params)]),)
        qc = np.asarray(fit.q_c_segments, float)

        def refit(d, pick):
            return fit_material(d, fit.model, T=T, starts=start, q_c0=qc[pick]).params

    intervals, n_ok = segment_bootstrap(refit, data, names, n_boot=n_boot, level=LEVEL)
    z = float(norm.ppf(0.5 + LEVEL / 2.0))
    und = [u for u in out["undetermined"] if "sandwich" not in u]
    for n in names:
        lo, hi = intervals[n]
        v = fit.params[n]
        if n not in DAMPING and (hi - lo) / (2 * z) > ILL_POSED_RELATIVE_STD * abs(v):
            und.append(f"{n}: not determined ({v:.4g}, 95 % [{lo:.4g}, {hi:.4g}], bootstrap)")
    method = f"segment bootstrap ({n_ok} of {n_boot} draws of {data.n_seg} contacts)"
    return {**out, "intervals": intervals, "interval_method": method, "undetermined": und}


def _sandwich_uncertainty(fit, data: ContactData, hinge: bool, base) -> dict:
    """:func:`fit_uncertainty` by the sandwich (module docstring)."""
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + LEVEL / 2.0))
    if fit is None:
        names = ["Ke", "De"]
        values = np.array([base.Ke, base.De], float)
        stds = {n: float(getattr(base, f"{n}_std", math.inf) or math.inf) for n in names}
        iv = {n: [v - z * stds[n], v + z * stds[n]] for n, v in zip(names, values, strict=True)}
        # not judged again here: a second fit and its (M, P) Jacobian on a long continuous
        # log cost 145 MB over the reading's 4 x its arrays (tests/reliability)
        return {"intervals": iv, "interval_method": "white residuals (the continuous-contact "
                "estimator's covariance)", "undetermined": [], "stiffness": None}  # fmt: skip
    if hasattr(fit, "interval_method"):  # a hysteretic law: its own sandwich
        out = {"intervals": dict(fit.intervals), "interval_method": fit.interval_method,
               "undetermined": list(fit.undetermined), "stiffness": None}  # fmt: skip
        if fit.model in ("hcu", "zhc") and any(u.split(":")[0] in ("k", "n", "k/n") for u in
                                      fit.undetermined):  # fmt: skip
            delta = _median_penetration(data, fit.q_c_segments)
            value, std = fit.stiffness(delta)
            out["stiffness"] = {"delta": delta, "value": value, "std": std}
        return out
    width = len(fit.params) + data.n_seg
    if data.y.size * width > MAX_JACOBIAN:  # the white covariance, said so
        names = list(fit.params)
        values = np.array([fit.params[n] for n in names], float)
        C = np.diag([fit.stds.get(n, math.inf) ** 2 for n in names])
        method = (f"white residuals (a sandwich needs a {data.y.size} x {width} Jacobian, "
                  f"over {MAX_JACOBIAN:.0e} entries)")  # fmt: skip
    else:
        names, values, C = _sandwich(fit, data, hinge)
        method = "sandwich"
    stds = {n: math.sqrt(C[i, i]) if np.isfinite(C[i, i]) else math.inf
            for i, n in enumerate(names)}  # fmt: skip
    intervals = {}
    for i, n in enumerate(names):
        lo, hi = _BOUNDS.get(n, (-math.inf, math.inf))
        intervals[n] = [max(values[i] - z * stds[n], lo), min(values[i] + z * stds[n], hi)]
    und = _judged(names, values, stds, C, list(fit.bounds_active))
    if fit.ill_posed and "not separable" in fit.ill_posed and not any("/" in u for u in und):
        und.append(fit.ill_posed)  # the white covariance's correlation, also a symptom
    stiffness = None
    if fit.model == "hc" and any(u.split(":")[0] in ("k", "n", "k/n") for u in und):
        delta = _median_penetration(data, fit.q_c_segments)
        value, std = _stiffness(fit.model, fit.params, C, delta)
        stiffness = {"delta": delta, "value": value, "std": std}
    return {"intervals": intervals, "interval_method": method,
            "undetermined": und, "stiffness": stiffness}  # fmt: skip


def _median_penetration(data: ContactData, q_c_segments) -> float:
    pen = data.q - np.asarray(q_c_segments, float)[data.sid]
    pen = pen[pen > 0]
    return float(np.median(pen)) if pen.size else math.nan
