"""The outcome of an identification of the environment: :class:`IdentificationResult`.

Every estimator (:mod:`tendonarm.ident.offline`) returns one. All of them are
judged the same way, in the torque domain: the measured torque ``tau`` against
the torque the estimate predicts from the measured motion,

    tau_hat = Ke (q - q_c) + De dq_s,

where ``dq_s`` is a zero-phase derivative of the measured angle (a central
difference of order 16, low-passed without phase lag at four times the motion's
bandwidth so that encoder quantization does not dominate it). The residual
``e = tau - tau_hat`` is then, for a correct model, the force sensor's noise,
and its whiteness (Bartlett's test, :func:`tendonarm.ident.signals.whiteness.bartlett_test`)
and its correlation with the motion (:func:`tendonarm.ident.signals.residuals.residual_analysis`)
are meaningful, and fit percentages of different methods are comparable.

The residual tests cost more than the fit itself (FFTs over the whole log), so a
result computes them on first access of ``whiteness`` or ``residuals`` (also
through :meth:`IdentificationResult.to_dict` and ``summary``), once.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendonarm.ident.diagnostics.units import JOINT, ContactUnits
from tendonarm.ident.numerics import json_number, jsonable
from tendonarm.io.atomic import atomic_file

__all__ = ["IdentificationResult", "IdentificationTrack"]


@dataclass(frozen=True, eq=False)
class IdentificationTrack:
    """Time history of a recursive estimate.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Time of each regression row [s].
    Ke : ndarray, shape (N,)
        Stiffness estimate [Nm/rad] (NaN where the discrete model has no physical pair).
    De : ndarray, shape (N,)
        Damping estimate [Nm s/rad].
    P_diag : ndarray, shape (N, n)
        Diagonal of the RLS covariance P (units of the regression parameters).
    q_c : ndarray, shape (N,) or None
        Contact-angle estimate [rad] (with an offset).
    updated : ndarray of bool, shape (N,)
        False where the RLS step was skipped.
    parameter_names : tuple of str
        Names of the regression parameters behind ``P_diag``.
    """

    time: np.ndarray
    Ke: np.ndarray
    De: np.ndarray
    P_diag: np.ndarray
    q_c: np.ndarray | None = None
    updated: np.ndarray | None = None
    parameter_names: tuple[str, ...] = ()

    def to_csv(self, path: str | Path) -> None:
        """Write ``time, Ke, De, P_0, P_1(, ...)`` one row per sample, atomically.

        Parameters
        ----------
        path : str or Path
        """
        n = self.P_diag.shape[1]
        with atomic_file(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["time", "Ke", "De", *[f"P_{i}" for i in range(n)]])
            for k in range(self.time.size):
                w.writerow(
                    [
                        f"{self.time[k]:.9g}",
                        f"{self.Ke[k]:.10g}",
                        f"{self.De[k]:.10g}",
                        *[f"{self.P_diag[k, i]:.10g}" for i in range(n)],
                    ]
                )


class _Pending:
    """Marker of a residual test not computed yet."""

    def __repr__(self) -> str:
        return "<computed on first access>"


_PENDING = _Pending()


class _OnFirstAccess:
    """A dataclass field that, when not given, is computed from the instance on first access.

    Given to the constructor, the value is stored as it is (None included); left
    out (the default :data:`_PENDING`), nothing is stored until the field is read,
    then ``compute(obj)`` runs once and its value is kept. The value lives in the
    instance's ``__dict__`` under another name, so a frozen dataclass stays frozen
    to its users (its ``__setattr__`` refuses before this descriptor is reached);
    only the dataclass's own ``__init__``, which goes through
    ``object.__setattr__``, calls :meth:`__set__`.
    """

    def __init__(self, compute):
        self._compute = compute

    def __set_name__(self, owner, name):
        self._key = f"_{name}_value"

    def __get__(self, obj, objtype=None):
        if obj is None:  # the dataclass asks the class for the field's default
            return _PENDING
        try:
            return obj.__dict__[self._key]
        except KeyError:
            value = self._compute(obj)
            obj.__dict__[self._key] = value
            return value

    def __set__(self, obj, value):
        # pending: no entry (so a pickle or copy holds no marker and computes on its own)
        if value is not _PENDING:
            obj.__dict__[self._key] = value

    def unkept(self, obj):
        """The value: the kept one if there is one, else computed and not kept."""
        try:
            return obj.__dict__[self._key]
        except KeyError:
            return self._compute(obj)


def _prediction_of(res: IdentificationResult) -> np.ndarray:
    """``Ke (angle - q_c) + De rate`` (``LogContext.predict``)."""
    if res._angle is None or res._rate is None:
        return np.empty(0)
    if not all(math.isfinite(v) for v in (res.Ke, res.De, 0.0 if res.q_c is None else res.q_c)):
        return np.full(res.y.size, np.nan)
    out = res._angle - (0.0 if res.q_c is None else res.q_c)
    out *= res.Ke
    out += res.De * res._rate
    return out


def _whiteness_of(res: IdentificationResult):
    from tendonarm.errors import TendonarmError
    from tendonarm.ident.signals.whiteness import bartlett_test

    e = res.residual
    if e.size == 0 or not np.all(np.isfinite(e)):
        return None
    try:
        return bartlett_test(e, overwrite=True)  # e is ours
    except (TendonarmError, ValueError):
        return None


def _residuals_of(res: IdentificationResult):
    from tendonarm.errors import TendonarmError
    from tendonarm.ident.signals.residuals import residual_analysis

    e = res.residual
    if e.size == 0 or not np.all(np.isfinite(e)):
        return None
    u = res._angle
    try:
        # e and u - mean(u) are ours: centred in place; the Bartlett test, already run
        # for whiteness, is not run again
        return residual_analysis(
            e, None if u is None else u - u.mean(), max_lag=25, bartlett=res.whiteness,
            overwrite=True,
        )  # fmt: skip
    except (TendonarmError, ValueError):
        return None


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """Ke, De (and q_c) identified from a log, with their uncertainty and residual tests.

    Attributes
    ----------
    method : str
        "oe", "ls", "svf-rls" or "rls".
    Ke : float
        Stiffness [Nm/rad].
    De : float
        Damping [Nm s/rad].
    q_c : float or None
        Contact angle [rad] when an offset was estimated.
    Ke_std, De_std : float
        Standard deviations [Nm/rad], [Nm s/rad].
    q_c_std : float or None
        [rad].
    fit_percent : float
        :func:`nrmse_fit` of the measured against the predicted torque [%].
    n_samples : int
        Samples of the log used.
    whiteness : BartlettResult or None
        Bartlett's test of the torque residual (None if it could not be run).
        Computed on first access unless given to the constructor.
    residuals : ResidualAnalysis or None
        Auto- and cross-correlation analysis of the residual with the angle, 25 lags.
        Computed on first access unless given to the constructor.
    t : ndarray, shape (M,)
        Time of the compared samples [s].
    y : ndarray, shape (M,)
        Measured torque [Nm].
    yhat : ndarray, shape (M,)
        Predicted ("simulated") torque [Nm]. Computed on first access from
        ``_angle`` and ``_rate`` unless given to the constructor (empty without them).
    track : IdentificationTrack or None
        For recursive methods.
    details : dict
        Method-specific extras (JSON-ready): SVF bandwidth, domain, condition
        numbers, skipped updates, largest trace of P, ...

    Notes
    -----
    ``_angle`` (shape (M,), [rad]) is the measured angle on the compared
    samples, kept for the cross-correlation of ``residuals``; without it the
    analysis covers the residual alone. ``_rate`` (shape (M,), [rad/s]) is the
    smoothed angle rate on them; with ``_angle`` it gives ``yhat``.
    """

    method: str
    Ke: float
    De: float
    q_c: float | None
    Ke_std: float
    De_std: float
    q_c_std: float | None
    fit_percent: float
    n_samples: int
    whiteness: Any = _OnFirstAccess(_whiteness_of)
    residuals: Any = _OnFirstAccess(_residuals_of)
    t: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    y: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    yhat: Any = _OnFirstAccess(_prediction_of)
    track: IdentificationTrack | None = field(default=None, repr=False)
    details: dict = field(default_factory=dict, repr=False)
    _angle: np.ndarray | None = field(default=None, repr=False)
    _rate: np.ndarray | None = field(default=None, repr=False)

    @property
    def residual(self) -> np.ndarray:
        """``y - yhat`` [Nm], shape (M,)."""
        # a prediction not read yet is computed for this and not kept (a log's length)
        return self.y - type(self).__dict__["yhat"].unkept(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (NaN and inf become None).

        Returns
        -------
        dict
            Estimates, standard deviations, fit, whiteness and details.
        """
        w = None
        if self.whiteness is not None:
            w = {
                "statistic": json_number(self.whiteness.statistic),
                "bound": json_number(self.whiteness.bound),
                "passed": bool(self.whiteness.passed),
                "p_value": json_number(self.whiteness.p_value),
            }
        out: dict[str, Any] = {
            "method": self.method,
            "Ke": json_number(self.Ke),
            "De": json_number(self.De),
            "Ke_std": json_number(self.Ke_std),
            "De_std": json_number(self.De_std),
            "q_c": json_number(self.q_c),
            "q_c_std": json_number(self.q_c_std),
            "fit_percent": json_number(self.fit_percent),
            "n_samples": int(self.n_samples),
            "whiteness": w,
        }
        if self.residuals is not None:
            out["residuals_white"] = bool(self.residuals.white)
            out["residuals_independent"] = bool(self.residuals.independent)
        out["details"] = jsonable(self.details)
        return out

    def summary(self, units: ContactUnits = JOINT) -> str:
        """A few human-readable lines.

        Parameters
        ----------
        units : ContactUnits, optional
            The units to state (default :data:`~tendonarm.ident.diagnostics.units.JOINT`,
            rad and Nm).

        Returns
        -------
        str
            Ke, De (and q_c) with their standard deviations, the fit and the whiteness verdict.
        """

        def pm(v, s, unit):
            if v is None or not math.isfinite(v):
                return "n/a"
            tail = f" +- {s:.3g}" if s is not None and math.isfinite(s) else ""
            return f"{v:.6g}{tail} {unit}"

        lines = [
            f"method      {self.method}",
            f"Ke          {pm(self.Ke, self.Ke_std, units.of('Ke'))}",
            f"De          {pm(self.De, self.De_std, units.of('De'))}",
        ]
        if self.q_c is not None:
            lines.append(f"q_c         {pm(self.q_c, self.q_c_std, units.angle)}")
        fit = "n/a" if not math.isfinite(self.fit_percent) else f"{self.fit_percent:.2f} %"
        lines.append(f"fit         {fit} ({units.torque_word}, NRMSE)")
        lines.append(f"samples     {self.n_samples}")
        if self.whiteness is not None:
            verdict = "white" if self.whiteness.passed else "not white"
            lines.append(
                f"residuals   Bartlett {self.whiteness.statistic:.4f} vs bound "
                f"{self.whiteness.bound:.4f} at 95 %: {verdict}"
            )
        for note in self.details.get("notes", []):
            lines.append(f"note        {note}")
        return "\n".join(lines)

    def plot(self, ax: Any = None):
        """Measured vs predicted torque and the residual; Ke and De tracks if recursive.

        Parameters
        ----------
        ax : matplotlib Axes or sequence of Axes, optional
            One Axes: only the torque comparison is drawn on it. A sequence: the
            panels in order (torque, residual[, Ke, De]). None: a new Figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        n_panels = 4 if self.track is not None else 2
        if ax is None:
            fig = Figure(figsize=(8, 2.3 * n_panels + 0.5), layout="constrained")
            axes = list(fig.subplots(n_panels, 1, squeeze=False)[:, 0])
        else:
            axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
            fig = axes[0].figure
        a = axes[0]
        a.plot(self.t, self.y, color="0.55", lw=0.8, label="measured")
        a.plot(self.t, self.yhat, color="C0", lw=1.0, label="simulated")
        a.set_ylabel("torque [Nm]")
        fit = f"{self.fit_percent:.1f} %" if math.isfinite(self.fit_percent) else "n/a"
        a.set_title(
            f"{self.method}: Ke = {self.Ke:.4g} Nm/rad, De = {self.De:.4g} Nm s/rad, fit {fit}"
        )
        a.legend(loc="best", fontsize="small")
        a.grid(True, alpha=0.3)
        if len(axes) > 1:
            a = axes[1]
            a.plot(self.t, self.residual, color="C3", lw=0.6, label="residual")
            a.set_ylabel("residual [Nm]")
            a.set_xlabel("time [s]")
            a.legend(loc="best", fontsize="small")
            a.grid(True, alpha=0.3)
        if self.track is not None and len(axes) > 3:
            tr = self.track
            for a, values, value, name, unit in (
                (axes[2], tr.Ke, self.Ke, "Ke", "Nm/rad"),
                (axes[3], tr.De, self.De, "De", "Nm s/rad"),
            ):
                a.plot(tr.time, values, color="C0", label=f"{name} estimate")
                a.axhline(value, color="k", ls="--", lw=0.8, label=f"final {value:.4g}")
                a.set_ylabel(f"{name} [{unit}]")
                a.legend(loc="best", fontsize="small")
                a.grid(True, alpha=0.3)
                finite = values[np.isfinite(values)]
                if finite.size:
                    lo, hi = np.percentile(finite, [2, 98])
                    pad = 0.1 * (hi - lo) + 1e-12 * max(abs(lo), abs(hi), 1.0)
                    a.set_ylim(min(lo, value) - pad, max(hi, value) + pad)
            axes[3].set_xlabel("time [s]")
        return fig
