"""What a run's log says about its interaction layer, in sentences for the user.

:func:`run_notes` explains clipped (infeasible) tension commands — when,
how many, how far from feasible, which limit and what to change — and
warns when an on-line estimate could not see the contact it was asked to
estimate, or when a force task never detected its contact.
"""

from __future__ import annotations

import numpy as np

__all__ = ["estimator_notes", "force_task_notes", "infeasible_note", "run_notes"]


def infeasible_note(res) -> str | None:
    """One sentence on the clipped tension commands of ``res``, or None if there were none.

    Parameters
    ----------
    res : SimulationResult
        Needs the controller channel ``infeasible_excess`` [N] (signed: above
        ``f_max`` positive, below ``f_min`` negative).
    """
    p = res.params
    excess = np.asarray(res["infeasible_excess"], dtype=float).ravel()
    bad = excess != 0.0
    n = int(bad.sum())
    if n == 0:
        return None
    t = res.time[bad]
    e = excess[bad]
    finite = np.isfinite(e)
    parts = [
        f"{n} infeasible tension commands ({100.0 * n / excess.size:.1f} % of the periods, "
        f"{t[0]:.3f} s to {t[-1]:.3f} s), clipped to [f_min, f_max] = "
        f"[{p.f_min:g}, {p.f_max:g}] N so the joint torque or stiffness fell short there"
    ]
    if (~finite).any():
        parts.append(
            f"{int((~finite).sum())} were not finite (a NaN or inf reached the allocation)"
        )
    above = e[finite & (e > 0)]
    below = e[finite & (e < 0)]
    if above.size:
        parts.append(
            f"{above.size} needed up to {above.max():.3g} N above f_max: lower the commanded "
            "stiffness (controller.stiffness_ref), the joint or force reference, or raise "
            "motor.torque_limit (f_max = torque_limit / r_m) or controller.f_max"
        )
    if below.size:
        parts.append(
            f"{below.size} needed a tendon up to {-below.min():.3g} N below f_min (it would "
            "have to push): raise the commanded stiffness (controller.stiffness_ref, more "
            "pretension) or lower the joint torque asked for (reference, force.reference)"
        )
    return "; ".join(parts)


def estimator_notes(res) -> list[str]:
    """Warnings about the on-line estimate of ``res`` (empty when it saw the contact)."""
    p = res.params
    cp = p.controller
    if cp.env_compensation != "online":
        return []
    updates = int(np.count_nonzero(np.asarray(res["rls_updating"])))  # 2: after a change
    if updates > 0:
        return []
    task = p.environment.kind in ("wall", "object")
    unit = "N/m" if task else "Nm/rad"
    t = res.time
    contact = np.asarray(res["F_n"] if task else res["tau_ext"]).reshape(t.size, -1)
    seen = (np.abs(contact).max(axis=1) > 0.0) & (t >= cp.estimator_start)
    if cp.estimator_stop > 0.0:
        seen &= t < cp.estimator_stop
    settle = 6.0 / cp.estimator_svf_cut
    if seen.sum() * cp.T > settle:
        why = (
            f"the arm was in contact for {seen.sum() * cp.T:.2f} s but conditional updating "
            "(6.12) skipped every update: gamma^T P gamma stayed below 2 (1 - beta); raise "
            "controller.estimator_P0 (of the order of Ke^2: "
            + ("1e6 for 1000 N/m" if task else "1 for a few Nm/rad")
            + ") or the excitation"
        )
    else:
        why = (
            f"the arm was never in contact for longer than the filter's settling time "
            f"{settle:.2f} s within the estimation window; bring it into contact (reference, "
            f"force.reference) after controller.estimator_start = {cp.estimator_start:g} s"
        )
    return [
        f"the on-line estimate never updated: Ke_hat and De_hat stayed at their start values "
        f"{cp.Ke_hat:g} {unit} and {cp.De_hat:g}; {why}"
    ]


def force_task_notes(res) -> list[str]:
    """Warnings about the force task of ``res`` (empty when it detected its contact)."""
    p = res.params
    if not p.force.enabled:
        return []
    contact = np.asarray(res["contact"]).ravel() > 0.5
    if contact.any():
        return []
    F = np.asarray(res["F_n"]).ravel()
    return [
        f"the force task never detected its contact: the force estimate stayed below "
        f"force.threshold = {p.force.threshold:g} N (largest contact force {F.max():.3g} N); "
        "the force integral and a task-space on-line estimate did not run. Check "
        "controller.Ke_hat (the reference penetration is force.reference / Ke_hat) and "
        "the environment's position"
    ]


def run_notes(res) -> list[str]:
    """Every note on ``res``: infeasible commands, the on-line estimate, the force task."""
    out = []
    note = infeasible_note(res)
    if note is not None:
        out.append(note)
    return out + estimator_notes(res) + force_task_notes(res)
