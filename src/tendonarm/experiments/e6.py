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

Six controllers share the scenario:

- old: ``Ke_hat`` = 1000 N/m, ``De_hat`` = 10 N s/m (Table 5.3's "old" values);
- conventional: the off-line estimate, kept;
- proposed: the on-line RLS in task space from the off-line estimate;
- proposed_integral: the same with the force integral (``FKi`` = 5 1/s);
- old_integral, conventional_integral: old and conventional with the integral,
  which is there to remove what a wrong ``Ke_hat`` leaves.

Each runs with the disturbance observer (``sp.Cswi`` = 1) and without (0),
noise-free, and with the DOB under the thesis's ``sp.noise = 1``
(:data:`~tendonarm.model.sensors.THESIS_NOISE`: joint- and motor-encoder
noise and the force sensor's, seeded). The proposed controller also runs
with the force from the workspace reaction-force observer instead of the
sensor (``sp.fsensor``), with the guarded approach
(``force.approach = "guarded"``, the impact limited) beside the thesis's direct
one, on a plant off its nominal values by ``sp.wm`` (``plant_error`` = 0.05,
five seeds, the controller nominal) and, for comparison, with the
controller's model off instead (``controller.model_error`` = 0.05).

Every controller presses at one point: the thesis's surface x = 0.2 m as
near to its ``mp.xye0`` = (0.2, -0.4) m as the reach and the press depth of
the off-line estimate allow (:func:`~tendonarm.control.force.default_press_point`:
(0.2, -0.370) m; the surface is reachable only down to y = -0.398 m, and the
reference 1.5 x 2 N / 62.75 N/m beyond it has to be as well).
The steady forces of old and conventional are checked against the statics of
the position loop (:func:`~tendonarm.analysis.linear.predicted_press_force`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.control.force import default_press_point
from tendonarm.experiments._common import (
    ExperimentResult,
    Progress,
    Table,
    report_progress,
    seed_int,
)
from tendonarm.model.params import SystemParams
from tendonarm.model.sensors import THESIS_NOISE
from tendonarm.presets import make
from tendonarm.sim import simulate

__all__ = ["CONTROLLERS", "E6Result", "E6Run", "e6_params", "run_e6", "summarise_run"]

LEVER = 0.2455  # [m] the force sensor's lever of chapters 5-6 (the thesis's cp.La(1))
KE_TRUE, DE_TRUE = 3.4490 / LEVER**2, 3.6120 / LEVER**2  # E5's truth in task space
KE_OFF, DE_OFF = 3.7819 / LEVER**2, 3.8482 / LEVER**2  # E5's off-line estimate
KE_OLD, DE_OLD = 1000.0, 10.0  # Table 5.3 "old"
F_REF = 2.0  # [N]
F_THR = 1.0  # [N] sp.Fthr
FKI = 5.0  # [1/s]
T_START, T_END = 0.5, 8.0
WINDOW = 3.0  # [s] the steady force error: mean over the last 3 s of pressing
SETTLE_BAND = 0.05  # the settling time: F_n within 5 % of its own steady value from then on
P0 = 1e4  # [(N/m)^2] the RLS's prior covariance: Ke is in N/m here, tens of them
MODEL_ERROR = 0.05  # sp.wm's 5 %
PLANT_SEEDS = (0, 1, 2, 3, 4)  # the plant's draws of sp.wm = 1
CONTROLLERS = {
    "old": ("fixed", KE_OLD, DE_OLD, 0.0),
    "conventional": ("fixed", KE_OFF, DE_OFF, 0.0),
    "proposed": ("online", KE_OFF, DE_OFF, 0.0),
    "proposed_integral": ("online", KE_OFF, DE_OFF, FKI),
    "old_integral": ("fixed", KE_OLD, DE_OLD, FKI),
    "conventional_integral": ("fixed", KE_OFF, DE_OFF, FKI),
}
LABELS = {
    "old": "old (Ke_hat = 1000 N/m)",
    "conventional": "conventional (off-line values)",
    "proposed": "proposed (on-line RLS)",
    "proposed_integral": "proposed + force integral",
    "old_integral": "old + force integral",
    "conventional_integral": "conventional + force integral",
    "proposed_limited": "proposed, guarded approach",
}
#: the approach that limits the impact (ForceParams.approach); the thesis's is "direct"
LIMITED = {"force.approach": "guarded"}


def e6_press_point() -> tuple[float, float]:
    """The press point of every E6 run [m]: as near to (0.2, -0.4) as reach and depth allow.

    :func:`~tendonarm.control.force.default_press_point` for the off-line
    estimate's depth ``F_REF / KE_OFF`` (the deepest of the six controllers'
    references), so that every controller presses at the same place.
    """
    p = make("arm2x6", **{"environment.kind": "object"})
    wall = np.array([*p.environment.wall_point, *p.environment.wall_normal])
    x, y = default_press_point(wall, np.asarray(p.arm.length), p.force.qmargin, F_REF / KE_OFF)
    return float(x), float(y)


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
        "force.press_point": e6_press_point(),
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
    """What E6 keeps of one run (time-major arrays, (n_steps,) unless stated)."""

    force_error_percent: float
    steady_force: float
    tension_rms_error: float
    peak_force: float
    settling_time: float | None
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
    q: np.ndarray = field(repr=False)  # (n_steps, 2) [rad]
    f: np.ndarray = field(repr=False)  # (n_steps, M) [N]


def settling_time(t: np.ndarray, F: np.ndarray, steady: float, after: float | None):
    """Time [s] from ``after`` until ``F`` stays within SETTLE_BAND of ``steady`` (None: never)."""
    if after is None:
        return None
    outside = np.nonzero(np.abs(F - steady) > SETTLE_BAND * abs(steady))[0]
    if outside.size == 0:
        return 0.0
    k = outside[-1] + 1
    if k >= t.size or t[k] > T_END - 0.5:
        return None
    return float(max(t[k] - after, 0.0))


def summarise_run(res) -> E6Run:
    """The E6 figures of merit of one :class:`~tendonarm.sim.result.SimulationResult`."""
    p = res.params
    t = res.time
    F = res["F_n"].ravel()
    F_hat = res["F_n_hat"].ravel()
    contact = res["contact"].ravel() > 0.5
    w = t >= T_END - WINDOW
    steady = float(F[w].mean())
    err = 100.0 * abs(steady - F_REF) / F_REF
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
    t_contact = float(t[contact][0]) if contact.any() else None
    return E6Run(
        force_error_percent=err,
        steady_force=steady,
        tension_rms_error=float(np.sqrt(np.mean((f[press] - f_ref[press]) ** 2))),
        peak_force=float(F.max()),
        settling_time=settling_time(t, F, steady, t_contact),
        observer_rms_percent=obs,
        contact_time=t_contact,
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
        q=np.column_stack((q1, q2)),
        f=np.asarray(f),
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
    noisy : dict of str to E6Run
        The same with the DOB under the thesis's sensor noise (``sp.noise`` = 1).
    observer : E6Run
        proposed, the force loop and the RLS on the observer's F_n_hat.
    limited : E6Run
        proposed with the guarded approach (``force.approach = "guarded"``).
    plant_mismatch : tuple of E6Run
        proposed on a plant off by ``sp.wm`` = 1 (one run per seed of PLANT_SEEDS).
    controller_error : E6Run
        proposed with its controller's model off by 5 % instead.
    predicted_force : dict of str to float
        The statics' steady force of old and conventional [N].
    t : ndarray
        Time [s].
    f_limits : tuple of float
        The tension limits [f_min, f_max] [N].
    tau_limit : float
        The motor torque limit [Nm].
    surface_x : float
        Where the object's surface is along x [m] (for the end-point figure).
    press_point : tuple of float
        The surface point every run presses at [m].
    """

    runs: dict[str, E6Run]
    runs_no_dob: dict[str, E6Run]
    noisy: dict[str, E6Run]
    observer: E6Run
    limited: E6Run
    plant_mismatch: tuple[E6Run, ...]
    controller_error: E6Run
    predicted_force: dict[str, float]
    t: np.ndarray = field(repr=False)
    f_limits: tuple[float, float] = (0.0, 0.0)
    tau_limit: float = 0.0
    surface_x: float = 0.2
    press_point: tuple[float, float] = (0.2, -0.4)

    id = "E6"
    title = "Interaction control: pressing an object with a commanded force"
    thesis_ref = "Appendix B (sp.Fref, sp.Fthr, cp.FKi, sp.noise, sp.wm, mp.object), chapter 3.5"

    def _error(self, key: str) -> float:
        return self.runs[key].force_error_percent

    def linear_prediction_error(self) -> dict[str, float]:
        """Percent by which the statics' steady force misses the simulated one, per controller.

        Returns
        -------
        dict of str to float
            ``old``, ``conventional`` -> ``100 |F_predicted / F_simulated - 1|`` [%].
        """
        return {
            k: 100.0 * abs(v / self.runs[k].steady_force - 1.0)
            for k, v in self.predicted_force.items()
        }

    def _impact(self) -> dict[str, float]:
        peaks = {k: v.peak_force for k, v in self.runs.items()}
        return peaks | {"proposed_limited": self.limited.peak_force}

    def to_dict(self) -> dict[str, Any]:
        pr, nz = self.runs["proposed"], self.noisy["proposed"]
        ce = self.controller_error
        settle = {k: v.settling_time for k, v in self.runs.items()}
        return {
            "force_error_percent": {k: self._error(k) for k in CONTROLLERS},
            "force_error_percent_without_dob": {
                k: v.force_error_percent for k, v in self.runs_no_dob.items()
            },
            "force_error_percent_limited_approach": self.limited.force_error_percent,
            "observer_rms_error_percent": pr.observer_rms_percent,
            "force_error_percent_observer_feedback": self.observer.force_error_percent,
            "Ke_hat_final": pr.Ke_hat_final,
            "De_hat_final": pr.De_hat_final,
            "Ke_true": KE_TRUE,
            "De_true": DE_TRUE,
            "Ke_relative_error_final": abs(pr.Ke_hat_final / KE_TRUE - 1.0),
            "impact_peak_N": self._impact(),
            "settling_time_s": settle | {"proposed_limited": self.limited.settling_time},
            "settling_band": SETTLE_BAND,
            "peak_force_at_impact_N": {k: v.peak_force for k, v in self.runs.items()},
            "contact_detected_at_s": {k: v.contact_time for k, v in self.runs.items()},
            "noisy": {
                "noise": dict(THESIS_NOISE),
                "force_error_percent": {k: v.force_error_percent for k, v in self.noisy.items()},
                "observer_rms_error_percent": nz.observer_rms_percent,
                "Ke_hat_final": nz.Ke_hat_final,
                "Ke_true": KE_TRUE,
                "Ke_relative_error_final": abs(nz.Ke_hat_final / KE_TRUE - 1.0),
                "impact_peak_N": {k: v.peak_force for k, v in self.noisy.items()},
            },
            "plant_mismatch": {
                "plant_error": MODEL_ERROR,
                "seeds": list(PLANT_SEEDS),
                "force_error_percent": [r.force_error_percent for r in self.plant_mismatch],
                "tension_rms_error_N": [r.tension_rms_error for r in self.plant_mismatch],
            },
            "controller_model_error": {
                "model_error": MODEL_ERROR,
                "force_error_percent": {
                    "matched": pr.force_error_percent,
                    "mismatched": ce.force_error_percent,
                },
                "tension_rms_error_N": {
                    "matched": pr.tension_rms_error,
                    "mismatched": ce.tension_rms_error,
                },
                "observer_rms_error_percent": {
                    "matched": pr.observer_rms_percent,
                    "mismatched": ce.observer_rms_percent,
                },
            },
            "linear_prediction_N": dict(self.predicted_force),
            "linear_prediction_error_percent": self.linear_prediction_error(),
            "n_infeasible": {k: v.n_infeasible for k, v in self.runs.items()},
            "press_point_m": list(self.press_point),
            "F_ref_N": F_REF,
            "F_thr_N": F_THR,
            "FKi_per_s": FKI,
            "window_s": [T_END - WINDOW, T_END],
        }

    def tables(self) -> dict[str, Table]:
        from tendonarm.experiments.e6_figures import e6_tables

        return e6_tables(self)

    def figures(self):
        from tendonarm.experiments.e6_figures import e6_figures

        return e6_figures(self)

    def animations(self):
        from tendonarm.experiments.e6_figures import e6_animation

        return {"anim_e6": e6_animation(self)}

    def summary(self) -> str:
        e = {k: self._error(k) for k in CONTROLLERS}
        n = {k: v.force_error_percent for k, v in self.noisy.items()}
        pr, nz = self.runs["proposed"], self.noisy["proposed"]
        lin = self.linear_prediction_error()
        plant = [r.force_error_percent for r in self.plant_mismatch]
        return " ".join(
            [
                f"Pressing an object of Ke = {KE_TRUE:.2f} N/m with F_ref = {F_REF} N at",
                f"({self.press_point[0]:.3f}, {self.press_point[1]:.3f}) m, noise-free, the",
                f"steady force error is {e['old']:.1f} % with the old Ke_hat = 1000 N/m,",
                f"{e['conventional']:.2f} % with the off-line estimate, {e['proposed']:.2f} %",
                f"with the on-line RLS (Ke_hat = {pr.Ke_hat_final:.2f} N/m at 8 s) and",
                f"{e['proposed_integral']:.2f} % with the force integral added. What the",
                "integral is for shows on the wrong estimates: it takes old from",
                f"{e['old']:.1f} % to {e['old_integral']:.2f} % and conventional from",
                f"{e['conventional']:.2f} % to {e['conventional_integral']:.2f} %. The statics",
                "of the position loop predict the steady forces of old and conventional",
                f"within {lin['old']:.2f} % and {lin['conventional']:.2f} %.",
                "Under the thesis's sensor noise (sp.noise = 1) proposed misses by",
                f"{n['proposed']:.2f} % (Ke_hat = {nz.Ke_hat_final:.2f} N/m) and",
                f"proposed + integral by {n['proposed_integral']:.2f} %; the observer follows",
                f"F_n within {nz.observer_rms_percent:.1f} % RMS of F_ref",
                f"({pr.observer_rms_percent:.1f} % noise-free). The direct approach hits the",
                f"object with {pr.peak_force:.2f} N ({pr.peak_force / F_REF:.1f} F_ref); the",
                f"guarded approach with {self.limited.peak_force:.2f} N",
                f"({self.limited.peak_force / F_REF:.2f} F_ref), its steady error",
                f"{self.limited.force_error_percent:.2f} %. On a plant off by sp.wm = 1 (5 %,",
                f"{len(plant)} seeds) the proposed error is {min(plant):.2f}-{max(plant):.2f} %;",
                "with the controller's model off instead,",
                f"{self.controller_error.force_error_percent:.2f} %.",
            ]
        )

    def checks(self) -> dict[str, bool]:
        e = {k: self._error(k) for k in CONTROLLERS}
        n = {k: v.force_error_percent for k, v in self.noisy.items()}
        pr, nz = self.runs["proposed"], self.noisy["proposed"]
        lo, hi = self.f_limits
        all_runs = [
            *self.runs.values(), *self.runs_no_dob.values(), *self.noisy.values(),
            self.observer, self.limited, *self.plant_mismatch, self.controller_error,
        ]  # fmt: skip
        return {
            "proposed within 5 % of F_ref": e["proposed"] <= 5.0,
            "proposed_integral within 2 % of F_ref": e["proposed_integral"] <= 2.0,
            "old worse than conventional worse than proposed": e["old"]
            > e["conventional"]
            > e["proposed"],
            "old + integral and conventional + integral within 2 %": max(
                e["old_integral"], e["conventional_integral"]
            )
            <= 2.0,
            "observer within 10 % RMS of F_ref in contact": pr.observer_rms_percent < 10.0,
            "on-line Ke within 5 % of the object's at 8 s": abs(pr.Ke_hat_final / KE_TRUE - 1)
            < 0.05,
            "noisy: proposed within 5 %, proposed + integral within 2 %": n["proposed"] <= 5.0
            and n["proposed_integral"] <= 2.0,
            "noisy: observer within 15 % RMS of F_ref": nz.observer_rms_percent <= 15.0,
            "noisy: on-line Ke within 5 %": abs(nz.Ke_hat_final / KE_TRUE - 1) < 0.05,
            "guarded approach: impact peak within 1.5 F_ref": self.limited.peak_force
            <= 1.5 * F_REF,
            "plant off by sp.wm = 1: proposed within 5 % for every seed": all(
                r.force_error_percent <= 5.0 for r in self.plant_mismatch
            ),
            "statics predict old's and conventional's steady force within 5 %": all(
                v <= 5.0 for v in self.linear_prediction_error().values()
            ),
            "tensions within [f_min, f_max] and |tau_m| within the limit": all(
                r.min_tension >= lo - 1e-9
                and r.max_tension <= hi * 1.02
                and r.max_motor_torque <= self.tau_limit + 1e-12
                for r in all_runs
            ),
        }


def _predicted_forces() -> dict[str, float]:
    from tendonarm.analysis.linear import predicted_press_force

    return {k: predicted_press_force(e6_params(k)).force for k in ("old", "conventional")}


def run_e6(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E6Result:
    """Run E6's controllers (DOB on, off, noisy) and its variants (8 s each).

    Parameters
    ----------
    quick : bool
        Accepted for the common interface; E6 is short and always runs in full.
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise and of the controller's model error.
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
    n_total = 3 * len(CONTROLLERS) + 3 + len(PLANT_SEEDS)
    done = 0

    def run(key: str, run_seed: int = seed, **kw) -> tuple[E6Run, Any]:
        nonlocal done
        res = simulate(e6_params(key, **kw).replace(seed=run_seed), rng=run_seed)
        done += 1
        report_progress(progress, done / n_total)
        return summarise_run(res), res

    runs, runs_no_dob, noisy = {}, {}, {}
    t = None
    params = None
    for key in CONTROLLERS:
        runs[key], res = run(key)
        t, params = res.time, res.params
    for key in CONTROLLERS:
        runs_no_dob[key], _ = run(key, dob=False)
    for key in CONTROLLERS:
        noisy[key], _ = run(key, **THESIS_NOISE)
    observer, _ = run("proposed", **{"controller.force_estimate": "observer"})
    limited, _ = run("proposed", **LIMITED)
    plant = tuple(run("proposed", s, plant_error=MODEL_ERROR)[0] for s in PLANT_SEEDS)
    controller_error, _ = run("proposed", **{"controller.model_error": MODEL_ERROR})
    return E6Result(
        runs=runs,
        runs_no_dob=runs_no_dob,
        noisy=noisy,
        observer=observer,
        limited=limited,
        plant_mismatch=plant,
        controller_error=controller_error,
        predicted_force=_predicted_forces(),
        t=t,
        f_limits=(params.f_min, params.f_max),
        tau_limit=float(params.motor.torque_limit),
        surface_x=float(params.environment.wall_point[0]),
        press_point=e6_press_point(),
    )
