"""The residual tests of an identification in one object: :func:`residual_analysis`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.signals.correlation import (
    CorrelationResult,
    as_signal,
    autocorrelation_of,
    centered,
    cross_correlation_of,
    normal_quantile,
)
from tendonarm.ident.signals.whiteness import (
    BartlettResult,
    LjungBoxResult,
    bartlett_of,
    ljung_box_of,
)

__all__ = ["ResidualAnalysis", "residual_analysis"]


@dataclass(frozen=True, eq=False)
class ResidualAnalysis:
    """MATLAB-``resid``-like residual analysis: whiteness and independence of the input.

    Attributes
    ----------
    autocorrelation : CorrelationResult
        Autocorrelation of the residuals, lags 0..max_lag.
    cross_correlation : tuple of CorrelationResult
        One per input channel, lags -max_lag..max_lag (empty without input).
    bartlett : BartlettResult
        Cumulative-periodogram test of the residuals (alpha = 0.05).
    ljung_box : LjungBoxResult
        Portmanteau test of the residuals over ``max_lag`` lags (alpha = 0.05).
    """

    autocorrelation: CorrelationResult
    cross_correlation: tuple[CorrelationResult, ...]
    bartlett: BartlettResult
    ljung_box: LjungBoxResult

    @property
    def white(self) -> bool:
        """Residual autocorrelation inside its band at every lag 1..max_lag."""
        return self.autocorrelation.passed

    @property
    def independent(self) -> bool:
        """Residual-input cross-correlation inside its band at every lag (True without u)."""
        return all(c.passed for c in self.cross_correlation)

    @property
    def passed(self) -> bool:
        """Both ``white`` and ``independent``."""
        return self.white and self.independent

    def to_dict(self) -> dict[str, Any]:
        """Nested JSON-ready dictionary of all four analyses and the verdicts."""
        return {
            "white": bool(self.white),
            "independent": bool(self.independent),
            "passed": bool(self.passed),
            "autocorrelation": self.autocorrelation.to_dict(),
            "cross_correlation": [c.to_dict() for c in self.cross_correlation],
            "bartlett": self.bartlett.to_dict(),
            "ljung_box": self.ljung_box.to_dict(),
        }

    def plot(self, ax: Any = None, *, fig: Any = None):
        """Stacked panels like MATLAB's ``resid``: autocorrelation, then cross-correlation(s).

        Parameters
        ----------
        ax : sequence of matplotlib Axes, optional
            One Axes per panel (1 + number of inputs).  A Figure passed here is
            treated as ``fig``.
        fig : matplotlib Figure, optional
            Figure to add the panels to; a new one is made when neither is given.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        if isinstance(ax, Figure):
            fig, ax = ax, None
        n_panels = 1 + len(self.cross_correlation)
        if ax is None:
            if fig is None:
                fig = Figure(figsize=(6.4, 2.6 * n_panels + 0.4), layout="constrained")
            axes = fig.subplots(n_panels, 1, squeeze=False)[:, 0]
        else:
            axes = np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
            if axes.size != n_panels:
                raise TendonarmError(
                    f"ResidualAnalysis.plot needs {n_panels} axes, got {axes.size}"
                )
            fig = axes[0].figure
        self.autocorrelation.plot(axes[0])
        for i, (c, a) in enumerate(zip(self.cross_correlation, axes[1:], strict=True)):
            name = "u" if len(self.cross_correlation) == 1 else f"u_{i}"
            c.plot(a, title=f"Cross-correlation of e(t) with input {name}(t - τ)")
        return fig


def residual_analysis(
    e: Any,
    u: Any = None,
    max_lag: int = 25,
    alpha: float = 0.01,
    *,
    bartlett: Any = None,
    overwrite: bool = False,
) -> ResidualAnalysis:
    """Residual analysis of an identified model, as MATLAB's ``resid``.

    Parameters
    ----------
    e : array_like, shape (N,) or (N, 1)
        Residuals (prediction or simulation errors).
    u : array_like, shape (N,) or (N, n_u), optional
        Input(s), time-major; omit for a pure whiteness check.
    max_lag : int
        Largest lag of the correlations and the Ljung-Box sum.
    alpha : float
        Per-lag significance of the correlation bands (0.01: 99 %, MATLAB's default).
        Bartlett and Ljung-Box use 0.05.
    bartlett : BartlettResult, optional
        :func:`bartlett_test` of ``e``, when it has been run already (not run again).
    overwrite : bool
        ``e`` and ``u`` (float arrays) may be overwritten: they are centred in place,
        not copied (each is centred once for all the tests).

    Returns
    -------
    ResidualAnalysis
    """
    z = normal_quantile(alpha)
    a = centered(as_signal(e), overwrite)
    acf = autocorrelation_of(a, max_lag, alpha, z)
    cross: list[CorrelationResult] = []
    if u is not None:
        U = np.asarray(u, dtype=float)
        if U.ndim == 1:
            U = U[:, None]
        if U.ndim != 2:
            raise TendonarmError(f"u must have shape (N,) or (N, n_u), got {U.shape}")
        for i in range(U.shape[1]):
            b = centered(as_signal(U[:, i], "u"), overwrite)
            cross.append(cross_correlation_of(a, b, max_lag, alpha, z))
            del b
    return ResidualAnalysis(
        autocorrelation=acf,
        cross_correlation=tuple(cross),
        bartlett=bartlett_of(a, 0.05) if bartlett is None else bartlett,
        ljung_box=ljung_box_of(a, max_lag, 0.05, 0),
    )
