"""T1 (thesis Table 5.1): the forgetting factor ``beta = exp(-T/Tf)`` (5.6)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.experiments._common import (
    ExperimentResult,
    Progress,
    Table,
    new_figure,
    report_progress,
)

__all__ = ["T1Result", "forgetting_factor", "run_t1"]

#: Table 5.1 of the thesis: Tf [s] -> its rounded beta at T = 1 ms.
SEED_BETA = {0.1: 0.99, 1.0: 0.999, 10.0: 0.9999}


def forgetting_factor(Tf: float, T: float = 0.001) -> float:
    """``beta = exp(-T / Tf)`` (5.6): data ``Tf`` old weigh ``1/e`` of the newest.

    Parameters
    ----------
    Tf : float
        Forgetting time constant [s], > 0.
    T : float
        Sampling period [s].
    """
    if not (Tf > 0 and T > 0):
        raise ValueError("Tf and T must be positive")
    return math.exp(-T / Tf)


@dataclass(frozen=True)
class T1Result(ExperimentResult):
    """Forgetting factors of Table 5.1.

    Attributes
    ----------
    T : float
        Sampling period [s].
    Tf : tuple of float
        Time constants [s].
    beta : tuple of float
        ``exp(-T/Tf)`` [-].
    seed_beta : tuple of float
        The thesis's rounded values.
    """

    T: float
    Tf: tuple[float, ...]
    beta: tuple[float, ...]
    seed_beta: tuple[float, ...]

    id = "T1"
    title = "Forgetting factor of the RLS"
    thesis_ref = "Table 5.1, equation (5.6)"

    def to_dict(self) -> dict[str, Any]:
        return {
            "T": self.T,
            "beta": {f"{tf:g}": b for tf, b in zip(self.Tf, self.beta, strict=True)},
            "thesis_beta": {f"{tf:g}": b for tf, b in zip(self.Tf, self.seed_beta, strict=True)},
            "memory_samples": {
                f"{tf:g}": 1.0 / (1.0 - b) for tf, b in zip(self.Tf, self.beta, strict=True)
            },
        }

    def tables(self) -> dict[str, Table]:
        rows = tuple(
            (
                f"{tf:g} s",
                f"{self.T * 1e3:g} ms",
                f"{b:.7f}",
                f"≈ {sb:g}",
                f"{1.0 / (1.0 - b):.0f}",
            )
            for tf, b, sb in zip(self.Tf, self.beta, self.seed_beta, strict=True)
        )
        return {
            "table_5_1": Table(
                "table_5_1",
                "Table 5.1: forgetting factor β = exp(−T/T_f)",
                ("T_f", "T", "β (ours)", "β (thesis)", "memory 1/(1−β) [samples]"),
                rows,
                "The thesis rounds β; 1 − β ≈ T/T_f, so the RLS remembers about T_f/T samples.",
            )
        }

    def figures(self):
        fig, ax = new_figure(figsize=(7.0, 3.8))
        age = np.linspace(0.0, 30.0, 601)
        for tf, b in zip(self.Tf, self.beta, strict=True):
            ax.semilogy(age, b ** (age / self.T), lw=1.4, label=f"T_f = {tf:g} s, β = {b:.5f}")
        ax.axhline(math.exp(-1.0), color="0.4", ls="--", lw=1.0, label="1/e (37 %)")
        ax.set_ylim(1e-4, 1.5)
        ax.set_xlabel("age of a sample [s]")
        ax.set_ylabel("weight β^(age/T) [-]")
        ax.set_title("T1: exponential forgetting of the RLS (5.5), T = 1 ms")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="lower left", fontsize="small")
        return {"t1_forgetting_weights": fig}

    def summary(self) -> str:
        parts = ", ".join(
            f"T_f = {tf:g} s gives β = {b:.6f}" for tf, b in zip(self.Tf, self.beta, strict=True)
        )
        return (
            f"At T = {self.T * 1e3:g} ms, {parts}: the thesis's 0.99, 0.999 and 0.9999 are these "
            "values rounded. A sample T_f old weighs 1/e (37 %) of the newest one."
        )

    def checks(self) -> dict[str, bool]:
        return {
            "β rounds to the thesis's value": all(
                abs(b - sb) < 0.5 * 10 ** -(len(f"{sb:g}") - 2)
                for b, sb in zip(self.beta, self.seed_beta, strict=True)
            )
        }


def run_t1(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> T1Result:
    """Compute Table 5.1 (no simulation).

    Parameters
    ----------
    quick, rng : optional
        Accepted for uniformity with the other experiments; change nothing.
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    T1Result

    See Also
    --------
    tendonarm.ident.forgetting_factor : beta = exp(-T/Tf).
    tendonarm.experiments.select : Choose experiments by id.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 5.4, Table 5.1.
    .. [2] L. Ljung, *System Identification: Theory for the User*, 2nd ed. Prentice Hall, 1999.
    """
    T = 0.001
    Tf = tuple(SEED_BETA)
    beta = tuple(forgetting_factor(tf, T) for tf in Tf)
    report_progress(progress, 1.0)
    return T1Result(T=T, Tf=Tf, beta=beta, seed_beta=tuple(SEED_BETA.values()))
