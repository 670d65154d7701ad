"""The time history of a recursive estimate: :class:`RLSTrack`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["RLSTrack"]


@dataclass(frozen=True, eq=False)
class RLSTrack:
    """What :meth:`RecursiveLeastSquares.run` recorded.

    Attributes
    ----------
    alpha : ndarray, shape (n_samples, n)
        Estimate after each sample (empty with ``record=False``).
    P_diag : ndarray, shape (n_samples, n)
        Diagonal of P after each sample.
    P_trace : ndarray, shape (n_samples,)
        Trace of P after each sample.
    eps : ndarray, shape (n_samples,)
        A-priori prediction errors (6.4).
    updated : ndarray of bool, shape (n_samples,)
        False where the step was skipped (conditional updating, or no excitation
        with directional forgetting).
    skipped : int
        Number of skipped steps.
    max_trace : float
        Largest trace of P over the run (initial P included).
    alpha_final : ndarray, shape (n,)
    P_final : ndarray, shape (n, n)
    n_updates : int
        Number of steps in which alpha and P were updated.
    changes : ndarray of int
        Rows at which the change detector raised an alarm and reset P (empty
        without a detector).
    """

    alpha: np.ndarray
    P_diag: np.ndarray
    P_trace: np.ndarray
    eps: np.ndarray
    updated: np.ndarray
    skipped: int
    max_trace: float
    alpha_final: np.ndarray
    P_final: np.ndarray
    n_updates: int
    changes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def to_dict(self) -> dict[str, Any]:
        """Summary (no per-sample arrays) as a JSON-ready dict."""
        return {
            "n_samples": int(self.P_trace.shape[0]),
            "skipped": int(self.skipped),
            "n_updates": int(self.n_updates),
            "max_trace": float(self.max_trace),
            "alpha_final": [float(a) for a in self.alpha_final],
            "P_final": self.P_final.tolist(),
            "changes": [int(k) for k in self.changes],
        }

    def plot(self, ax: Any = None, *, T: float | None = None):
        """Parameter estimates and the trace of P against time.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw only the estimates on it; default: a new Figure with two panels.
        T : float, optional
            Sample time [s] for a time axis; default: sample numbers.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        if ax is None:
            fig = Figure(figsize=(7, 5), layout="constrained")
            ax1, ax2 = fig.subplots(2, 1, sharex=True)
        else:
            ax1 = ax
            fig = ax.figure
            ax2 = None
        k = np.arange(self.alpha.shape[0])
        x = k if T is None else k * T
        xlabel = "sample [-]" if T is None else "time [s]"
        for i in range(self.alpha.shape[1]):
            ax1.plot(x, self.alpha[:, i], label=f"alpha[{i}]")
        ax1.set_ylabel("estimate [units of alpha]")
        ax1.legend(loc="best")
        ax1.grid(True, alpha=0.3)
        ax1.set_xlabel(xlabel)
        if ax2 is not None:
            ax2.semilogy(x, self.P_trace, color="k", label="trace P")
            ax2.set_xlabel(xlabel)
            ax2.set_ylabel("trace P [units of alpha^2]")
            ax2.legend(loc="best")
            ax2.grid(True, alpha=0.3)
        return fig
