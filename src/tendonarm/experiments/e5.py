"""E5 (thesis 6.2.5, Figures 6.9-6.14): on-line identification inside the loop.

15 s on the one-joint arm pressing an environment that is *not* the off-line
estimate: the truth is the thesis's on-line result (Ke = 3.4490 Nm/rad,
De = 3.6120 Nm s/rad), the off-line estimate the controller starts from is
Table 5.2's (3.7819, 3.8482). Three runs share the scenario:

- none: no feedback of tau_env;
- conventional: the off-line values are kept all the time (``"fixed"``);
- proposed: off-line values for 0-0.5 s, on-line RLS for 0.5-10 s (Lagged
  Fibonacci torque excitation in that window), the estimate frozen from 10 s
  (``"online"``).

The tracking error is compared over 10-15 s. The arm rests on the obstacle at
the start (q0 = q_c = 0.2 rad) and the reference presses with a slow sine,
q^d = 0.27 + 0.05 sin(2 pi (t - 0.5)/6) rad, always into the environment.

The RLS runs on the controller's continuous-time SVF regression
``tau_f = Ke (q - q_c)_f + De (s q)_f`` (docs/design.md, section 5.2: the thesis's
discrete inverted model is badly conditioned at 1 kHz). Its parameters are
Ke and De themselves, so the thesis's P0 = 1e-3 I (for its a0, b0) would be a
prior so strong that gamma^T P gamma stays below 2(1 - beta) and the
conditional update (6.12) never fires; P0 = 1 I is used, with the thesis's
beta = 0.9999 (Tf = 10 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.analysis.metrics import relative_error, rms_error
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
from tendonarm.model.params import SystemParams
from tendonarm.presets import make
from tendonarm.sim import simulate

__all__ = ["MODES", "E5Result", "e5_params", "run_e5"]

KE_TRUE, DE_TRUE = 3.4490, 3.6120  # the thesis's on-line result (6.2.5), our truth
KE_OFF, DE_OFF = 3.7819, 3.8482  # Table 5.2, the off-line estimate
SEED_ONLINE = (3.4490, 3.6120)
T_START, T_STOP, T_END = 0.5, 10.0, 15.0
P0 = 1.0
TF = 10.0
EXCITATION_STD = 0.05  # [Nm]
MODES = {"none": "off", "conventional": "fixed", "proposed": "online"}
LABELS = {
    "none": "no compensation",
    "conventional": "conventional (off-line values kept)",
    "proposed": "proposed (on-line RLS)",
}


def e5_params(mode: str) -> SystemParams:
    """The E5 scenario with ``controller.env_compensation = MODES[mode]``."""
    q_c = 0.2
    return make(
        "arm1x2",
        **{
            "environment.Ke": KE_TRUE,
            "environment.De": DE_TRUE,
            "environment.q_c": q_c,
            "arm.q0": (q_c,),
            "reference.kind": "sine",
            "reference.offset": (0.07,),
            "reference.amplitude": (0.05,),
            "reference.period": 6.0,
            "reference.start": T_START,
            "reference.excitation_std": EXCITATION_STD,
            "reference.excitation_generator": "lfg",
            "reference.excitation_start": T_START,
            "reference.excitation_stop": T_STOP,
            "controller.env_compensation": MODES[mode],
            "controller.Ke_hat": KE_OFF,
            "controller.De_hat": DE_OFF,
            "controller.estimator_P0": P0,
            "controller.estimator_Tf": TF,
            "controller.estimator_start": T_START,
            "controller.estimator_stop": T_STOP,
            "duration": T_END,
        },
    )


@dataclass(frozen=True, eq=False)
class E5Result(ExperimentResult):
    """The three runs of E5.

    Attributes
    ----------
    Ke_final, De_final : float
        The on-line estimate frozen at t = 10 s.
    rms_error : dict of str to float
        RMS of q - q^d over 10-15 s of each run [rad].
    estimate_error_at_stop : tuple of float
        Relative errors of (Ke, De) at 10 s [-].
    time_within_2pct : float or None
        First time from which both estimates stay within 2 % of the truth [s].
    updates, skipped : int
        RLS updates made and skipped by the conditional test (6.12).
    infeasible : dict of str to int
        Run -> clipped tension commands.
    t : ndarray, shape (n_steps,)
        Time [s].
    q, q_ref : dict of str to ndarray
        Run -> joint angle and its reference [rad].
    tau_meas, tau_hat : dict of str to ndarray
        Run -> measured and estimated environment torque [Nm].
    Ke_hat, De_hat : ndarray, shape (n_steps,)
        The proposed run's estimates [Nm/rad], [Nm s/rad].
    repeat_rms : tuple of dict of str to float
        For each further seed of noise and excitation, ``rms_error`` of each run [rad].
    repeat_final : tuple of (float, float)
        For each further seed, the proposed run's (Ke, De) at 10 s.
    """

    Ke_final: float
    De_final: float
    rms_error: dict[str, float]
    estimate_error_at_stop: tuple[float, float]
    time_within_2pct: float | None
    updates: int
    skipped: int
    infeasible: dict[str, int]
    t: np.ndarray = field(repr=False)
    q: dict[str, np.ndarray] = field(repr=False)
    q_ref: dict[str, np.ndarray] = field(repr=False)
    tau_meas: dict[str, np.ndarray] = field(repr=False)
    tau_hat: dict[str, np.ndarray] = field(repr=False)
    Ke_hat: np.ndarray = field(repr=False)
    De_hat: np.ndarray = field(repr=False)
    repeat_rms: tuple[dict[str, float], ...] = ()
    repeat_final: tuple[tuple[float, float], ...] = ()

    id = "E5"
    title = "On-line identification: conventional vs proposed compensation"
    thesis_ref = "section 6.2.5, Figures 6.9-6.14"

    def to_dict(self) -> dict[str, Any]:
        return {
            "Ke_final": self.Ke_final,
            "De_final": self.De_final,
            "rms_error_none": self.rms_error["none"],
            "rms_error_conventional": self.rms_error["conventional"],
            "rms_error_proposed": self.rms_error["proposed"],
            "truth": {"Ke": KE_TRUE, "De": DE_TRUE},
            "offline_estimate": {"Ke": KE_OFF, "De": DE_OFF},
            "thesis_online": {"Ke": SEED_ONLINE[0], "De": SEED_ONLINE[1]},
            "relative_error_Ke_at_10s": self.estimate_error_at_stop[0],
            "relative_error_De_at_10s": self.estimate_error_at_stop[1],
            "time_within_2_percent_s": self.time_within_2pct,
            "rls_updates": self.updates,
            "rls_skipped": self.skipped,
            "n_infeasible": dict(self.infeasible),
            "rms_window_s": [T_STOP, T_END],
            "estimator": {"P0": P0, "Tf": TF, "beta": float(np.exp(-0.001 / TF))},
            **({"repeats": self._repeats_dict()} if self.repeat_rms else {}),
        }

    def _all_rms(self) -> list[dict[str, float]]:
        return [self.rms_error, *self.repeat_rms]

    def _all_final(self) -> list[tuple[float, float]]:
        return [(self.Ke_final, self.De_final), *self.repeat_final]

    def _worst_estimate(self) -> float:
        return max(
            max(relative_error(k, KE_TRUE), relative_error(d, DE_TRUE))
            for k, d in self._all_final()
        )

    def _ordering_count(self) -> int:
        return sum(e["proposed"] < e["conventional"] < e["none"] for e in self._all_rms())

    def _repeats_dict(self) -> dict[str, Any]:
        runs = self._all_rms()
        return {
            "n_seeds": len(runs),
            "ordering_holds": self._ordering_count(),
            "rms_error": {k: spread(e[k] for e in runs) for k in MODES},
            "Ke_final": spread(k for k, _ in self._all_final()),
            "De_final": spread(d for _, d in self._all_final()),
            "max_relative_estimate_error": self._worst_estimate(),
        }

    def tables(self) -> dict[str, Table]:
        est = Table(
            "table_6_2_5",
            "Section 6.2.5: environment parameters identified on-line (frozen at 10 s)",
            (
                "",
                "truth (simulated)",
                "off-line start",
                "ours on-line",
                "error [%]",
                "thesis on-line",
            ),
            (
                (
                    "K_e [Nm/rad]",
                    KE_TRUE,
                    KE_OFF,
                    self.Ke_final,
                    100 * self.estimate_error_at_stop[0],
                    SEED_ONLINE[0],
                ),
                (
                    "D_e [Nm s/rad]",
                    DE_TRUE,
                    DE_OFF,
                    self.De_final,
                    100 * self.estimate_error_at_stop[1],
                    SEED_ONLINE[1],
                ),
            ),
            "The thesis's on-line values are our simulated truth, so 'ours' should reproduce "
            "them; the thesis had no ground truth.",
        )
        trk = Table(
            "e5_tracking",
            f"E5 (Fig. 6.11-6.12): RMS tracking error over {T_STOP:g}-{T_END:g} s",
            ("run", "RMS q − q^d [rad]", "vs none", "clipped tension commands"),
            tuple(
                (
                    LABELS[k],
                    self.rms_error[k],
                    self.rms_error[k] / self.rms_error["none"],
                    self.infeasible[k],
                )
                for k in MODES
            ),
            "The thesis shows the two runs as figures only (less oscillation with the proposed "
            "method), no numbers.",
        )
        return {"table_6_2_5": est, "e5_tracking": trk}

    def _phases(self, ax):
        ax.axvspan(0.0, T_START, color="C7", alpha=0.15, lw=0)
        ax.axvspan(T_STOP, T_END, color="C2", alpha=0.08, lw=0)

    def figures(self):
        out = {}
        t = self.t
        fig, ax = new_figure(figsize=(9.0, 3.8))
        self._phases(ax)
        ax.plot(t, self.q_ref["proposed"], "k--", lw=1.0, label="reference q^d")
        ax.plot(t, self.q["proposed"], lw=1.0, label="joint angle q (proposed)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("joint angle [rad]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        ax.set_title(
            "E5 (Fig. 6.9): joint position; grey 0-0.5 s off-line values, "
            "0.5-10 s on-line RLS, green 10-15 s frozen",
            fontsize="medium",
        )
        out["fig_6_9_joint_position"] = fig

        fig, axes = new_figure(2, 1, figsize=(9.0, 5.4), sharex=True)
        for ax, est, truth, off, name, unit in (
            (axes[0], self.De_hat, DE_TRUE, DE_OFF, "D_e", "Nm s/rad"),
            (axes[1], self.Ke_hat, KE_TRUE, KE_OFF, "K_e", "Nm/rad"),
        ):
            self._phases(ax)
            ax.plot(t, est, lw=1.3, label=f"on-line estimate {name}")
            ax.axhline(truth, color="k", ls="--", lw=1.0, label=f"truth {truth}")
            ax.axhline(off, color="C3", ls=":", lw=1.2, label=f"off-line {off}")
            ax.fill_between(
                t, 0.98 * truth, 1.02 * truth, color="k", alpha=0.08, lw=0, label="±2 %"
            )
            ax.set_ylabel(f"{name} [{unit}]")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize="small", ncols=2)
        axes[1].set_xlabel("time [s]")
        axes[0].set_title("E5 (Fig. 6.10): D_e and K_e estimated on-line")
        out["fig_6_10_estimates"] = fig

        fig, axes = new_figure(1, 3, figsize=(13.0, 3.8), sharey=True)
        m = t >= T_STOP
        for ax, key in zip(axes, ("none", "conventional", "proposed"), strict=True):
            ax.plot(t[m], self.q_ref[key][m], "k--", lw=1.0, label="reference q^d")
            ax.plot(t[m], self.q[key][m], lw=1.2, label="joint angle q")
            ax.set_title(
                f"{LABELS[key]}\nRMS error {self.rms_error[key]:.4f} rad", fontsize="medium"
            )
            ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower right", fontsize="small")
        axes[0].set_ylabel("joint angle [rad]")
        fig.suptitle("E5 (Fig. 6.11, 6.12): tracking over 10-15 s")
        out["fig_6_11_6_12_tracking"] = fig

        fig, axes = new_figure(2, 1, figsize=(9.0, 5.4), sharex=True, sharey=True)
        axes[0].plot(
            t, self.tau_meas["proposed"], lw=0.5, color="C1", label="measured τ_ext (force sensor)"
        )
        axes[1].plot(
            t,
            self.tau_hat["proposed"],
            lw=0.8,
            color="C0",
            label="estimated K̂_e (q − q_c) + D̂_e dq̂",
        )
        axes[1].plot(
            t,
            self.tau_meas["proposed"],
            lw=0.4,
            color="C1",
            alpha=0.35,
            label="measured (for comparison)",
        )
        for ax in axes:
            self._phases(ax)
            ax.set_ylabel("external torque [Nm]")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize="small")
        axes[1].set_xlabel("time [s]")
        axes[0].set_title(
            "E5 (Fig. 6.13, 6.14): measured and estimated external torque (proposed run)"
        )
        out["fig_6_13_6_14_torque"] = fig
        return out

    def summary(self) -> str:
        e = self.rms_error
        ek, ed = self.estimate_error_at_stop
        order = e["proposed"] < e["conventional"] < e["none"]
        when = (
            "never"
            if self.time_within_2pct is None
            else f"from t = {self.time_within_2pct:.2f} s on"
        )
        text = " ".join(
            [
                f"Starting from the off-line estimate ({KE_OFF}, {DE_OFF}), the on-line RLS",
                f"reaches Ke = {self.Ke_final:.4f} Nm/rad and De = {self.De_final:.4f} Nm s/rad",
                f"by 10 s ({100 * ek:.2f} % and {100 * ed:.2f} % from the truth",
                f"{KE_TRUE}/{DE_TRUE}, the thesis's own on-line values), within 2 % {when}.",
                f"Over 10-15 s the RMS tracking error is {e['proposed']:.4f} rad with the",
                f"proposed method, {e['conventional']:.4f} rad with the conventional one and",
                f"{e['none']:.4f} rad without compensation"
                + (
                    ": proposed < conventional < none, as the thesis's Figures 6.11-6.12 show."
                    if order
                    else "; the thesis's ordering is not reproduced."
                ),
                "The conventional run over-compensates the softer environment (Ke_hat is",
                f"{100 * (KE_OFF / KE_TRUE - 1):.0f} % too stiff): the residual Ke − Ke_hat =",
                f"{KE_TRUE - KE_OFF:.3f} Nm/rad acts as a negative spring against the PD's",
                "Kp = 1.18 Nm/rad, and De − De_hat removes damping, so the joint overshoots the",
                "swing of the reference. The estimated torque follows the measured one once the",
                "estimate has converged.",
            ]
        )
        return text + self._repeat_sentence()

    def _repeat_sentence(self) -> str:
        if not self.repeat_rms:
            return ""
        runs = self._all_rms()
        means = {k: spread(e[k] for e in runs)["mean"] for k in MODES}
        return (
            f" Over {len(runs)} seeds of the sensor noise and the excitation the ordering holds "
            f"{self._ordering_count()} times (mean RMS {means['proposed']:.4f}, "
            f"{means['conventional']:.4f}, {means['none']:.4f} rad) and the largest estimate "
            f"error at 10 s is {100 * self._worst_estimate():.2f} %."
        )

    def checks(self) -> dict[str, bool]:
        e = self.rms_error
        ordered = e["proposed"] < e["conventional"] < e["none"]
        out = {
            "RMS error proposed < conventional < none": ordered,
            "on-line estimates within 2 % of the truth by t = 10 s": max(
                self.estimate_error_at_stop
            )
            < 0.02,
        }
        if self.repeat_rms:
            n = len(self._all_rms())
            out[f"ordering and 2 % hold for each of {n} noise and excitation seeds"] = (
                self._ordering_count() == n and self._worst_estimate() < 0.02
            )
        return out


def _within_since(t, Ke, De, tol=0.02):
    ok = (np.abs(Ke / KE_TRUE - 1) < tol) & (np.abs(De / DE_TRUE - 1) < tol)
    m = t < T_STOP
    ok, tt = ok[m], t[m]
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(tt[0]) if bad.size == 0 else float(tt[bad[-1] + 1])


def _run_modes(seed: int):
    """The three runs with noise and excitation seeded by ``seed``."""
    out = {}
    for key in MODES:
        p = e5_params(key).replace(seed=seed)
        out[key] = simulate(p, rng=seed)
    return out


def _rms(res) -> float:
    w = res.window(T_STOP, T_END)
    return rms_error(w["q"], w["q_ref"])


def _final(res) -> tuple[float, float]:
    t = res.time
    i_stop = int(np.searchsorted(t, T_STOP)) - 1
    return float(res["Ke_hat"][i_stop]), float(res["De_hat"][i_stop])


def run_e5(quick: bool = False, rng: Any = None, progress: Progress | None = None) -> E5Result:
    """Run none, conventional and proposed (15 s each).

    Parameters
    ----------
    quick : bool
        No repetition over further seeds (the main runs are the same).
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise and the excitation, the same for the three runs.
    progress : callable, optional
        Called with the completed fraction.

    Returns
    -------
    E5Result

    See Also
    --------
    tendonarm.simulate : The runs.
    tendonarm.RecursiveLeastSquares : The estimator, off-line.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 6.2.5, Figures 6.9-6.14.
    .. [2] K. J. Åström and B. Wittenmark, *Adaptive Control*, 2nd ed. Addison-Wesley, 1995
       (forgetting, wind-up and conditional updating).
    """
    seed = seed_int(rng)
    n_rep = 0 if quick else N_REPEATS
    runs = _run_modes(seed)
    report_progress(progress, 1.0 / (1 + n_rep))
    repeat_rms, repeat_final = [], []
    for r in range(n_rep):
        more = _run_modes(seed + 1 + r)
        repeat_rms.append({k: _rms(v) for k, v in more.items()})
        repeat_final.append(_final(more["proposed"]))
        report_progress(progress, (2 + r) / (1 + n_rep))
    res = runs["proposed"]
    t = res.time
    Ke_hat = res["Ke_hat"].ravel()
    De_hat = res["De_hat"].ravel()
    Ke_f, De_f = _final(res)
    updating = res["rls_updating"].ravel()
    active = (t >= T_START) & (t < T_STOP)
    return E5Result(
        Ke_final=Ke_f,
        De_final=De_f,
        rms_error={k: _rms(v) for k, v in runs.items()},
        estimate_error_at_stop=(relative_error(Ke_f, KE_TRUE), relative_error(De_f, DE_TRUE)),
        time_within_2pct=_within_since(t, Ke_hat, De_hat),
        updates=int(updating[active].sum()),
        skipped=int((1 - updating[active]).sum()),
        infeasible={k: int(v.meta["n_infeasible"]) for k, v in runs.items()},
        t=t,
        q={k: v["q"].ravel() for k, v in runs.items()},
        q_ref={k: v["q_ref"].ravel() for k, v in runs.items()},
        tau_meas={k: v["tau_ext_meas"].ravel() for k, v in runs.items()},
        tau_hat={k: v["tau_env_hat"].ravel() for k, v in runs.items()},
        Ke_hat=Ke_hat,
        De_hat=De_hat,
        repeat_rms=tuple(repeat_rms),
        repeat_final=tuple(repeat_final),
    )
