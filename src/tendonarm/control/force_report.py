"""What a run's log says about its interaction layer, in sentences for the user.

:func:`run_notes` explains clipped (infeasible) tension commands — when,
how many, how far from feasible, which limit and what to change — and
warns when an on-line estimate could not see the contact it was asked to
estimate, or when a force task never detected its contact.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["RunNotes", "estimator_notes", "force_task_notes", "infeasible_note", "run_notes"]


class RunNotes:
    """What :func:`run_notes` needs of a run, accumulated chunk by chunk.

    A streamed run (``tendonarm simulate``) keeps no log in memory: its sink
    adds every chunk here, so that its notes are those of the whole run.

    Parameters
    ----------
    params : SystemParams
        The run's parameters.
    """

    def __init__(self, params):
        self.params = params
        self.n_periods = 0
        self.n_bad = 0  # clipped tension commands
        self.t_bad = [math.inf, -math.inf]  # first and last
        self.n_nonfinite = 0
        self.above = [0, -math.inf]  # count, largest excess above f_max [N]
        self.below = [0, math.inf]  # count, most negative excess below f_min [N]
        self.updates = 0  # on-line estimator updates
        self.seen = 0  # periods in contact within the estimation window
        self.contact = False  # the force task detected its contact
        self.F_max = -math.inf  # largest contact force [N]

    def add(self, res) -> RunNotes:
        """Accumulate one stretch of a run.

        Parameters
        ----------
        res : SimulationResult
            The stretch (or the whole run): needs ``infeasible_excess`` [N], and
            as the controller is configured ``rls_updating``, ``F_n`` or
            ``tau_ext``, ``contact``.

        Returns
        -------
        RunNotes
            ``self``.
        """
        p, cp = self.params, self.params.controller
        t = np.asarray(res.time)
        self.n_periods += t.size
        e = np.asarray(res["infeasible_excess"], dtype=float).ravel()
        bad = e != 0.0
        if bad.any():
            self.n_bad += int(bad.sum())
            self.t_bad = [min(self.t_bad[0], t[bad][0]), max(self.t_bad[1], t[bad][-1])]
            e = e[bad]
            finite = np.isfinite(e)
            self.n_nonfinite += int((~finite).sum())
            above, below = e[finite & (e > 0)], e[finite & (e < 0)]
            if above.size:
                self.above = [self.above[0] + above.size, max(self.above[1], above.max())]
            if below.size:
                self.below = [self.below[0] + below.size, min(self.below[1], below.min())]
        if cp.env_compensation == "online":
            self.updates += int(np.count_nonzero(np.asarray(res["rls_updating"])))  # 2: a change
            task = p.environment.kind in ("wall", "object")
            contact = np.asarray(res["F_n"] if task else res["tau_ext"]).reshape(t.size, -1)
            seen = (np.abs(contact).max(axis=1) > 0.0) & (t >= cp.estimator_start)
            if cp.estimator_stop > 0.0:
                seen &= t < cp.estimator_stop
            self.seen += int(seen.sum())
        if p.force.enabled:
            self.contact |= bool((np.asarray(res["contact"]).ravel() > 0.5).any())
            F = np.asarray(res["F_n"]).ravel()
            if F.size:
                self.F_max = max(self.F_max, float(F.max()))
        return self

    def infeasible(self) -> str | None:
        """One sentence on the clipped tension commands, or None if there were none.

        Returns
        -------
        str or None
        """
        p, n = self.params, self.n_bad
        if n == 0:
            return None
        parts = [
            f"{n} infeasible tension commands ({100.0 * n / self.n_periods:.1f} % of the "
            f"periods, {self.t_bad[0]:.3f} s to {self.t_bad[1]:.3f} s), clipped to "
            f"[f_min, f_max] = [{p.f_min:g}, {p.f_max:g}] N so the joint torque or stiffness "
            "fell short there"
        ]
        if self.n_nonfinite:
            parts.append(
                f"{self.n_nonfinite} were not finite (a NaN or inf reached the allocation)"
            )
        if self.above[0]:
            parts.append(
                f"{self.above[0]} needed up to {self.above[1]:.3g} N above f_max: lower the "
                "commanded stiffness (controller.stiffness_ref), the joint or force reference, "
                "or raise motor.torque_limit (f_max = torque_limit / r_m) or controller.f_max"
            )
        if self.below[0]:
            parts.append(
                f"{self.below[0]} needed a tendon up to {-self.below[1]:.3g} N below f_min (it "
                "would have to push): raise the commanded stiffness (controller.stiffness_ref, "
                "more pretension) or lower the joint torque asked for (reference, "
                "force.reference)"
            )
        return "; ".join(parts)

    def estimator(self) -> list[str]:
        """Warnings about the on-line estimate (empty when it saw the contact).

        Returns
        -------
        list of str
        """
        p = self.params
        cp = p.controller
        if cp.env_compensation != "online" or self.updates > 0:
            return []
        task = p.environment.kind in ("wall", "object")
        unit = "N/m" if task else "Nm/rad"
        settle = 6.0 / cp.estimator_svf_cut
        if self.seen * cp.T > settle:
            why = (
                f"the arm was in contact for {self.seen * cp.T:.2f} s but conditional updating "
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
            f"the on-line estimate never updated: Ke_hat and De_hat stayed at their start "
            f"values {cp.Ke_hat:g} {unit} and {cp.De_hat:g}; {why}"
        ]

    def force_task(self) -> list[str]:
        """Warnings about the force task (empty when it detected its contact).

        Returns
        -------
        list of str
        """
        p = self.params
        if not p.force.enabled or self.contact:
            return []
        return [
            f"the force task never detected its contact: the force estimate stayed below "
            f"force.threshold = {p.force.threshold:g} N (largest contact force "
            f"{self.F_max:.3g} N); the force integral and a task-space on-line estimate did not "
            "run. Check controller.Ke_hat (the reference penetration is force.reference / "
            "Ke_hat) and the environment's position"
        ]

    def notes(self) -> list[str]:
        """Every note: infeasible commands, the on-line estimate, the force task.

        Returns
        -------
        list of str
        """
        note = self.infeasible()
        return ([] if note is None else [note]) + self.estimator() + self.force_task()


def infeasible_note(res) -> str | None:
    """One sentence on the clipped tension commands of ``res``, or None if there were none.

    Parameters
    ----------
    res : SimulationResult
        Needs the controller channel ``infeasible_excess`` [N] (signed: above
        ``f_max`` positive, below ``f_min`` negative).

    Returns
    -------
    str or None
    """
    return RunNotes(res.params).add(res).infeasible()


def estimator_notes(res) -> list[str]:
    """Warnings about the on-line estimate of ``res`` (empty when it saw the contact).

    Parameters
    ----------
    res : SimulationResult

    Returns
    -------
    list of str
    """
    return RunNotes(res.params).add(res).estimator()


def force_task_notes(res) -> list[str]:
    """Warnings about the force task of ``res`` (empty when it detected its contact).

    Parameters
    ----------
    res : SimulationResult

    Returns
    -------
    list of str
    """
    return RunNotes(res.params).add(res).force_task()


def run_notes(res) -> list[str]:
    """Every note on ``res``: infeasible commands, the on-line estimate, the force task.

    Parameters
    ----------
    res : SimulationResult

    Returns
    -------
    list of str
    """
    return RunNotes(res.params).add(res).notes()
