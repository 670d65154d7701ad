"""E6's tables, figures and animation (the report's side of :mod:`tendonarm.experiments.e6`)."""

from __future__ import annotations

import numpy as np

from tendonarm.experiments._common import ArmMotion, Table, new_figure
from tendonarm.experiments.e6 import (
    CONTROLLERS,
    DE_TRUE,
    F_REF,
    KE_OFF,
    KE_TRUE,
    LABELS,
    MODEL_ERROR,
    T_END,
    WINDOW,
    E6Result,
)
from tendonarm.presets import make

__all__ = ["e6_animation", "e6_figures", "e6_tables"]

#: frames per second of the report's animation
FPS = 25


def e6_tables(r: E6Result) -> dict[str, Table]:
    """E6's tables: the force errors (DOB on, off, noisy), the impact, the mismatches.

    Parameters
    ----------
    r : E6Result

    Returns
    -------
    dict of str to Table
    """
    rows = []
    for k in CONTROLLERS:
        a, b, c = r.runs[k], r.runs_no_dob[k], r.noisy[k]
        rows.append(
            (
                LABELS[k], a.Ke_hat_final, a.force_error_percent, b.force_error_percent,
                c.force_error_percent, a.peak_force, a.settling_time, a.observer_rms_percent,
                c.observer_rms_percent, a.n_infeasible,
            )
        )  # fmt: skip
    a = r.limited
    rows.append(
        (
            LABELS["proposed_limited"], a.Ke_hat_final, a.force_error_percent, None, None,
            a.peak_force, a.settling_time, a.observer_rms_percent, None, a.n_infeasible,
        )
    )  # fmt: skip
    force = Table(
        "e6_force",
        f"E6: steady force error over {T_END - WINDOW:g}-{T_END:g} s, F_ref = {F_REF} N",
        (
            "controller", "Ke_hat at 8 s [N/m]", "error, DOB on [%]", "error, DOB off [%]",
            "error, noisy [%]", "impact peak F_n [N]", "settling [s]", "observer RMS [%]",
            "observer RMS, noisy [%]", "clipped tensions",
        ),
        tuple(rows),
        f"The object's Ke = {KE_TRUE:.2f} N/m, De = {DE_TRUE:.2f} N s/m. Noisy: the thesis's "
        "sp.noise = 1 (joint- and motor-encoder noise, force-sensor noise). Settling: from "
        "the contact until F_n stays within 5 % of its own steady value. The thesis gives "
        "these runs as figures only (figxy, figs, figF), no numbers.",
    )  # fmt: skip
    pred = r.predicted_force
    lin_err = r.linear_prediction_error()
    linear = Table(
        "e6_linear",
        "E6: steady force of old and conventional, simulated vs the position loop's statics",
        ("controller", "simulated [N]", "predicted [N]", "difference [%]"),
        tuple(
            (LABELS[k], r.runs[k].steady_force, pred[k], lin_err[k])
            for k in ("old", "conventional")
        ),
        "F = Ke (F_ref/Ke_hat + F_ref/Kn) / (1 + Ke/Kn), Kn the joint PD's stiffness along the "
        "surface normal at the contact pose (analysis.linear.predicted_press_force).",
    )
    cases = [("nominal", r.runs["proposed"])]
    cases += [(f"plant, seed {i}", p) for i, p in enumerate(r.plant_mismatch)]
    cases += [("controller's model", r.controller_error)]
    mis = Table(
        "e6_mismatch",
        f"E6: the proposed controller with the plant (sp.wm) or its own model off by "
        f"{MODEL_ERROR:.0%}",
        ("model", "force error [%]", "tension RMS error [N]", "observer RMS [%]"),
        tuple(
            (name, x.force_error_percent, x.tension_rms_error, x.observer_rms_percent)
            for name, x in cases
        ),
        "Tension error: RMS of f - f^d over every tendon from 0.5 s.",
    )
    return {"e6_force": force, "e6_linear": linear, "e6_mismatch": mis}


def _xy_figure(r: E6Result):
    fig, axes = new_figure(1, 2, figsize=(10.0, 4.4))
    for ax, runs, name in ((axes[0], r.runs, "DOB on"), (axes[1], r.runs_no_dob, "DOB off")):
        for k, x in runs.items():
            ax.plot(x.xy[:, 0], x.xy[:, 1], lw=1.2, label=LABELS[k])
        ax.axvline(r.surface_x, color="k", lw=1.5, label="object surface")
        ax.plot(*r.press_point, "kx", ms=8, label="press point")
        ax.set_xlabel("end point x [m]")
        ax.set_ylabel("end point y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"E6 (figxy): end-point path, {name}", fontsize="medium")
    axes[0].legend(loc="lower right", fontsize="small")
    return fig


def _stiffness_figure(r: E6Result):
    t = r.t
    fig, ax = new_figure(figsize=(9.0, 3.8))
    for k in ("proposed", "proposed_integral"):
        ax.plot(t, r.runs[k].Ke_hat, lw=1.2, label=f"K̂_e, {LABELS[k]}")
    ax.plot(t, r.noisy["proposed"].Ke_hat, lw=1.0, label="K̂_e, proposed, noisy")
    ax.axhline(KE_TRUE, color="k", ls="--", lw=1.0, label=f"object K_e = {KE_TRUE:.2f}")
    ax.axhline(KE_OFF, color="C3", ls=":", lw=1.2, label=f"off-line {KE_OFF:.2f}")
    ax.fill_between(t, 0.95 * KE_TRUE, 1.05 * KE_TRUE, color="k", alpha=0.08, lw=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("object stiffness [N/m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title("E6 (figs): on-line stiffness estimate (band ±5 %)", fontsize="medium")
    return fig


def _force_figure(r: E6Result):
    """figF: the whole force (the impact in view) and, inset, the steady band around F_ref."""
    t = r.t
    fig, axes = new_figure(3, 1, figsize=(9.0, 10.0), sharex=True)
    panels = ((r.runs, "DOB on"), (r.runs_no_dob, "DOB off"), (r.noisy, "DOB on, noisy"))
    for ax, (runs, name) in zip(axes, panels, strict=True):
        top = 1.08 * max(x.F_n.max() for x in runs.values())
        inset = ax.inset_axes([0.55, 0.42, 0.43, 0.42])
        for a in (ax, inset):
            a.plot(t, runs["proposed"].F_ref, "k--", lw=1.0, label="F_ref (pre-filtered)")
            for k, x in runs.items():
                a.plot(t, x.F_n, lw=1.0, label=LABELS[k])
            a.plot(
                t, runs["proposed"].F_n_hat, lw=0.8, color="C7", alpha=0.7,
                label="observer F̂_n (proposed)",
            )  # fmt: skip
            a.grid(True, alpha=0.3)
        inset.set_xlim(T_END - WINDOW - 1.0, T_END)
        inset.set_ylim(0.75 * F_REF, 1.1 * F_REF)
        inset.set_title("steady (zoom)", fontsize="x-small")
        inset.tick_params(labelsize="x-small")
        ax.axhline(1.5 * F_REF, color="k", lw=0.6, ls=":")
        ax.set_ylim(-0.3, top)
        ax.set_ylabel("contact force F_n [N]")
        ax.set_title(f"E6 (figF): contact force, whole impact, {name}", fontsize="medium")
    axes[0].legend(loc="upper left", fontsize="x-small", ncols=2)
    axes[-1].set_xlabel("time [s]")
    return fig


def _impact_figure(r: E6Result):
    t = r.t
    direct, guarded = r.runs["proposed"], r.limited
    fig, axes = new_figure(1, 2, figsize=(10.0, 3.8))
    for x, label in ((direct, "direct approach (the thesis's)"), (guarded, "guarded approach")):
        axes[0].plot(t, x.F_n, lw=1.1, label=f"{label}: peak {x.peak_force:.2f} N")
        axes[1].plot(x.xy[:, 0], x.xy[:, 1], lw=1.1, label=label)
    axes[0].axhline(1.5 * F_REF, color="k", ls=":", lw=1.0, label="1.5 F_ref")
    axes[0].axhline(F_REF, color="k", ls="--", lw=0.8)
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("contact force F_n [N]")
    axes[0].legend(fontsize="small")
    axes[0].set_title("E6: the impact, proposed controller", fontsize="medium")
    axes[1].axvline(r.surface_x, color="k", lw=1.5)
    axes[1].set_xlim(r.surface_x - 0.06, r.surface_x + 0.05)
    axes[1].set_xlabel("end point x [m]")
    axes[1].set_ylabel("end point y [m]")
    axes[1].set_title("end point near the surface", fontsize="medium")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def e6_figures(r: E6Result) -> dict:
    """E6's figures: figxy, figs, figF (the whole impact) and the approaches compared.

    Parameters
    ----------
    r : E6Result

    Returns
    -------
    dict of str to matplotlib.figure.Figure
    """
    return {
        "fig_e6_xy": _xy_figure(r),
        "fig_e6_stiffness": _stiffness_figure(r),
        "fig_e6_force": _force_figure(r),
        "fig_e6_impact": _impact_figure(r),
    }


def e6_animation(r: E6Result, key: str = "proposed") -> ArmMotion:
    """The arm pressing the object under ``key`` (a run of ``r.runs``), at FPS frames a second.

    Parameters
    ----------
    r : E6Result
    key : str

    Returns
    -------
    ArmMotion
    """
    x = r.runs[key]
    T = float(r.t[1] - r.t[0])
    k = np.arange(0, r.t.size, max(1, round(1.0 / (FPS * T))))
    p = make("arm2x6", **{"environment.kind": "object"})
    env = p.environment
    return ArmMotion(
        title=f"E6: {LABELS[key]} pressing the object with {F_REF} N",
        t=r.t[k],
        q=x.q[k],
        length=tuple(p.arm.length),
        Jj=p.Jj,
        tension=x.f[k],
        f_max=float(r.f_limits[1]),
        force=x.F_n[k],
        surface=(*env.wall_point, *env.wall_normal),
    )
