"""E3 (thesis 5.6, Table 5.4, Figures 5.8-5.10): q^d -> q with and without the feedback of tau_env.

The thesis's Table 5.4 gains (Kp = 70.1, Kd = 4.90) do not follow from its own
code; we use the ``arm1x2`` preset's design (triple pole at qTC = 10 rad/s,
Kp = 1.18 Nm/rad), so the identified environment (Ke = 3.78 Nm/rad) is three
times stiffer than the PD. Two loops are analysed with python-control
(:mod:`tendonarm.analysis.linear`):

- "as simulated": the tension loop G_F (4th order, 150 rad/s), the 20 rad/s
  pseudo-derivative of the damping compensation and the feed-forward;
- "ideal": an ideal torque source, an exact derivative, the PD alone.

Then the non-linear simulator checks the static error: a step of the
reference into an environment touching at q0 stops ``Ke/(Kp + Ke)`` short
without the feedback, and on target with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

import control
from tendonarm.analysis.linear import (
    JointLoop,
    closed_loop,
    dc_gain_db,
    joint_loop,
    predicted_dc_gain_db,
)
from tendonarm.analysis.metrics import steady_state
from tendonarm.control.design import design_controller
from tendonarm.experiments._common import (
    ExperimentResult,
    Progress,
    Table,
    new_figure,
    report_progress,
)
from tendonarm.model.params import SystemParams
from tendonarm.presets import make
from tendonarm.sim import simulate

__all__ = ["E3Result", "e3_params", "run_e3"]

KE_ID, DE_ID = 3.7819, 3.8482  # Table 5.2
STEP = 0.1  # [rad] into the environment (the compensation needs Ke*0.1 + De*dq < 0.93 Nm)

# Table 5.4 of the thesis: (quantity, thesis's value, unit)
SEED_TABLE_5_4 = (
    ("motor 1 inertia", 0.0078, "kg m^2"),
    ("motor 2 inertia", 0.0080, "kg m^2"),
    ("motor 1 viscosity", 0.003, "Nm s/rad"),
    ("motor 2 viscosity", 0.0052, "Nm s/rad"),
    ("motor radius r_M", 0.0675, "m"),
    ("joint inertia M_j", 1.3, "kg m^2"),
    ("joint viscosity D_j", 0.0053, "Nm s/rad"),
    ("spring stiffness Z", 20.0, "N/m"),
    ("D_e", 3.8482, "Nm s/rad"),
    ("K_e", 3.7819, "Nm/rad"),
    ("K_p", 70.1064, "Nm/rad"),
    ("K_d", 4.9021, "Nm s/rad"),
    ("J_j[0]", 0.0245, "m"),
    ("J_j[1]", 0.0, "m"),
)


def e3_params(*, duration: float = 8.0, env_feedback: bool) -> SystemParams:
    """``arm1x2`` touching the identified environment at q0 = q_c = 0, a STEP-rad step at 0.5 s."""
    return make(
        "arm1x2",
        **{
            "environment.q_c": 0.0,
            "environment.Ke": KE_ID,
            "environment.De": DE_ID,
            "reference.kind": "step",
            "reference.amplitude": (STEP,),
            "reference.start": 0.5,
            "controller.env_compensation": "fixed" if env_feedback else "off",
            "controller.Ke_hat": KE_ID,
            "controller.De_hat": DE_ID,
            "duration": duration,
        },
    )


def _bode(sys, omega):
    resp = control.frequency_response(sys, omega)
    mag = np.abs(np.asarray(resp.complex).ravel())
    phase = np.unwrap(np.angle(np.asarray(resp.complex).ravel()))
    return 20 * np.log10(mag), np.degrees(phase)


@dataclass(frozen=True, eq=False)
class E3Result(ExperimentResult):
    """Linear analysis and simulation check of the feedback of tau_env.

    Attributes
    ----------
    loop, loop_ideal : JointLoop
        The loop as simulated and the ideal PD loop.
    dc_gain_db_without, dc_gain_db_with : float
        ``20 log10 |T(0)|`` of the simulated-configuration loop [dB].
    predicted_db_without : float
        The PD's prediction ``20 log10(Kp/(Kp + Ke))`` [dB].
    ideal_dc_gain_db_without, ideal_dc_gain_db_with : float
        ``20 log10 |T(0)|`` of the ideal loop [dB].
    peak_db_without, peak_db_with, peak_db_ideal_with : float
        Largest ``|T(jw)|`` of the loops [dB].
    peak_w_without, peak_w_with, peak_w_ideal_with : float
        Where those peaks are [rad/s].
    poles : dict of str to list of complex
        "without" / "with" -> the three slowest closed-loop poles [rad/s].
    omega : ndarray
        Frequency grid [rad/s].
    bode : dict of str to (ndarray, ndarray)
        Loop label -> magnitude [dB] and phase [deg] on ``omega``.
    step_t, step_y : ndarray, dict
        Unit-step responses of the loops.
    sim_t, sim_q, sim_q_ref, sim_q_lin : dict of ndarray
        Simulation: time [s], q, q^d and the linear loop's prediction [rad], keyed
        "without" / "with".
    sim_error_fraction : dict of float
        Steady-state error as a fraction of the step, (q^d - q)/step.
    predicted_error_fraction : float
        ``Ke / (Kp + Ke)``.
    sim_infeasible : dict of int
        Clipped tension commands of each run.
    design_rows : tuple of (str, float, float or None, str)
        Table 5.4: quantity, ours, the thesis's value, unit.
    """

    loop: JointLoop
    loop_ideal: JointLoop
    dc_gain_db_without: float
    dc_gain_db_with: float
    predicted_db_without: float
    ideal_dc_gain_db_without: float
    ideal_dc_gain_db_with: float
    peak_db_without: float
    peak_w_without: float
    peak_db_with: float
    peak_w_with: float
    peak_db_ideal_with: float
    peak_w_ideal_with: float
    poles: dict[str, list[complex]] = field(repr=False)
    omega: np.ndarray = field(repr=False)
    bode: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)
    step_t: np.ndarray = field(repr=False)
    step_y: dict[str, np.ndarray] = field(repr=False)
    sim_t: np.ndarray = field(repr=False)
    sim_q: dict[str, np.ndarray] = field(repr=False)
    sim_q_ref: dict[str, np.ndarray] = field(repr=False)
    sim_q_lin: dict[str, np.ndarray] = field(repr=False)
    sim_error_fraction: dict[str, float] = field(default_factory=dict)
    predicted_error_fraction: float = 0.0
    sim_infeasible: dict[str, int] = field(default_factory=dict)
    design_rows: tuple[tuple[str, float, float | None, str], ...] = ()

    id = "E3"
    title = "Feedback of the environment torque: Bode diagrams and step responses"
    thesis_ref = "section 5.6, Table 5.4, Figures 5.8-5.10"

    def to_dict(self) -> dict[str, Any]:
        return {
            "dc_gain_db_without": self.dc_gain_db_without,
            "dc_gain_db_with": self.dc_gain_db_with,
            "predicted_dc_gain_db_without": self.predicted_db_without,
            "ideal_dc_gain_db_without": self.ideal_dc_gain_db_without,
            "ideal_dc_gain_db_with": self.ideal_dc_gain_db_with,
            "peak_db_without": self.peak_db_without,
            "peak_rad_s_without": self.peak_w_without,
            "peak_db_with": self.peak_db_with,
            "peak_rad_s_with": self.peak_w_with,
            "peak_db_ideal_with": self.peak_db_ideal_with,
            "peak_rad_s_ideal_with": self.peak_w_ideal_with,
            "Kp": self.loop.Kp,
            "Kd": self.loop.Kd,
            "Ke": self.loop.Ke,
            "De": self.loop.De,
            "sim_steady_error_fraction_without": self.sim_error_fraction["without"],
            "sim_steady_error_fraction_with": self.sim_error_fraction["with"],
            "predicted_error_fraction_without": self.predicted_error_fraction,
            "sim_infeasible": dict(self.sim_infeasible),
            "step_rad": STEP,
            "slowest_poles": {
                k: [[float(p.real), float(p.imag)] for p in v] for k, v in self.poles.items()
            },
            "loop": self.loop.to_dict(),
        }

    def tables(self) -> dict[str, Table]:
        rows = tuple((name, ours, seed, unit) for name, ours, seed, unit in self.design_rows)
        t54 = Table(
            "table_5_4",
            "Table 5.4: parameters of the one-joint loop (ours: the arm1x2 preset)",
            ("quantity", "ours", "thesis", "unit"),
            rows,
            "Table 5.4 does not follow from the thesis's code (a 'mass joint' 1.3, PD gains no "
            "triple-pole placement gives); ours are Appendix B's motors 1-2, joint 1 with joint 2 "
            "locked, and the triple pole at qTC = 10 rad/s. Z is the SAT stiffness at f_max/2.",
        )
        gains = Table(
            "e3_gains",
            "E3: static gain of q^d → q and resonance peaks",
            (
                "loop",
                "DC gain without [dB]",
                "DC gain with [dB]",
                "PD prediction without [dB]",
                "peak without [dB] @ rad/s",
                "peak with [dB] @ rad/s",
            ),
            (
                (
                    "as simulated (G_F, velocity filter, feed-forward)",
                    self.dc_gain_db_without,
                    self.dc_gain_db_with,
                    self.predicted_db_without,
                    f"{self.peak_db_without:.2f} @ {self.peak_w_without:.3g}",
                    f"{self.peak_db_with:.2f} @ {self.peak_w_with:.3g}",
                ),
                (
                    "ideal torque source, PD only",
                    self.ideal_dc_gain_db_without,
                    self.ideal_dc_gain_db_with,
                    self.predicted_db_without,
                    "none",
                    f"{self.peak_db_ideal_with:.2f} @ {self.peak_w_ideal_with:.3g}",
                ),
            ),
            "The thesis reports only the shapes (a low-frequency offset without the feedback, "
            "none with it), no numbers.",
        )
        sim = Table(
            "e3_simulation",
            f"E3: non-linear simulation, step of {STEP} rad into the environment",
            ("run", "steady-state error / step", "Ke/(Kp+Ke)", "clipped tension commands"),
            (
                (
                    "without feedback",
                    self.sim_error_fraction["without"],
                    self.predicted_error_fraction,
                    self.sim_infeasible["without"],
                ),
                (
                    "with feedback",
                    self.sim_error_fraction["with"],
                    0.0,
                    self.sim_infeasible["with"],
                ),
            ),
        )
        return {"table_5_4": t54, "e3_gains": gains, "e3_simulation": sim}

    def figures(self):
        out = {}
        fig, axes = new_figure(2, 2, figsize=(10.0, 6.2), sharex=True)
        for col, key in enumerate(("without", "with")):
            for lab, style in ((f"{key}", "-"), (f"{key} (ideal)", "--")):
                mag, ph = self.bode[lab]
                name = "as simulated" if "ideal" not in lab else "ideal PD, torque source"
                axes[0, col].semilogx(self.omega, mag, style, lw=1.4, label=name)
                axes[1, col].semilogx(self.omega, ph, style, lw=1.4, label=name)
            axes[0, col].set_title(f"{key} feedback of τ_env")
            axes[0, col].axhline(0.0, color="0.5", lw=0.8)
            axes[0, col].set_ylabel("magnitude [dB]")
            axes[1, col].set_ylabel("phase [deg]")
            axes[1, col].set_xlabel("frequency ω [rad/s]")
            for a in axes[:, col]:
                a.grid(True, which="both", alpha=0.3)
            axes[0, col].legend(fontsize="small", loc="lower left")
        axes[0, 0].annotate(
            f"DC {self.dc_gain_db_without:.2f} dB",
            (self.omega[0], self.dc_gain_db_without),
            xytext=(8, 8),
            textcoords="offset points",
            fontsize="small",
        )
        axes[0, 1].annotate(
            f"DC {self.dc_gain_db_with:.3f} dB",
            (self.omega[0], self.dc_gain_db_with),
            xytext=(8, -14),
            textcoords="offset points",
            fontsize="small",
        )
        fig.suptitle(
            "E3 (Fig. 5.8): Bode diagram of q^d → q, arm1x2, Ke = 3.78 Nm/rad, Kp = "
            f"{self.loop.Kp:.3f} Nm/rad"
        )
        out["fig_5_8_bode"] = fig

        fig, axes = new_figure(1, 2, figsize=(10.0, 3.8), sharey=True)
        for ax, key in zip(axes, ("without", "with"), strict=True):
            ax.plot(
                self.step_t,
                self.step_y[key],
                lw=1.4,
                label="as simulated (step through the 5 rad/s pre-filter)",
            )
            ax.plot(
                self.step_t,
                self.step_y[f"{key} (ideal)"],
                "--",
                lw=1.4,
                label="ideal PD, raw step",
            )
            ax.axhline(1.0, color="k", ls=":", lw=1.0, label="reference q^d")
            ax.set_title(f"{key} feedback of τ_env")
            ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small", loc="upper right" if key == "without" else "lower right")
        axes[0].set_ylabel("joint angle q [rad] per rad of q^d")
        fig.suptitle("E3 (Fig. 5.9): unit-step response of the linear loop q^d → q")
        out["fig_5_9_step"] = fig

        fig, axes = new_figure(1, 2, figsize=(10.0, 3.8), sharey=True)
        for ax, key in zip(axes, ("without", "with"), strict=True):
            t = self.sim_t
            ax.plot(t, self.sim_q_ref[key], "k--", lw=1.2, label="reference q^d (pre-filtered)")
            ax.plot(t, self.sim_q[key], lw=1.5, label="non-linear simulation q")
            ax.plot(t, self.sim_q_lin[key], ":", lw=1.8, label="linear loop prediction")
            frac = self.sim_error_fraction[key]
            ax.set_title(f"{key} feedback: steady error {100 * frac:.1f} % of the step")
            ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small", loc="center right")
        axes[0].set_ylabel("joint angle q [rad]")
        fig.suptitle(f"E3 (Fig. 5.10): simulated step of {STEP} rad into the environment")
        out["fig_5_10_simulation"] = fig
        return out

    def summary(self) -> str:
        L = self.loop
        extra = L.De / L.velocity_cut if L.velocity_cut else 0.0
        frac = self.sim_error_fraction
        return " ".join(
            [
                f"With the preset's PD (Kp = {L.Kp:.3f} Nm/rad) against Ke = {L.Ke} Nm/rad, the",
                f"static gain of q^d → q is {self.dc_gain_db_without:.3f} dB without the",
                "feedback of τ_env, exactly the PD prediction 20 log10(Kp/(Kp+Ke)) =",
                f"{self.predicted_db_without:.3f} dB, and {self.dc_gain_db_with:.2g} dB with it.",
                f"In the non-linear simulation the step stops {100 * frac['without']:.1f} % short",
                "without the feedback",
                f"(Ke/(Kp+Ke) = {100 * self.predicted_error_fraction:.1f} %)",
                f"and {100 * abs(frac['with']):.2f} % off with it. Unlike the thesis's Figure",
                "5.8, the",
                f"feedback adds a resonance ({self.peak_db_with:.1f} dB at {self.peak_w_with:.2g}",
                "rad/s) in the loop as simulated: the damping compensation De·V(s)q acts through",
                "the 20 rad/s velocity filter and the tension loop, and the uncancelled part",
                f"≈ De s²/ω_v behaves like {extra:.2f} kg m² of extra inertia,",
                f"{extra / L.inertia:.1f} times the joint's, which the PD was not designed for;",
                "the simulated step overshoots as the linear loop predicts. The ideal loop (exact",
                "derivative, torque source) keeps the designed triple pole at −10 rad/s; its",
                f"milder peak ({self.peak_db_ideal_with:.1f} dB at",
                f"{self.peak_w_ideal_with:.2g} rad/s) is",
                f"the PD's zero at −Kp/Kd = {-L.Kp / L.Kd:.2f} rad/s.",
            ]
        )

    def checks(self) -> dict[str, bool]:
        return {
            "DC gain without the feedback equals the PD prediction (±0.01 dB)": abs(
                self.dc_gain_db_without - self.predicted_db_without
            )
            < 0.01,
            "DC gain with the feedback is 0 dB (±0.01 dB)": abs(self.dc_gain_db_with) < 0.01,
            "simulated steady error without feedback matches Ke/(Kp+Ke) (±2 % of the step)": abs(
                self.sim_error_fraction["without"] - self.predicted_error_fraction
            )
            < 0.02,
            "simulated steady error with feedback below 2 % of the step": abs(
                self.sim_error_fraction["with"]
            )
            < 0.02,
        }


def _design_rows(p: SystemParams, loop: JointLoop):
    d = design_controller(p)
    z_half = float(d.c[0] * d.fmax / 2 + d.d[0])
    ours = (
        p.motor.inertia[0],
        p.motor.inertia[1],
        p.motor.damping[0],
        p.motor.damping[1],
        p.motor.radius[0],
        loop.inertia,
        loop.friction,
        z_half,
        loop.De,
        loop.Ke,
        loop.Kp,
        loop.Kd,
        p.Jj[0][0],
        p.Jj[1][0],
    )
    return tuple(
        (name, float(v), seed, unit)
        for (name, seed, unit), v in zip(SEED_TABLE_5_4, ours, strict=True)
    )


def run_e3(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E3Result:
    """Run E3: the linear loop's Bode and step responses, then two non-linear simulations.

    Parameters
    ----------
    quick : bool
        Shorter simulations (6 s instead of 8 s).
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise.
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    E3Result

    See Also
    --------
    tendonarm.analysis.joint_loop : The linear model it compares with.
    tendonarm.analysis.closed_loop : Its transfer function.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 5.6, Table 5.4, Figures 5.8-5.10.
    .. [2] K. J. Åström and R. M. Murray, *Feedback Systems: An Introduction for Scientists and
       Engineers*, 2nd ed. Princeton University Press, 2021.
    """
    seed = np.random.default_rng(rng)
    p = e3_params(env_feedback=True)
    loop = joint_loop(p, Ke=KE_ID, De=DE_ID)
    ideal = loop.with_changes(velocity_cut=None, torque_cut=None, feedforward=False)
    omega = np.logspace(-2, 3, 500)
    systems = {}
    for key, fb in (("without", False), ("with", True)):
        systems[key] = closed_loop(loop, env_feedback=fb)
        systems[f"{key} (ideal)"] = closed_loop(ideal, env_feedback=fb)
    bode = {k: _bode(s, omega) for k, s in systems.items()}
    step_t = np.linspace(0.0, 10.0, 2001)
    # the simulator always pre-filters the reference (4th order at qrefcut): a raw step
    # into the feed-forward Mn s^2 would be an impulse, so the loop as simulated gets it
    wr = p.controller.qrefcut
    prefilter = control.tf([wr**4], np.poly([-wr] * 4))
    step_y = {}
    for k, sys in systems.items():
        src = sys if "ideal" in k else prefilter * sys
        step_y[k] = np.asarray(control.step_response(src, step_t).outputs).ravel()

    def peak(key):
        mag = bode[key][0]
        i = int(np.argmax(mag))
        return float(mag[i]), float(omega[i])

    pk_wo, pw_wo = peak("without")
    pk_w, pw_w = peak("with")
    pk_i, pw_i = peak("with (ideal)")
    poles = {}
    for k in ("without", "with"):
        pl = np.asarray(control.poles(systems[k]))
        poles[k] = sorted(pl, key=lambda z: -z.real)[:3]
    report_progress(progress, 0.2)

    duration = 6.0 if quick else 8.0
    sim_t = None
    sim_q, sim_ref, sim_lin, frac, infeasible = {}, {}, {}, {}, {}
    for n, (key, fb) in enumerate((("without", False), ("with", True))):
        pk = e3_params(duration=duration, env_feedback=fb)
        res = simulate(pk, rng=seed)
        t = res.time
        q = res["q"].ravel()
        q_ref = res["q_ref"].ravel()
        q0 = pk.arm.q0[0]
        lin = control.forced_response(systems[key], t, q_ref - q0).outputs
        sim_t = t
        sim_q[key] = q
        sim_ref[key] = q_ref
        sim_lin[key] = np.asarray(lin).ravel() + q0
        q_ss = float(steady_state(t, q, duration - 1.0))
        frac[key] = (q0 + STEP - q_ss) / STEP
        infeasible[key] = int(res.meta["n_infeasible"])
        report_progress(progress, 0.2 + 0.4 * (n + 1))
    return E3Result(
        loop=loop,
        loop_ideal=ideal,
        dc_gain_db_without=dc_gain_db(systems["without"]),
        dc_gain_db_with=dc_gain_db(systems["with"]),
        predicted_db_without=predicted_dc_gain_db(loop, env_feedback=False),
        ideal_dc_gain_db_without=dc_gain_db(systems["without (ideal)"]),
        ideal_dc_gain_db_with=dc_gain_db(systems["with (ideal)"]),
        peak_db_without=pk_wo,
        peak_w_without=pw_wo,
        peak_db_with=pk_w,
        peak_w_with=pw_w,
        peak_db_ideal_with=pk_i,
        peak_w_ideal_with=pw_i,
        poles=poles,
        omega=omega,
        bode=bode,
        step_t=step_t,
        step_y=step_y,
        sim_t=sim_t,
        sim_q=sim_q,
        sim_q_ref=sim_ref,
        sim_q_lin=sim_lin,
        sim_error_fraction=frac,
        predicted_error_fraction=loop.Ke / (loop.Kp + loop.Ke),
        sim_infeasible=infeasible,
        design_rows=_design_rows(p, loop),
    )
