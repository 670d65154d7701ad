"""E2 (thesis 5.5, Table 5.3, Figures 5.6-5.7): the 2x6 arm with old vs identified parameters.

The thesis simulates its 2-joint, 6-tendon arm with the environment
compensation using the "old" parameters (Ke = 1000, De = 10) and the
identified ones (Ke = 3.7819, De = 3.8482) and compares the six spring
stiffnesses (reference vs simulated) and the joint angles. The thesis does not
say where the environment is; a consistent scenario is:

- the thesis's ``arm2x6`` preset, its square-wave reference on joint 1
  (amplitude 0.6 rad here, period 8 s, so that the compensation stays within
  the tendons' torque range);
- a joint-level contact of the identified environment on joint 1, 0.4 rad
  from the start, so the reference presses 0.2 rad into it;
- the controller's feedback of tau_env with fixed ``(Ke_hat, De_hat)`` = old or
  new (``controller.env_compensation = "fixed"``), and, for context, none.

Errors are RMS over the whole run: joint stiffness ``s - s_j^d`` against the
commanded stiffness [Nm/rad] (``rms_stiffness_error_*`` in results.json),
spring stiffness ``z - z^d`` of all six springs against the allocation's
spring references [N/m] (Figure 5.6's quantity) and joint angle ``q - q^d`` of
both joints [rad]. The two stiffness measures can disagree: when the tension
commands saturate, the clipped spring references are followed closely while
the joint stiffness they produce misses its command.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.analysis.metrics import rms_error
from tendonarm.experiments._common import (
    ArmMotion,
    ExperimentResult,
    Progress,
    Table,
    new_figure,
    report_progress,
)
from tendonarm.model.params import SystemParams
from tendonarm.presets import make
from tendonarm.sim import simulate

__all__ = ["CASES", "E2Result", "e2_params", "run_e2"]

#: case -> (env_compensation, Ke_hat, De_hat); Table 5.3 plus "none" for context
CASES = {
    "none": ("off", 0.0, 0.0),
    "old": ("fixed", 1000.0, 10.0),
    "new": ("fixed", 3.7819, 3.8482),
}
CASE_LABELS = {
    "none": "no compensation",
    "old": "old (1000, 10)",
    "new": "identified (3.7819, 3.8482)",
}
KE_TRUE, DE_TRUE = 3.7819, 3.8482
AMPLITUDE = 0.6  # [rad] joint 1 square wave
CONTACT = 0.4  # [rad] from q0: the reference presses AMPLITUDE - CONTACT into the environment


def e2_params(case: str, *, duration: float = 16.0) -> SystemParams:
    """``arm2x6`` with the identified environment on joint 1 and the compensation of ``case``."""
    mode, Ke_hat, De_hat = CASES[case]
    base = make("arm2x6")
    return base.with_changes(
        **{
            "environment.kind": "joint",
            "environment.joint": 0,
            "environment.Ke": KE_TRUE,
            "environment.De": DE_TRUE,
            "environment.q_c": base.arm.q0[0] + CONTACT,
            "reference.kind": "square",
            "reference.amplitude": (AMPLITUDE, 0.0),
            "reference.period": 8.0,
            "reference.start": 0.5,
            "controller.env_compensation": mode,
            "controller.Ke_hat": Ke_hat,
            "controller.De_hat": De_hat,
            "duration": duration,
        }
    )


@dataclass(frozen=True, eq=False)
class E2Result(ExperimentResult):
    """Errors and traces of each case.

    Attributes
    ----------
    rms_z, rms_s, rms_q : dict of str to float
        RMS spring stiffness error [N/m], joint stiffness error [Nm/rad] and joint
        angle error [rad] of each case.
    peak_z : dict of str to float
        Largest ``|z - z^d|`` of any spring [N/m].
    max_penetration : dict of str to float
        Deepest penetration of joint 1 into the environment [rad].
    infeasible : dict of str to int
        Clipped tension commands.
    t : ndarray, shape (n_steps,)
        Time [s].
    z, z_ref : dict of str to ndarray, shape (n_steps, 6)
        Case -> spring stiffness and its command [N/m].
    q, q_ref : dict of str to ndarray, shape (n_steps, 2)
        Case -> joint angles and their reference [rad].
    commanded_penetration : float
        How far the reference of joint 1 reaches into the environment [rad].
    f : dict of str to ndarray, shape (n_steps, 6)
        Case -> tendon tensions [N] (for the animation).
    tau_env : dict of str to ndarray, shape (n_steps,)
        Case -> the environment's torque on joint 1 [Nm].
    q_c : float
        The contact angle of joint 1 [rad].
    f_max : float
        The tension limit [N].
    """

    rms_z: dict[str, float]
    rms_s: dict[str, float]
    rms_q: dict[str, float]
    peak_z: dict[str, float]
    max_penetration: dict[str, float]
    infeasible: dict[str, int]
    t: np.ndarray = field(repr=False)
    z: dict[str, np.ndarray] = field(repr=False)
    z_ref: dict[str, np.ndarray] = field(repr=False)
    q: dict[str, np.ndarray] = field(repr=False)
    q_ref: dict[str, np.ndarray] = field(repr=False)
    commanded_penetration: float = AMPLITUDE - CONTACT
    f: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    tau_env: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    q_c: float = 0.0
    f_max: float = 1.0

    id = "E2"
    title = "The 2x6 arm with the old and the identified environment parameters"
    thesis_ref = "section 5.5, Table 5.3, Figures 5.6-5.7"

    def animations(self) -> dict[str, ArmMotion]:
        if "new" not in self.f:
            return {}
        base = make("arm2x6")
        k = np.arange(0, self.t.size, max(1, round(0.04 / float(self.t[1] - self.t[0]))))
        return {
            "anim_e2": ArmMotion(
                title="E2: the 2x6 arm, identified compensation, joint 1 against the environment",
                t=self.t[k],
                q=self.q["new"][k],
                length=tuple(base.arm.length),
                Jj=base.Jj,
                tension=self.f["new"][k],
                f_max=self.f_max,
                force=self.tau_env["new"][k],
                contact_angle=(0.0, self.q_c),
                force_name="tau_env,1",
                force_unit="Nm",
            )
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "rms_stiffness_error_old": self.rms_s["old"],
            "rms_stiffness_error_new": self.rms_s["new"],
            "rms_joint_error_old": self.rms_q["old"],
            "rms_joint_error_new": self.rms_q["new"],
            "rms_stiffness_error_none": self.rms_s["none"],
            "rms_joint_error_none": self.rms_q["none"],
            "stiffness_error_quantity": "joint stiffness s - s_j^d [Nm/rad]",
            "joint_error_quantity": "joint angles q - q^d, both joints [rad]",
            "rms_spring_stiffness_error_old": self.rms_z["old"],
            "rms_spring_stiffness_error_new": self.rms_z["new"],
            "rms_spring_stiffness_error_none": self.rms_z["none"],
            "peak_stiffness_error": dict(self.peak_z),
            "max_penetration_rad": dict(self.max_penetration),
            "commanded_penetration_rad": self.commanded_penetration,
            "n_infeasible": dict(self.infeasible),
            "parameters": {k: {"Ke": v[1], "De": v[2]} for k, v in CASES.items()},
        }

    def tables(self) -> dict[str, Table]:
        t53 = Table(
            "table_5_3",
            "Table 5.3: old and new (identified) environment parameters",
            ("", "old (ours = thesis)", "new (ours = thesis)"),
            (("K_e [Nm/rad]", 1000.0, 3.7819), ("D_e [Nm s/rad]", 10.0, 3.8482)),
            "Used as the controller's fixed estimate; the simulated environment is the "
            "identified one in every case.",
        )
        rows = tuple(
            (
                CASE_LABELS[k],
                self.rms_s[k],
                self.rms_z[k],
                self.peak_z[k],
                self.rms_q[k],
                self.max_penetration[k],
                self.infeasible[k],
            )
            for k in CASES
        )
        err = Table(
            "e2_errors",
            "E2: RMS errors over the run (Figures 5.6 and 5.7)",
            (
                "compensation",
                "joint stiffness s [Nm/rad]",
                "spring stiffness z [N/m]",
                "peak |z − z^d| [N/m]",
                "joint angle q [rad]",
                "deepest press [rad]",
                "clipped tension commands",
            ),
            rows,
            f"The reference presses {self.commanded_penetration:.2f} rad into the environment. "
            "The thesis gives no numbers for Figures 5.6-5.7, only that the new parameters "
            "follow the references better.",
        )
        return {"table_5_3": t53, "e2_errors": err}

    def figures(self):
        out = {}
        for case in ("old", "new"):
            fig, axes = new_figure(3, 2, figsize=(10.0, 7.0), sharex=True)
            for i, ax in enumerate(axes.ravel()):
                ax.plot(self.t, self.z_ref[case][:, i], "k--", lw=1.0, label="ref")
                ax.plot(self.t, self.z[case][:, i], lw=1.0, label="sim")
                ax.set_ylabel(f"z_{i + 1} [N/m]")
                ax.grid(True, alpha=0.3)
                ax.legend(loc="upper right", fontsize="x-small")
            for ax in axes[-1]:
                ax.set_xlabel("time [s]")
            fig.suptitle(
                f"E2 (Fig. 5.6): stiffness of the six springs, {CASE_LABELS[case]}; "
                f"RMS error {self.rms_z[case]:.0f} N/m"
            )
            out[f"fig_5_6_stiffness_{case}"] = fig
        fig, axes = new_figure(2, 3, figsize=(12.0, 5.6), sharex=True, sharey="row")
        for col, case in enumerate(CASES):
            for j in range(2):
                ax = axes[j, col]
                ax.plot(self.t, self.q_ref[case][:, j], "k--", lw=1.0, label="ref")
                ax.plot(self.t, self.q[case][:, j], lw=1.2, label="sim")
                ax.grid(True, alpha=0.3)
                ax.legend(loc="upper right", fontsize="x-small")
                if col == 0:
                    ax.set_ylabel(f"joint {j + 1} angle [rad]")
            axes[0, col].set_title(
                f"{CASE_LABELS[case]}\nRMS error {self.rms_q[case]:.3f} rad", fontsize="medium"
            )
            axes[1, col].set_xlabel("time [s]")
        fig.suptitle("E2 (Fig. 5.7): joint angles, reference vs simulated")
        out["fig_5_7_joints"] = fig
        return out

    def summary(self) -> str:
        z, s, q = self.rms_z, self.rms_s, self.rms_q
        joint_ok = s["new"] < s["old"] and q["new"] < q["old"]
        head = (
            "The identified parameters give smaller joint stiffness and joint angle errors "
            "than the old ones"
            if joint_ok
            else "In our model the identified parameters do not beat the old ones everywhere"
        )
        if z["new"] < z["old"]:
            springs = (
                f"Per spring (Figure 5.6's quantity) they also win: {z['new']:.0f} vs "
                f"{z['old']:.0f} N/m RMS."
            )
        else:
            springs = (
                f"Per spring (Figure 5.6's quantity) the old parameters show the smaller "
                f"RMS error, {z['old']:.0f} vs {z['new']:.0f} N/m, and physics says why: "
                "their tension commands sit clipped at the limits, still signals that the "
                "springs follow closely, but the stiffness those clipped tensions produce "
                "is not the commanded one, which the joint stiffness error shows."
            )
        return " ".join(
            [
                f"{head}: joint stiffness {s['new']:.3f} vs {s['old']:.3f} Nm/rad RMS, joint",
                f"angles {q['new']:.4f} vs {q['old']:.4f} rad RMS. With Ke_hat = 1000 Nm/rad,",
                f"{1000 / KE_TRUE:.0f} times the true stiffness, the compensation demands far",
                "more torque than the environment needs: the tension commands saturate",
                f"({self.infeasible['old']} clipped commands), joint 1 is driven",
                f"{self.max_penetration['old']:.2f} rad into the environment instead of",
                f"{self.commanded_penetration:.2f} rad and stays there, and joint 2 loses its",
                "reference.",
                springs,
                "With the identified values the press stays near the reference",
                f"({self.max_penetration['new']:.2f} rad), with a spike in stiffness and in",
                "joint 2 when the arm leaves the contact (the Kelvin-Voigt damping force",
                "vanishes at once,",
                "its compensation through the filtered velocity a little later; see E3 for the",
                "resonance it excites). Without compensation the PD stops short",
                f"({self.max_penetration['none']:.3f} rad, joint error {q['none']:.4f} rad) with",
                "the gentlest tensions and the smallest stiffness errors",
                f"({s['none']:.3f} Nm/rad).",
            ]
        )

    def checks(self) -> dict[str, bool]:
        return {
            "identified parameters: smaller joint stiffness error than old": self.rms_s["new"]
            < self.rms_s["old"],
            "identified parameters: smaller joint angle error than old": self.rms_q["new"]
            < self.rms_q["old"],
        }


def run_e2(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E2Result:
    """Simulate the three cases (16 s each; 8 s in quick mode).

    Parameters
    ----------
    quick : bool
        8 s runs instead of 16 s.
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise (one generator shared by the three runs).
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    E2Result

    See Also
    --------
    tendonarm.simulate : The runs.
    tendonarm.experiments.run_e1 : Where the identified parameters come from.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 5.5, Table 5.3, Figures 5.6-5.7.
    """
    gen = np.random.default_rng(rng)
    duration = 8.0 if quick else 16.0
    rms_z, rms_s, rms_q, peak_z, pen, infeasible = {}, {}, {}, {}, {}, {}
    zs, zrefs, qs, qrefs, fs, taus = {}, {}, {}, {}, {}, {}
    t = None
    for k, case in enumerate(CASES):
        p = e2_params(case, duration=duration)
        res = simulate(p, rng=gen)
        t = res.time
        z, z_ref = res["z"], res["z_ref"]
        q, q_ref = res["q"], res["q_ref"]
        rms_z[case] = rms_error(z, z_ref)
        rms_s[case] = rms_error(res["s"], res["s_ref"])
        rms_q[case] = rms_error(q, q_ref)
        peak_z[case] = float(np.max(np.abs(z - z_ref)))
        pen[case] = float(np.max(q[:, 0] - p.environment.q_c))
        infeasible[case] = int(res.meta["n_infeasible"])
        zs[case], zrefs[case], qs[case], qrefs[case] = z, z_ref, q, q_ref
        fs[case], taus[case] = res["f"], res["tau_ext"][:, 0]
        report_progress(progress, (k + 1) / len(CASES))
    return E2Result(
        rms_z=rms_z,
        rms_s=rms_s,
        rms_q=rms_q,
        peak_z=peak_z,
        max_penetration=pen,
        infeasible=infeasible,
        t=t,
        z=zs,
        z_ref=zrefs,
        q=qs,
        q_ref=qrefs,
        f=fs,
        tau_env=taus,
        q_c=float(p.environment.q_c),
        f_max=float(p.f_max),
    )
