"""Several trials of one material fitted together.

:func:`fit_runs` takes the contact samples of several runs (each with its own
segmentation, so its own sensor offset, removed before), and

- fits each run alone (``runs``);
- fits one set of material parameters to all of them (``shared``), every
  segment of every run keeping its own surface angle;
- refits the shared set leaving each run out in turn (``spread``: per parameter
  the range of the leave-one-run-out estimates, and their standard deviation
  times ``sqrt(R - 1)``, the jackknife standard error of Quenouille/Tukey);
- compares the runs at a common penetration ``delta_ref``: each run refitted
  with the shared law's shape held and only its amplitude free
  (:data:`AMPLITUDE`: k and lambda of ``hcu``, k and k_m of ``sls``; a run
  alone does not determine the shape, measured on the TU/e foam, but it does
  determine how stiff it is), its secant stiffness of the loading branch at
  ``delta_ref`` (:meth:`~tendonarm.ident.materials.fit.MaterialFit.stiffness`,
  with its sandwich sd), their max/min ratio, and Cochran's Q test of homogeneity
  (Cochran 1954: ``Q = sum w_i (K_i - K_w)^2``, ``w_i = 1/sd_i^2``, chi-square
  with ``R - 1`` degrees of freedom under one common stiffness). For ``zhc`` the
  amplitude is k and k_m; its shape (n, tau_r) and the sensor's inertia J_s are shared.

``consistency`` is a verdict of ``identify``'s form: "good: same material" when Q
does not reject at 5 % and the ratio is at most :data:`SAME_MATERIAL_RATIO`; otherwise
"poor: not the same material, <reasons>" (``verdict_code`` "not_same_material").
The default ``delta_ref`` is the median penetration of the shared fit
over all contact samples that push.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.contact_models import ContactData
from tendonarm.ident.materials.fit import MaterialFit, fit_material

__all__ = [
    "AMPLITUDE",
    "SAME_MATERIAL_RATIO",
    "JointFit",
    "fit_runs",
    "identify_runs",
    "join_runs",
]

#: The parameters each run keeps free when its stiffness is compared under the shared shape.
AMPLITUDE = {"hcu": ("k", "lambda"), "sls": ("k", "k_m"), "zhc": ("k", "k_m"), "kv": ("Ke", "De")}

#: Largest max/min ratio of the runs' stiffness at the common penetration for one material.
SAME_MATERIAL_RATIO = 1.5


@dataclass(frozen=True, eq=False)
class JointFit:
    """Several runs of one material (module docstring).

    Attributes
    ----------
    model : str
    names : list of str
        The runs' names.
    runs : list of MaterialFit
        Each run fitted alone.
    scaled : list of MaterialFit
        Each run under the shared shape, its amplitude (:data:`AMPLITUDE`) free.
    shared : MaterialFit
        All runs together.
    loro : list of MaterialFit
        The shared fit without run i.
    delta_ref : float
        The common penetration [rad].
    stiffness : list of (float, float)
        Each run's secant stiffness at ``delta_ref`` and its sd [Nm/rad].
    spread : dict
        Per parameter (and "K_ref"): {"min", "max", "jackknife_std"} of the
        leave-one-run-out estimates.
    consistency : dict
        {"verdict", "test", "Q", "dof", "p_value", "ratio"}.
    """

    model: str
    names: list
    runs: list
    scaled: list
    shared: MaterialFit
    loro: list
    delta_ref: float
    stiffness: list
    spread: dict
    consistency: dict = field(default_factory=dict)

    @property
    def good(self) -> bool:
        """True when the runs are consistent with one material."""
        return self.consistency.get("verdict_code") == "good"

    def summary(self, unit: str = "Nm/rad") -> str:
        """A few human-readable lines: each run, the shared fit, the spread, the verdict.

        Parameters
        ----------
        unit : str
            Unit of a stiffness.

        Returns
        -------
        str
        """
        d = self.delta_ref
        lines = [f"runs        {len(self.runs)}, model {self.model}, each with its own contact "
                 f"angles and sensor offset; K = secant stiffness at {d:.4g} rad"]  # fmt: skip
        for name, f, g, (k, s) in zip(self.names, self.runs, self.scaled, self.stiffness,
                                      strict=True):  # fmt: skip
            und = f", undetermined alone: {', '.join(f.undetermined)}" if f.undetermined else ""
            lines.append(f"run         {name}: fit {f.fit_percent:.1f} % ({len(f.q_c_segments)} "
                         f"segments), K {k:.4g} +- {s:.3g} {unit} under the shared shape "
                         f"(fit {g.fit_percent:.1f} %){und}")  # fmt: skip
        sh = self.shared
        parts = [f"{n} {v:.4g} [{sh.intervals[n][0]:.4g}, {sh.intervals[n][1]:.4g}]"
                 for n, v in sh.params.items()]  # fmt: skip
        lines.append(
            f"shared      {', '.join(parts)} (95 %, {sh.interval_method}); "
            f"fit {sh.fit_percent:.1f} %; K {sh.stiffness(d)[0]:.4g} {unit}"
        )
        for u in sh.undetermined:
            lines.append(f"undetermined {u}")
        spread = [f"{n} {v['min']:.4g} to {v['max']:.4g} (jackknife sd {v['jackknife_std']:.3g})"
                  for n, v in self.spread.items()]  # fmt: skip
        lines.append(f"spread      leave one run out: {'; '.join(spread)}")
        c = self.consistency
        lines.append(f"consistency {c['verdict']} (max/min {c['ratio']:.2f}; test: {c['test']})")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``runs``, ``shared``, ``spread``, ``consistency``."""
        runs = []
        for name, f, g, (k, s) in zip(self.names, self.runs, self.scaled, self.stiffness,
                                      strict=True):  # fmt: skip
            runs.append({"run": name, **f.to_dict(), "K_ref": k, "K_ref_std": s,
                         "K_ref_alone": f.stiffness(self.delta_ref)[0],
                         "scaled_fit_percent": g.fit_percent})  # fmt: skip
        return {
            "model": self.model,
            "delta_ref": self.delta_ref,
            "runs": runs,
            "shared": {**self.shared.to_dict(), "K_ref": self.shared.stiffness(self.delta_ref)[0]},
            "spread": self.spread,
            "consistency": self.consistency,
        }


def join_runs(datas: list) -> tuple[ContactData, list[np.ndarray]]:
    """One ContactData of several runs (segments renumbered), and each run's segment numbers.

    Parameters
    ----------
    datas : list of ContactData

    Returns
    -------
    joined : ContactData
    owners : list of ndarray of int
        The joined segment numbers of each run.
    """
    sid, owners, first = [], [], 0
    t, t0 = [], 0.0
    for d in datas:
        sid.append(np.asarray(d.sid) + first)
        owners.append(np.arange(first, first + d.n_seg))
        first += d.n_seg
        t.append(d.t - d.t[0] + t0)
        t0 = t[-1][-1] + 1.0
    cat = np.concatenate
    joined = ContactData(cat(t), cat([d.q for d in datas]), cat([d.dq for d in datas]),
                         cat([d.y for d in datas]), cat(sid), first)  # fmt: skip
    return joined, owners


def _run_of_segment(datas: list) -> np.ndarray:
    """The run of each segment of :func:`join_runs` (a law with the sensor's inertia refits
    each run's sensor offset); empty (none refitted) when a run is one continuous contact,
    as :func:`~tendonarm.ident.materials.fit.fit_material` does for one run."""
    if any(d.n_seg < 2 for d in datas):
        return np.zeros(0, np.int64)
    return np.concatenate([np.full(d.n_seg, i, np.int64) for i, d in enumerate(datas)])


def _cochran(values: np.ndarray, stds: np.ndarray) -> tuple[float, int, float]:
    from scipy.stats import chi2

    ok = np.isfinite(stds) & (stds > 0)
    w = 1.0 / stds[ok] ** 2
    k = values[ok]
    if k.size < 2:
        return math.nan, 0, math.nan
    mean = float(np.sum(w * k) / np.sum(w))
    Q = float(np.sum(w * (k - mean) ** 2))
    return Q, int(k.size - 1), float(chi2.sf(Q, k.size - 1))


def _consistency(Q, dof, p, ratio, delta_ref) -> dict:
    """The consistency verdict, in the form of ``identify``'s: ``verdict`` ("good: same
    material" or "poor: not the same material, ..."), ``verdict_code``, the reasons."""
    from tendonarm.ident.diagnostics.verdict import VerdictCode

    why = []
    if not (math.isfinite(p) and p >= 0.05):
        why.append(f"Cochran's Q = {Q:.3g} on {dof} dof rejects one stiffness (p = {p:.2g})")
    if ratio > SAME_MATERIAL_RATIO:
        why.append(f"the stiffness at {delta_ref:.3g} rad varies {ratio:.2f}x across runs "
                   f"(more than {SAME_MATERIAL_RATIO:g}x)")  # fmt: skip
    out = {
        "verdict": "good: same material" if not why
                   else "poor: not the same material, " + "; ".join(why),
        "verdict_code": (VerdictCode.GOOD if not why else VerdictCode.NOT_SAME_MATERIAL).value,
        "test": "Cochran's Q (1954) on each run's secant stiffness at delta_ref under the "
                "shared shape (sandwich sds), at 5 %, "
                f"and max/min <= {SAME_MATERIAL_RATIO:g}",
        "Q": Q, "dof": dof, "p_value": p, "ratio": ratio,
    }  # fmt: skip
    if why:
        out["verdict_reasons"] = why
        out["verdict_reason_codes"] = [VerdictCode.NOT_SAME_MATERIAL.value] * len(why)
    return out


def fit_runs(
    datas: list, model: str, *, names: list | None = None, T: float | None = None,
    delta_ref: float | None = None, pulling: bool = False,
) -> JointFit:  # fmt: skip
    """Fit one hysteretic law to several runs of a material (module docstring).

    Parameters
    ----------
    datas : list of ContactData
        Each run's contact samples (offset-corrected torque [Nm], angle [rad]).
    model : {"sls", "hcu", "zhc", "kv"}
    names : list of str, optional
        The runs' names (default "run1", ...).
    T : float, optional
        Sample time [s] (default the first run's median step).
    delta_ref : float, optional
        Common penetration [rad] (default: module docstring).
    pulling : bool
        The law may pull while in contact (``fit_material(pulling=True)``).

    Returns
    -------
    JointFit
    """
    R = len(datas)
    names = list(names) if names is not None else [f"run{i + 1}" for i in range(R)]
    T = float(np.median(np.diff(datas[0].t))) if T is None else float(T)
    runs = [fit_material(d, model, T=T, pulling=pulling) for d in datas]
    joined, owners = join_runs(datas)
    q_c0 = np.concatenate([f.q_c_segments for f in runs])
    starts = tuple(tuple(f.theta[: len(f.params)]) for f in runs)
    shared = fit_material(joined, model, T=T, q_c0=q_c0, starts=starts,
                          offset_groups=_run_of_segment(datas), pulling=pulling)  # fmt: skip
    if delta_ref is None:
        pen = joined.q - np.asarray(shared.q_c_segments)[joined.sid]
        delta_ref = float(np.median(pen[(pen > 0) & (shared.yhat > 0)]))
    start = (tuple(shared.theta[: len(shared.params)]),)
    loro = []
    for i in range(R):
        rest = [d for j, d in enumerate(datas) if j != i]
        qc = np.concatenate([shared.q_c_segments[int(o[0]) : int(o[-1]) + 1]
                             for j, o in enumerate(owners) if j != i])  # fmt: skip
        loro.append(fit_material(join_runs(rest)[0], model, T=T, q_c0=qc, starts=start,
                                 offset_groups=_run_of_segment(rest),
                                 pulling=pulling))  # fmt: skip
    # under the shared shape each run's offset stays the shared fit's: refitted beside the
    # amplitude it trades with it (TU/e foam c under zhc: K 1.49 +- 5.3 Nm/rad)
    offsets = shared.torque_offsets or [0.0] * R
    scaled = [
        fit_material(replace(d, y=d.y - b), model, T=T, fixed=shared.params,
                     free=AMPLITUDE[model], q_c0=shared.q_c_segments[int(o[0]) : int(o[-1]) + 1],
                     pulling=pulling, offset_groups=())
        for d, o, b in zip(datas, owners, offsets, strict=True)
    ]  # fmt: skip
    stiffness = [f.stiffness(delta_ref) for f in scaled]
    spread = {}
    for name in shared.params:
        v = np.array([f.params[name] for f in loro])
        spread[name] = {"min": float(v.min()), "max": float(v.max()),
                        "jackknife_std": float(np.std(v) * math.sqrt(R - 1))}  # fmt: skip
    kl = np.array([f.stiffness(delta_ref)[0] for f in loro])
    spread["K_ref"] = {"min": float(kl.min()), "max": float(kl.max()),
                       "jackknife_std": float(np.std(kl) * math.sqrt(R - 1))}  # fmt: skip
    K = np.array([k for k, _ in stiffness])
    S = np.array([s for _, s in stiffness])
    Q, dof, p = _cochran(K, S)
    ratio = float(K.max() / K.min()) if K.min() > 0 else math.inf
    consistency = _consistency(Q, dof, p, ratio, delta_ref)
    return JointFit(
        model, names, runs, scaled, shared, loro, delta_ref, stiffness, spread, consistency
    )


def identify_runs(
    logs: list, model: str = "hcu", *, names: list | None = None,
    force_filter: float | None = None, contact_threshold: float | None = None,
    surface_known: bool = False, contact_angles: list | None = None,
) -> JointFit:  # fmt: skip
    """Several logs of one material: segmented as ``identify_contact`` does, then :func:`fit_runs`.

    Parameters
    ----------
    logs : list of (t, q, tau)
        Each run's time [s], angle [rad] (contact towards +q) and torque [Nm],
        shape (N_i,) each.
    model : {"hcu", "sls", "zhc", "kv"}
    names : list of str, optional
        The runs' names.
    force_filter : float, optional
        The force sensor's low-pass [Hz] (40 on the TU/e lever): as
        ``identify_contact(force_filter=...)``.
    contact_threshold : float, optional
        As ``identify_contact(contact_threshold=...)``, for every run.
    surface_known : bool
        As ``identify_contact(surface_known=...)``.
    contact_angles : list of (float or None), optional
        Each run's known surface angle [rad] (a simulated joint contact's
        ``environment.q_c``), None where it is not known: as
        ``identify_contact(contact_angle=...)`` for that run.

    Returns
    -------
    JointFit
    """
    from tendonarm.ident import identify_contact
    from tendonarm.ident.materials.data import contact_data_of

    angles = [None] * len(logs) if contact_angles is None else list(contact_angles)
    if len(angles) != len(logs):
        raise TendonarmError(
            f"contact_angles gives {len(angles)} surface angles for {len(logs)} runs"
        )
    datas = []
    for (t, q, tau), q_c in zip(logs, angles, strict=True):
        res = identify_contact(t, q, tau, model="kv", force_filter=force_filter,
                               contact_threshold=contact_threshold,
                               surface_known=surface_known, contact_angle=q_c)  # fmt: skip
        datas.append(contact_data_of(res))
    # a known surface is a simulated contact, whose Kelvin-Voigt law pulls when it is left
    # quickly: fitted as one run's Kelvin-Voigt is (its hinge), not clipped at zero
    known = all(a is not None for a in angles) and not surface_known
    return fit_runs(datas, model, names=names, pulling=known and model == "kv")
