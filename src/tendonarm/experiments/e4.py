"""E4 (thesis 6.2.3-6.2.4, Figure 6.8): Bartlett's whiteness test of C ``rand()`` vs the LFG.

The thesis shows that its excitation from the C ``rand()`` instruction fails
Bartlett's cumulative-periodogram test while a Lagged Fibonacci generator
passes. A faithful ANSI-C ``rand()`` (an LCG returning the state's high bits)
in fact passes too; what fails is the common misuse of its *low* bits
(``rand() % 16`` from a library that returns the whole state, period 16),
which is what the thesis's figure looks like. All three are tested on the same
number of samples as the on-line identification window (0.5-10 s at 1 kHz).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.experiments._common import (
    ExperimentResult,
    Progress,
    Table,
    new_figure,
    report_progress,
)
from tendonarm.ident.excitation import white_noise
from tendonarm.ident.whiteness import BartlettResult, bartlett_test

__all__ = ["GENERATORS", "E4Result", "run_e4"]

#: key -> (white_noise generator, label)
GENERATORS = {
    "lcg": ("lcg_lowbits", "C rand(), low bits (rand() % 16)"),
    "lcg_faithful": ("lcg", "C rand(), faithful (high bits)"),
    "lfg": ("lfg", "Lagged Fibonacci (24, 55)"),
}


@dataclass(frozen=True, eq=False)
class E4Result(ExperimentResult):
    """Bartlett test of each excitation generator.

    Attributes
    ----------
    n_samples : int
        Length of each tested signal.
    results : dict of str to BartlettResult
        Keyed ``lcg`` (the low-bits misuse, like the thesis's Figure 6.8),
        ``lcg_faithful`` and ``lfg``.
    signals : dict of str to ndarray
        The first 200 samples of each excitation [Nm].
    std : float
        Standard deviation of the excitations [Nm].
    """

    n_samples: int
    results: dict[str, BartlettResult] = field(repr=False)
    signals: dict[str, np.ndarray] = field(repr=False)
    std: float = 0.05

    id = "E4"
    title = "Whiteness of the excitation: C rand() against the Lagged Fibonacci generator"
    thesis_ref = "sections 6.2.3-6.2.4, Figure 6.8"

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"n_samples": self.n_samples}
        for key, r in self.results.items():
            out[key] = {
                "statistic": r.statistic,
                "bound": r.bound,
                "passed": r.passed,
                "p_value": r.p_value,
                "generator": GENERATORS[key][0],
                "label": GENERATORS[key][1],
            }
        return out

    def tables(self) -> dict[str, Table]:
        seed = {"lcg": "fails (far from the line)", "lcg_faithful": None, "lfg": "passes (close)"}
        rows = tuple(
            (
                GENERATORS[k][1],
                r.statistic,
                r.bound,
                r.p_value,
                "pass" if r.passed else "FAIL",
                seed[k],
            )
            for k, r in self.results.items()
        )
        return {
            "e4_bartlett": Table(
                "e4_bartlett",
                f"E4 (Fig. 6.8): Bartlett test at α = 0.05, N = {self.n_samples}",
                (
                    "generator",
                    "statistic D",
                    "bound 1.36/√m",
                    "p-value",
                    "verdict",
                    "thesis (Fig. 6.8)",
                ),
                rows,
                "The thesis gives no numbers, only the two curves. A faithful C rand() passes; "
                "only its low-bits misuse reproduces the thesis's failing curve.",
            )
        }

    def figures(self):
        fig, axes = new_figure(1, 3, figsize=(13.0, 4.2), sharey=True)
        for ax, (key, r) in zip(axes, self.results.items(), strict=True):
            r.plot(ax=ax, label="cumulative periodogram")
            ax.set_title(GENERATORS[key][1], fontsize="medium")
        for ax in axes[1:]:
            ax.set_ylabel("")
        fig.suptitle(f"E4 (Fig. 6.8): Bartlett cumulative-periodogram test, N = {self.n_samples}")
        fig2, axes2 = new_figure(3, 1, figsize=(9.0, 5.6), sharex=True)
        for ax, (key, x) in zip(axes2, self.signals.items(), strict=True):
            ax.step(np.arange(x.size), x, where="post", lw=0.9, label=GENERATORS[key][1])
            ax.set_ylabel("torque [Nm]")
            ax.legend(loc="upper right", fontsize="small")
            ax.grid(True, alpha=0.3)
        axes2[-1].set_xlabel("sample k (T = 1 ms)")
        fig2.suptitle("E4: the first 200 excitation samples (the low-bits LCG repeats every 16)")
        return {"fig_6_8_bartlett": fig, "e4_excitation_samples": fig2}

    def summary(self) -> str:
        r = self.results
        lfg, lcg, fai = r["lfg"], r["lcg"], r["lcg_faithful"]
        return " ".join(
            [
                f"On {self.n_samples} samples the Lagged Fibonacci excitation passes Bartlett's",
                f"test (D = {lfg.statistic:.4f} ≤ {lfg.bound:.4f}, p = {lfg.p_value:.2f}) and the",
                f"low bits of the C LCG fail it by far (D = {lcg.statistic:.3f}, p =",
                f"{lcg.p_value:.1g}): the period-16 saw-tooth puts all its power at 16",
                "frequencies, as the thesis's Figure 6.8 shows. Honestly, a faithful C rand()",
                f"(the high bits of the same LCG) passes as well (D = {fai.statistic:.4f}, p =",
                f"{fai.p_value:.2f}): the thesis's failure is the way rand() was used, not rand()",
                "itself.",
            ]
        )

    def checks(self) -> dict[str, bool]:
        r = self.results
        return {
            "LFG passes Bartlett": r["lfg"].passed,
            "low-bits LCG fails Bartlett (as Fig. 6.8)": not r["lcg"].passed,
        }


def run_e4(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E4Result:
    """Test each generator's excitation (9500 samples; quick mode is identical, it is cheap).

    Parameters
    ----------
    quick : bool
        Accepted for uniformity; changes nothing.
    rng : int or numpy.random.Generator, optional
        Draws the generators' seed; None: seed 1.
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    E4Result

    See Also
    --------
    tendonarm.bartlett_test : The whiteness test.
    tendonarm.ident.LaggedFibonacciGenerator : The excitation.
    tendonarm.ident.CRandLCG : C's ``rand()``.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 6.2.3-6.2.4, Figure 6.8.
    .. [2] D. E. Knuth, *The Art of Computer Programming, Vol. 2: Seminumerical Algorithms*, 3rd
       ed. Addison-Wesley, 1997, section 3.2.2.
    .. [3] M. S. Bartlett, *An Introduction to Stochastic Processes*. Cambridge University
       Press, 1955.
    """
    n = 9500
    std = 0.05
    seed = int(np.random.default_rng(rng).integers(1, 2**31)) if rng is not None else 1
    results, signals = {}, {}
    for k, (key, (gen, _)) in enumerate(GENERATORS.items()):
        x = white_noise(n, "uniform", gen, std=std, rng=seed)
        results[key] = bartlett_test(x)
        signals[key] = x[:200]
        report_progress(progress, (k + 1) / len(GENERATORS))
    return E4Result(n_samples=n, results=results, signals=signals, std=std)
