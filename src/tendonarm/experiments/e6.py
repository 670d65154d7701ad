"""E6 (Appendix B's interaction experiment, chapter 3.5): the 2x6 arm presses an object.

The arm starts at the thesis's ``sp.preq`` = (-90, 10) deg, approaches the
object in position control from 0.5 s, detects the contact (``sp.Fthr`` =
1 N) and presses with ``F_ref`` = 2 N until 8 s (:mod:`tendonarm.control.force`).
The object is the thesis's ``mp.object``: a Kelvin-Voigt contact on a body of
``mp.Me`` = 1e6 kg with ``mp.De`` = 1e6 N s/m to ground, its surface the
plane x = 0.2 m through ``mp.xye0``. Its Ke and De are E5's joint-level
values seen at the end of link 1 (the force sensor's lever 0.2455 m of
chapters 5-6: ``Ke = Ke_joint / L^2``): the truth 3.4490/L^2 = 57.23 N/m,
3.6120/L^2 = 59.93 N s/m, the off-line estimate 3.7819/L^2 = 62.75 N/m,
3.8482/L^2 = 63.85 N s/m (9.7 % and 6.5 % off, as in E5). The thesis's
``sp.Fref`` = 0.3 N is below its own ``sp.Fthr`` = 1 N, which would never
detect the contact, so the reference is 2 N.

Four controllers share the scenario:

- old: ``Ke_hat`` = 1000 N/m, ``De_hat`` = 10 N s/m (Table 5.3's "old" values);
- conventional: the off-line estimate, kept;
- proposed: the on-line RLS in task space from the off-line estimate;
- proposed_integral: the same with the force integral (``FKi`` = 5 1/s).

Each runs with the disturbance observer (``sp.Cswi`` = 1) and without (0).
The proposed controller also runs with the force from the workspace
reaction-force observer instead of the sensor (``sp.fsensor``) and with a
5 % model mismatch (``sp.wm``, ``controller.model_error = 0.05``).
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
    seed_int,
)
from tendonarm.model.params import SystemParams
from tendonarm.presets import make
from tendonarm.sim import simulate

__all__ = ["CONTROLLERS", "E6Result", "e6_params", "run_e6"]

LEVER = 0.2455  # [m] the force sensor's lever of chapters 5-6 (the thesis's cp.La(1))
KE_TRUE, DE_TRUE = 3.4490 / LEVER**2, 3.6120 / LEVER**2  # E5's truth in task space
KE_OFF, DE_OFF = 3.7819 / LEVER**2, 3.8482 / LEVER**2  # E5's off-line estimate
KE_OLD, DE_OLD = 1000.0, 10.0  # Table 5.3 "old"
F_REF = 2.0  # [N]
F_THR = 1.0  # [N] sp.Fthr
FKI = 5.0  # [1/s]
T_START, T_END = 0.5, 8.0
WINDOW = 3.0  # [s] the steady force error: mean over the last 3 s of pressing
P0 = 1e4  # [(N/m)^2] the RLS's prior covariance: Ke is in N/m here, tens of them
MODEL_ERROR = 0.05  # sp.wm's 5 %
CONTROLLERS = {
    "old": ("fixed", KE_OLD, DE_OLD, 0.0),
    "conventional": ("fixed", KE_OFF, DE_OFF, 0.0),
    "proposed": ("online", KE_OFF, DE_OFF, 0.0),
    "proposed_integral": ("online", KE_OFF, DE_OFF, FKI),
}
LABELS = {
    "old": "old (Ke_hat = 1000 N/m)",
    "conventional": "conventional (off-line values)",
    "proposed": "proposed (on-line RLS)",
    "proposed_integral": "proposed + force integral",
}


def e6_params(controller: str, *, dob: bool = True, **changes: Any) -> SystemParams:
    """The E6 scenario under ``controller`` (a key of CONTROLLERS), DOB on or off."""
    mode, Ke_hat, De_hat, Ki = CONTROLLERS[controller]
    kw: dict[str, Any] = {
        "environment.kind": "object",
        "environment.Ke": KE_TRUE,
        "environment.De": DE_TRUE,
        "environment.object_mass": 1e6,
        "environment.object_damping": 1e6,
        "reference.kind": "hold",
        "reference.amplitude": (),
        "force.reference": F_REF,
        "force.threshold": F_THR,
        "force.start": T_START,
        "force.integral_gain": Ki,
        "controller.env_compensation": mode,
        "controller.Ke_hat": Ke_hat,
        "controller.De_hat": De_hat,
        "controller.estimator_P0": P0,
        "controller.estimator_start": T_START,
        "controller.dob": dob,
        "duration": T_END,
    }
    kw.update(changes)
    return make("arm2x6", **kw)


@dataclass(frozen=True)
class E6Run:
    """What E6 keeps of one run (time-major arrays, shape (n_steps,))."""

    force_error_percent: float
    tension_rms_error: float
    peak_force: float
    observer_rms_percent: float
    contact_time: float | None
    Ke_hat_final: float
    De_hat_final: float
    n_infeasible: int
    max_tension: float
    min_tension: float
    max_motor_torque: float
    F_n: np.ndarray = field(repr=False)
    F_n_hat: np.ndarray = field(repr=False)
    F_ref: np.ndarray = field(repr=False)
    Ke_hat: np.ndarray = field(repr=False)
    xy: np.ndarray = field(repr=False)


def summarise_run(res) -> E6Run:
    """The E6 figures of merit of one :class:`~tendonarm.sim.result.SimulationResult`."""
    p = res.params
    t = res.time
    F = res["F_n"].ravel()
    F_hat = res["F_n_hat"].ravel()
    contact = res["contact"].ravel() > 0.5
    w = t >= T_END - WINDOW
    err = 100.0 * abs(float(F[w].mean()) - F_REF) / F_REF
    obs = (
        100.0 * float(np.sqrt(np.mean((F_hat[contact] - F[contact]) ** 2))) / F_REF
        if contact.any()
        else float("nan")
    )
    f = res["f"]
    f_ref = res["f_ref"]
    press = t >= T_START
    L1, L2 = p.arm.length
    q1, q2 = res["q_1"].ravel(), res["q_2"].ravel()
    xy = np.column_stack(
        (L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L1 * np.sin(q1) + L2 * np.sin(q1 + q2))
    )
    return E6Run(
        force_error_percent=err,
        tension_rms_error=float(np.sqrt(np.mean((f[press] - f_ref[press]) ** 2))),
        peak_force=float(F.max()),
        observer_rms_percent=obs,
        contact_time=float(t[contact][0]) if contact.any() else None,
        Ke_hat_final=float(res["Ke_hat"][-1]),
        De_hat_final=float(res["De_hat"][-1]),
        n_infeasible=int(res.meta["n_infeasible"]),
        max_tension=float(f.max()),
        min_tension=float(f.min()),
        max_motor_torque=float(np.abs(res["tau_m"]).max()),
        F_n=F,
        F_n_hat=F_hat,
        F_ref=res["F_ref"].ravel(),
        Ke_hat=res["Ke_hat"].ravel(),
        xy=xy,
    )


@dataclass(frozen=True, eq=False)
class E6Result(ExperimentResult):
    """The runs of E6.

    Attributes
    ----------
    runs : dict of str to E6Run
        ``controller`` with the DOB (``sp.Cswi`` = 1).
    runs_no_dob : dict of str to E6Run
        The same without it (``sp.Cswi`` = 0).
    observer : E6Run
        proposed, the force loop and the RLS on the observer's F_n_hat.
    mismatch : E6Run
        proposed with 5 % model error.
    t : ndarray
        Time [s].
    f_limits : tuple of float
        The tension limits [f_min, f_max] [N].
    tau_limit : float
        The motor torque limit [Nm].
    surface_x : float
        Where the object's surface is along x [m] (for the end-point figure).
    """

    runs: dict[str, E6Run]
    runs_no_dob: dict[str, E6Run]
    observer: E6Run
    mismatch: E6Run
    t: np.ndarray = field(repr=False)
    f_limits: tuple[float, float] = (0.0, 0.0)
    tau_limit: float = 0.0
    surface_x: float = 0.2

    id = "E6"
    title = "Interaction control: pressing an object with a commanded force"
    thesis_ref = "Appendix B (sp.Fref, sp.Fthr, cp.FKi, mp.object), chapter 3.5"

    def _error(self, key: str) -> float:
        return self.runs[key].force_error_percent

    def to_dict(self) -> dict[str, Any]:
        pr = self.runs["proposed"]
        return {
            "force_error_percent": {k: self._error(k) for k in CONTROLLERS},
            "force_error_percent_without_dob": {
                k: v.force_error_percent for k, v in self.runs_no_dob.items()
            },
            "observer_rms_error_percent": pr.observer_rms_percent,
            "force_error_percent_observer_feedback": self.observer.force_error_percent,
            "Ke_hat_final": pr.Ke_hat_final,
            "De_hat_final": pr.De_hat_final,
            "Ke_true": KE_TRUE,
            "De_true": DE_TRUE,
            "Ke_relative_error_final": abs(pr.Ke_hat_final / KE_TRUE - 1.0),
            "peak_force_at_impact_N": {k: v.peak_force for k, v in self.runs.items()},
            "contact_detected_at_s": {k: v.contact_time for k, v in self.runs.items()},
            "model_mismatch": {
                "model_error": MODEL_ERROR,
                "force_error_percent": {
                    "matched": pr.force_error_percent,
                    "mismatched": self.mismatch.force_error_percent,
                },
                "tension_rms_error_N": {
                    "matched": pr.tension_rms_error,
                    "mismatched": self.mismatch.tension_rms_error,
                },
                "observer_rms_error_percent": {
                    "matched": pr.observer_rms_percent,
                    "mismatched": self.mismatch.observer_rms_percent,
                },
            },
            "n_infeasible": {k: v.n_infeasible for k, v in self.runs.items()},
            "F_ref_N": F_REF,
            "F_thr_N": F_THR,
            "FKi_per_s": FKI,
            "window_s": [T_END - WINDOW, T_END],
        }

    def tables(self) -> dict[str, Table]:
        rows = []
        for k in CONTROLLERS:
            r, r0 = self.runs[k], self.runs_no_dob[k]
            rows.append(
                (
                    LABELS[k],
                    r.Ke_hat_final,
                    r.force_error_percent,
                    r0.force_error_percent,
                    r.peak_force,
                    r.observer_rms_percent,
                    r.n_infeasible,
                )
            )
        force = Table(
            "e6_force",
            f"E6: steady force error over {T_END - WINDOW:g}-{T_END:g} s, F_ref = {F_REF} N",
            (
                "controller",
                "Ke_hat at 8 s [N/m]",
                "error, DOB on [%]",
                "error, DOB off [%]",
                "peak F_n [N]",
                "observer RMS [%]",
                "clipped tensions",
            ),
            tuple(rows),
            f"The object's Ke = {KE_TRUE:.2f} N/m, De = {DE_TRUE:.2f} N s/m. The thesis gives "
            "these runs as figures only (figxy, figs, figF), no numbers.",
        )
        cases = (("matched", self.runs["proposed"]), ("mismatched", self.mismatch))
        mis = Table(
            "e6_mismatch",
            f"E6: the proposed controller with its model off by {MODEL_ERROR:.0%} (sp.wm)",
            ("model", "force error [%]", "tension RMS error [N]", "observer RMS [%]"),
            tuple(
                (name, r.force_error_percent, r.tension_rms_error, r.observer_rms_percent)
                for name, r in cases
            ),
            "Tension error: RMS of f - f^d over every tendon from 0.5 s.",
        )
        return {"e6_force": force, "e6_mismatch": mis}

    def figures(self):
        t = self.t
        out = {}
        fig, axes = new_figure(1, 2, figsize=(10.0, 4.4))
        for ax, runs, name in (
            (axes[0], self.runs, "DOB on"),
            (axes[1], self.runs_no_dob, "DOB off"),
        ):
            for k, r in runs.items():
                ax.plot(r.xy[:, 0], r.xy[:, 1], lw=1.2, label=LABELS[k])
            ax.axvline(self.surface_x, color="k", lw=1.5, label="object surface")
            ax.set_xlabel("end point x [m]")
            ax.set_ylabel("end point y [m]")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, alpha=0.3)
            ax.set_title(f"E6 (figxy): end-point path, {name}", fontsize="medium")
        axes[0].legend(loc="lower right", fontsize="small")
        out["fig_e6_xy"] = fig

        fig, ax = new_figure(figsize=(9.0, 3.8))
        for k in ("proposed", "proposed_integral"):
            ax.plot(t, self.runs[k].Ke_hat, lw=1.2, label=f"K̂_e, {LABELS[k]}")
        ax.axhline(KE_TRUE, color="k", ls="--", lw=1.0, label=f"object K_e = {KE_TRUE:.2f}")
        ax.axhline(KE_OFF, color="C3", ls=":", lw=1.2, label=f"off-line {KE_OFF:.2f}")
        ax.fill_between(t, 0.95 * KE_TRUE, 1.05 * KE_TRUE, color="k", alpha=0.08, lw=0)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("object stiffness [N/m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        ax.set_title("E6 (figs): on-line stiffness estimate (band ±5 %)", fontsize="medium")
        out["fig_e6_stiffness"] = fig

        fig, axes = new_figure(2, 1, figsize=(9.0, 6.0), sharex=True, sharey=True)
        for ax, runs, name in (
            (axes[0], self.runs, "DOB on"),
            (axes[1], self.runs_no_dob, "DOB off"),
        ):
            ax.plot(t, runs["proposed"].F_ref, "k--", lw=1.0, label="F_ref (pre-filtered)")
            for k, r in runs.items():
                ax.plot(t, r.F_n, lw=1.0, label=LABELS[k])
            ax.plot(
                t, runs["proposed"].F_n_hat, lw=0.8, color="C7", alpha=0.8,
                label="observer F̂_n (proposed)",
            )  # fmt: skip
            ax.set_ylabel("contact force F_n [N]")
            ax.grid(True, alpha=0.3)
            ax.set_title(f"E6 (figF): contact force, {name}", fontsize="medium")
            ax.set_ylim(-0.3, 1.6 * F_REF)
        axes[0].legend(loc="lower right", fontsize="small", ncols=2)
        axes[1].set_xlabel("time [s]")
        out["fig_e6_force"] = fig
        return out

    def summary(self) -> str:
        e = {k: self._error(k) for k in CONTROLLERS}
        pr = self.runs["proposed"]
        return " ".join(
            [
                f"Pressing an object of Ke = {KE_TRUE:.2f} N/m with F_ref = {F_REF} N, the",
                f"steady force error is {e['old']:.1f} % with the old Ke_hat = 1000 N/m,",
                f"{e['conventional']:.2f} % with the off-line estimate, {e['proposed']:.2f} %",
                f"with the on-line RLS (Ke_hat = {pr.Ke_hat_final:.2f} N/m at 8 s) and",
                f"{e['proposed_integral']:.2f} % with the force integral added. The contact is",
                f"detected at {pr.contact_time} s with a peak of {pr.peak_force:.2f} N at the",
                "impact; the reaction-force observer follows F_n within",
                f"{pr.observer_rms_percent:.1f} % RMS of F_ref while in contact. With a",
                f"{MODEL_ERROR:.0%} model mismatch the proposed error is",
                f"{self.mismatch.force_error_percent:.2f} % and the tension RMS error",
                f"{self.mismatch.tension_rms_error:.3f} N",
                f"(matched: {pr.tension_rms_error:.3f} N).",
            ]
        )

    def checks(self) -> dict[str, bool]:
        e = {k: self._error(k) for k in CONTROLLERS}
        pr = self.runs["proposed"]
        lo, hi = self.f_limits
        all_runs = [*self.runs.values(), *self.runs_no_dob.values(), self.observer, self.mismatch]
        return {
            "proposed within 5 % of F_ref": e["proposed"] < 5.0,
            "proposed_integral within 2 % of F_ref": e["proposed_integral"] < 2.0,
            "old worse than conventional worse than proposed": e["old"]
            > e["conventional"]
            > e["proposed"],
            "observer within 10 % RMS of F_ref in contact": pr.observer_rms_percent < 10.0,
            "on-line Ke within 5 % of the object's at 8 s": abs(pr.Ke_hat_final / KE_TRUE - 1)
            < 0.05,
            "tensions within [f_min, f_max] and |tau_m| within the limit": all(
                r.min_tension >= lo - 1e-9
                and r.max_tension <= hi * 1.02
                and r.max_motor_torque <= self.tau_limit + 1e-12
                for r in all_runs
            ),
        }


def run_e6(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E6Result:
    """Run the four controllers with and without the DOB, the observer and the mismatch (8 s each).

    Parameters
    ----------
    quick : bool
        Accepted for the common interface; E6 is short and always runs in full.
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise and of the model mismatch's draws.
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    E6Result

    See Also
    --------
    tendonarm.simulate : The runs.
    tendonarm.Controller : The controller, stepped from Python.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 3.5 (force control) and appendix B (the 2x6 arm pressing
       an object).
    .. [2] K. Ohnishi, M. Shibata and T. Murakami, "Motion control for advanced mechatronics,"
       *IEEE/ASME Transactions on Mechatronics*, vol. 1, no. 1, pp. 56-67, 1996 (the disturbance
       observer).
    .. [3] N. Hogan, "Impedance control: an approach to manipulation: Part I - Theory," *ASME
       Journal of Dynamic Systems, Measurement, and Control*, vol. 107, no. 1, pp. 1-7, 1985.
    """
    seed = seed_int(rng)
    n_total = 2 * len(CONTROLLERS) + 2
    done = 0

    def run(key: str, **kw) -> tuple[E6Run, Any]:
        nonlocal done
        res = simulate(e6_params(key, **kw).replace(seed=seed), rng=seed)
        done += 1
        report_progress(progress, done / n_total)
        return summarise_run(res), res

    runs, runs_no_dob = {}, {}
    t = None
    params = None
    for key in CONTROLLERS:
        runs[key], res = run(key)
        t, params = res.time, res.params
    for key in CONTROLLERS:
        runs_no_dob[key], _ = run(key, dob=False)
    observer, _ = run("proposed", **{"controller.force_estimate": "observer"})
    mismatch, _ = run("proposed", **{"controller.model_error": MODEL_ERROR})
    return E6Result(
        runs=runs,
        runs_no_dob=runs_no_dob,
        observer=observer,
        mismatch=mismatch,
        t=t,
        f_limits=(params.f_min, params.f_max),
        tau_limit=float(params.motor.torque_limit),
        surface_x=float(params.environment.wall_point[0]),
    )
