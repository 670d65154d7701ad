"""E1 (thesis 5.3-5.4, Figure 5.4, Table 5.2): off-line identification of the environment.

The one-joint arm (``arm1x2``) presses the obstacle at q_c = 0.2 rad whose
true parameters are the thesis's identified ones, Ke = 3.7819 Nm/rad and
De = 3.8482 Nm s/rad. To make the log informative the reference swings the
press (q^d = 0.45 + 0.15 sin(pi t) rad from 1 s, always into the obstacle,
the arm starting at rest on it)
and a Lagged-Fibonacci white torque excitation (0.05 Nm) is added to the joint
command. From the logged encoder angle and force-sensor torque (t >= 1.5 s,
angle measured from the contact as in the thesis) Ke and De are fitted by
output error (the thesis's MATLAB ``ident``), least squares on
state-variable-filtered signals, and RLS over the log (on the SVF regression,
and on the thesis's discrete inverted model with its erratum corrected).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.analysis.metrics import relative_error
from tendonarm.experiments._common import (
    N_REPEATS,
    ExperimentResult,
    Progress,
    Table,
    new_figure,
    report_progress,
    seed_int,
    spread,
)
from tendonarm.ident.offline import fit_least_squares, fit_output_error, fit_recursive
from tendonarm.ident.result import IdentificationResult
from tendonarm.model.params import SystemParams
from tendonarm.presets import make
from tendonarm.sim import simulate

__all__ = ["SEED_TABLE_5_2", "E1Result", "e1_params", "run_e1"]

KE_TRUE, DE_TRUE = 3.7819, 3.8482
#: Table 5.2 of the thesis: method -> (Ke [Nm/rad], De [Nm s/rad])
SEED_TABLE_5_2 = {"MATLAB toolbox": (3.7819, 3.8482), "RLS algorithm": (3.821, 3.658)}
FIT_FROM = 1.5  # [s] start of the fitted window (after the arm has settled on the obstacle)
METHOD_LABELS = {
    "oe": "output error (MATLAB ident)",
    "ls": "least squares, SVF",
    "rls": "RLS over the log, SVF",
    "rls_discrete": "RLS, thesis's discrete model",
}


def e1_params(*, duration: float = 10.0, excitation_std: float = 0.05) -> SystemParams:
    """The E1 scenario: ``arm1x2`` swinging its press on the obstacle, LFG excitation."""
    return make(
        "arm1x2",
        **{
            "environment.Ke": KE_TRUE,
            "environment.De": DE_TRUE,
            "arm.q0": (0.2,),  # resting on the obstacle (q_c = 0.2 rad): no impact at the start
            "reference.kind": "sine",
            "reference.offset": (0.25,),
            "reference.amplitude": (0.15,),
            "reference.period": 2.0,
            "reference.start": 1.0,
            "reference.excitation_std": excitation_std,
            "reference.excitation_generator": "lfg",
            "reference.excitation_start": 1.0,
            "reference.excitation_stop": 0.0,
            "duration": duration,
        },
    )


@dataclass(frozen=True, eq=False)
class E1Result(ExperimentResult):
    """Off-line identification results.

    Attributes
    ----------
    truth : tuple of float
        (Ke, De) of the simulated environment.
    fits : dict of str to IdentificationResult
        ``oe``, ``ls``, ``rls`` (SVF regression) and ``rls_discrete``.
    t, q, q_ref, tau : ndarray
        The log: time [s], encoder angle and reference [rad], measured torque [Nm].
    q_c : float
        Contact angle [rad].
    n_infeasible : int
        Clipped tension commands in the run.
    excitation_std : float
        Standard deviation of the white torque excitation [Nm].
    repeats : dict of str to tuple of (float, float)
        Method -> (Ke, De) for each seed of noise and excitation; empty in quick mode.
    """

    truth: tuple[float, float]
    fits: dict[str, IdentificationResult] = field(repr=False)
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    q_ref: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    q_c: float = 0.2
    n_infeasible: int = 0
    excitation_std: float = 0.05
    repeats: dict[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)

    id = "E1"
    title = "Off-line identification of the environment"
    thesis_ref = "sections 5.3-5.4, Figure 5.4, Table 5.2"

    def errors(self) -> dict[str, tuple[float, float]]:
        """Relative errors of each method's estimate against the truth.

        Returns
        -------
        dict of str to (float, float)
            Method -> relative errors of (Ke, De) [-].
        """
        return {
            k: (relative_error(f.Ke, self.truth[0]), relative_error(f.De, self.truth[1]))
            for k, f in self.fits.items()
        }

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"truth": {"Ke": self.truth[0], "De": self.truth[1]}}
        for k, f in self.fits.items():
            out[k] = {
                "Ke": f.Ke,
                "De": f.De,
                "Ke_std": f.Ke_std,
                "De_std": f.De_std,
                "fit_percent": f.fit_percent,
                "method": f.method,
                "relative_error_Ke": relative_error(f.Ke, self.truth[0]),
                "relative_error_De": relative_error(f.De, self.truth[1]),
            }
        out["thesis"] = {k: {"Ke": v[0], "De": v[1]} for k, v in SEED_TABLE_5_2.items()}
        out["n_samples"] = int(self.fits["ls"].n_samples)
        out["n_infeasible"] = self.n_infeasible
        out["excitation_std"] = self.excitation_std
        if self.repeats:
            rep = {"n_seeds": len(next(iter(self.repeats.values())))}
            for k, pairs in self.repeats.items():
                rep[k] = {
                    "Ke": spread(p[0] for p in pairs),
                    "De": spread(p[1] for p in pairs),
                    "max_relative_error": self._worst(pairs),
                }
            out["repeats"] = rep
        return out

    def _worst(self, pairs) -> float:
        return max(
            max(relative_error(ke, self.truth[0]), relative_error(de, self.truth[1]))
            for ke, de in pairs
        )

    def tables(self) -> dict[str, Table]:
        seed_m, seed_r = SEED_TABLE_5_2["MATLAB toolbox"], SEED_TABLE_5_2["RLS algorithm"]
        methods = (METHOD_LABELS[k] for k in self.fits)
        cols = ("", "truth", *methods, "thesis: MATLAB", "thesis: RLS")
        rows = (
            (
                "K_e [Nm/rad]",
                self.truth[0],
                *(f.Ke for f in self.fits.values()),
                seed_m[0],
                seed_r[0],
            ),
            (
                "D_e [Nm s/rad]",
                self.truth[1],
                *(f.De for f in self.fits.values()),
                seed_m[1],
                seed_r[1],
            ),
            ("σ(K_e)", None, *(f.Ke_std for f in self.fits.values()), None, None),
            ("σ(D_e)", None, *(f.De_std for f in self.fits.values()), None, None),
            ("fit of τ_ext [%]", None, *(f.fit_percent for f in self.fits.values()), None, None),
        )
        err = self.errors()
        rows += (
            (
                "error K_e / D_e [%]",
                None,
                *(f"{100 * e[0]:.2f} / {100 * e[1]:.2f}" for e in err.values()),
                None,
                None,
            ),
        )
        return {
            "table_5_2": Table(
                "table_5_2",
                "Table 5.2: identified environment parameters, ours beside the thesis's",
                cols,
                rows,
                "Our truth is the thesis's MATLAB result, used as the simulated environment. "
                "The thesis's Table 5.2 writes D_e in kg m²/s, the same unit as Nm s/rad.",
            )
        }

    def figures(self):
        out = {}
        fig, axes = new_figure(2, 1, figsize=(9.0, 5.6), sharex=True)
        axes[0].plot(self.t, self.q_ref, "k--", lw=1.0, label="reference q^d")
        axes[0].plot(self.t, self.q, lw=1.0, label="joint angle θ_j (encoder)")
        axes[0].axhline(
            self.q_c, color="C3", lw=1.0, ls=":", label=f"obstacle q_c = {self.q_c} rad"
        )
        axes[0].set_ylabel("joint angle [rad]")
        axes[0].legend(loc="upper right", fontsize="small", ncols=3)
        axes[1].plot(
            self.t, self.tau, lw=0.6, color="C1", label="external torque τ_ext (force sensor)"
        )
        axes[1].set_ylabel("external torque [Nm]")
        axes[1].set_xlabel("time [s]")
        axes[1].legend(loc="upper right", fontsize="small")
        for a in axes:
            a.grid(True, alpha=0.3)
            a.axvspan(self.t[0], FIT_FROM, color="0.85", alpha=0.5, lw=0)
        axes[0].set_title(
            f"E1 (Fig. 5.4): the arm presses the obstacle (grey: not fitted; white "
            f"excitation {self.excitation_std} Nm)"
        )
        out["fig_5_4_log"] = fig

        fig, axes = new_figure(2, 1, figsize=(9.0, 5.2), sharex=True)
        oe = self.fits["oe"]
        m = (oe.t >= oe.t[0]) & (oe.t < oe.t[0] + 2.0)
        axes[0].plot(oe.t[m], oe.y[m], lw=0.8, label="measured τ_ext")
        axes[0].plot(
            oe.t[m], oe.yhat[m], lw=1.2, label=f"output-error model (fit {oe.fit_percent:.1f} %)"
        )
        axes[0].set_ylabel("external torque [Nm]")
        axes[0].legend(loc="upper right", fontsize="small")
        axes[1].plot(oe.t[m], oe.residual[m], lw=0.6, color="C2", label="residual")
        axes[1].set_ylabel("residual [Nm]")
        axes[1].set_xlabel("time [s]")
        axes[1].legend(loc="upper right", fontsize="small")
        for a in axes:
            a.grid(True, alpha=0.3)
        axes[0].set_title("E1: measured vs identified external torque (first 2 s of the window)")
        out["e1_fit"] = fig

        fig, axes = new_figure(2, 1, figsize=(9.0, 5.2), sharex=True)
        for key, style in (("rls", "-"), ("rls_discrete", "--")):
            tr = self.fits[key].track
            if tr is None:
                continue
            axes[0].plot(tr.time, tr.Ke, style, lw=1.2, label=METHOD_LABELS[key])
            axes[1].plot(tr.time, tr.De, style, lw=1.2, label=METHOD_LABELS[key])
        axes[0].axhline(self.truth[0], color="k", ls=":", label="truth")
        axes[1].axhline(self.truth[1], color="k", ls=":", label="truth")
        axes[0].set_ylim(0.8 * self.truth[0], 1.2 * self.truth[0])
        axes[1].set_ylim(0.8 * self.truth[1], 1.2 * self.truth[1])
        axes[0].set_ylabel("K_e [Nm/rad]")
        axes[1].set_ylabel("D_e [Nm s/rad]")
        axes[1].set_xlabel("time [s]")
        for a in axes:
            a.grid(True, alpha=0.3)
            a.legend(loc="upper right", fontsize="small")
        axes[0].set_title("E1: RLS run over the saved log (no forgetting)")
        out["e1_rls_tracks"] = fig
        return out

    def summary(self) -> str:
        f = self.fits
        err = self.errors()
        worst = max(max(e) for e in err.values())
        oe, ls, rls, rd = f["oe"], f["ls"], f["rls"], f["rls_discrete"]
        text = " ".join(
            [
                f"From {ls.n_samples} samples of angle and torque, output error gives",
                f"Ke = {oe.Ke:.4f} Nm/rad, De = {oe.De:.4f} Nm s/rad, least squares",
                f"{ls.Ke:.4f}/{ls.De:.4f} and RLS {rls.Ke:.4f}/{rls.De:.4f}, against the truth",
                f"{self.truth[0]}/{self.truth[1]}: every method is within {100 * worst:.2f} %.",
                "The thesis's MATLAB and RLS results (3.7819/3.8482 and 3.821/3.658) differ by",
                "5 % in De; in simulation, with a white excitation and a continuous-time",
                "regression, the methods agree to a fraction of a percent. The thesis's",
                f"discrete RLS form (erratum fixed) gives {rd.Ke:.4f}/{rd.De:.4f} with the",
                f"largest standard deviations (σ(Ke) = {rd.Ke_std:.2g} against",
                f"{ls.Ke_std:.2g} Nm/rad): its Ke follows from a0 = exp(−Ke T/De) ≈ 0.999,",
                "which is badly conditioned at T = 1 ms.",
            ]
        )
        return text + self._repeat_sentence()

    def _repeat_sentence(self) -> str:
        if not self.repeats:
            return ""
        n = len(next(iter(self.repeats.values())))
        worst = {k: 100 * self._worst(p) for k, p in self.repeats.items()}
        parts = ", ".join(f"{k} {v:.2f} %" for k, v in worst.items())
        return (
            f" Repeated with {n} seeds of the sensor noise and the excitation, the largest "
            f"errors are: {parts}."
        )

    def checks(self) -> dict[str, bool]:
        err = self.errors()
        out = {
            f"{METHOD_LABELS[k]} within 5 % of the truth": max(e) < 0.05 for k, e in err.items()
        }
        if self.repeats:
            n = len(next(iter(self.repeats.values())))
            out[f"every method within 5 % for each of {n} noise and excitation seeds"] = all(
                self._worst(p) < 0.05 for p in self.repeats.values()
            )
        return out


def _identify(p: SystemParams, seed: int):
    """Simulate ``p`` with noise and excitation seeded by ``seed``; fit every method."""
    p = p.replace(seed=seed)
    res = simulate(p, rng=seed)
    q_c = p.environment.q_c
    w = res.window(FIT_FROM)
    t = w.time
    q = w["q_meas"].ravel() - q_c  # the thesis's angle is measured from the contact
    tau = w["tau_ext_meas"].ravel()
    steps = (
        ("oe", lambda: fit_output_error(t, q, tau)),
        ("ls", lambda: fit_least_squares(t, q, tau)),
        ("rls", lambda: fit_recursive(t, q, tau, method="svf-rls")),
        ("rls_discrete", lambda: fit_recursive(t, q, tau, method="rls")),
    )
    return res, {key: fit() for key, fit in steps}


def run_e1(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E1Result:
    """Simulate the press and identify Ke, De by every method.

    Parameters
    ----------
    quick : bool
        A 6 s log instead of 10 s, and no repetition over further seeds.
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise and of the excitation.
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    E1Result

    See Also
    --------
    tendonarm.fit_output_error : The thesis's method.
    tendonarm.fit_least_squares : Least squares on filtered signals.
    tendonarm.fit_recursive : Recursive least squares.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 5.3-5.4, Figure 5.4, Table 5.2.
    .. [2] L. Ljung, *System Identification: Theory for the User*, 2nd ed. Prentice Hall, 1999.
    """
    p = e1_params(duration=6.0 if quick else 10.0)
    seed = seed_int(rng)
    n_rep = 0 if quick else N_REPEATS
    res, fits = _identify(p, seed)
    report_progress(progress, 1.0 / (1 + n_rep))
    repeats: dict[str, list[tuple[float, float]]] = {k: [(f.Ke, f.De)] for k, f in fits.items()}
    for r in range(n_rep):
        _, more = _identify(p, seed + 1 + r)
        for k, f in more.items():
            repeats[k].append((f.Ke, f.De))
        report_progress(progress, (2 + r) / (1 + n_rep))
    return E1Result(
        truth=(KE_TRUE, DE_TRUE),
        fits=fits,
        t=res.time,
        q=res["q_meas"].ravel(),
        q_ref=res["q_ref"].ravel(),
        tau=res["tau_ext_meas"].ravel(),
        q_c=p.environment.q_c,
        n_infeasible=int(res.meta["n_infeasible"]),
        excitation_std=p.reference.excitation_std,
        repeats={k: tuple(v) for k, v in repeats.items()} if n_rep else {},
    )
