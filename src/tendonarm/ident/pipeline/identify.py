"""Identification of a real contact: segmentation, a model, and a verdict (``tendonarm identify``).

:func:`identify_contact` chains the steps:

1. :func:`~tendonarm.ident.contact.segment_contacts` (``contact="auto"``) finds the
   contact segments and the force sensor's offset, or takes the whole log
   (``contact="all"``, or a log found to be in contact throughout);
2. the model, ``"kv"`` (Kelvin-Voigt), ``"hc"`` (Hunt-Crossley) or ``"auto"``:
   both fitted, compared on held-out segments
   (:func:`~tendonarm.ident.contact_models.cross_validate`) and by BIC; Hunt-Crossley
   is chosen only when it wins both (it has one parameter more), and the reason
   is recorded;
3. the method: off-line (``ls``, ``oe``; for Hunt-Crossley both are its
   non-linear least squares, the force being algebraic in the motion) or
   recursive (``rls``, ``svf-rls``; for Hunt-Crossley the on-line estimators of
   :mod:`tendonarm.ident.hunt_crossley_online`);
4. a :class:`~tendonarm.ident.verdict.Verdict`.

A Kelvin-Voigt log in continuous contact goes through today's estimators
(:func:`tendonarm.ident.offline.identify`), unchanged and as fast as before, and
is then checked against the physical bounds (Ke, De >= 0; a violated bound
is replaced by the bounded least-squares fit, with a note). Intermittent contact
is fitted inside the segments only (:mod:`tendonarm.ident.contact_models`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident import offline
from tendonarm.ident.contact import ContactSegmentation, segment_contacts
from tendonarm.ident.contact_models import (
    N_RANGE,
    ContactData,
    ContactModelFit,
    cross_validate,
    fit_hunt_crossley,
    fit_kelvin_voigt,
)
from tendonarm.ident.result import IdentificationResult, _jsonable, _num, _sum_of_products
from tendonarm.ident.verdict import GOOD_FIT, MUCH_BETTER, Verdict, angle_quantum, judge

__all__ = ["MODELS", "ContactIdentification", "identify_contact", "sensor_filtered"]

#: Values of ``model=`` (``--model``).
MODELS = ("kv", "hc", "auto")

_RECURSIVE = ("rls", "svf-rls")
_NAMES = {"kv": "Kelvin-Voigt", "hc": "Hunt-Crossley"}


@dataclass(frozen=True, eq=False)
class ContactIdentification:
    """The identification of a contact (module docstring).

    Attributes
    ----------
    model : str
        The model reported, "kv" or "hc".
    method : str
    segmentation : ContactSegmentation
    fit : ContactModelFit or None
        The in-contact fit of ``model`` (None when today's estimator gave the
        result and its values are within the bounds).
    base : IdentificationResult or None
        Today's Kelvin-Voigt estimator on the whole log (continuous contact).
    alternative : ContactModelFit or None
        The other model on the same samples (``model="auto"``, or intermittent contact).
    selection : dict or None
        ``model="auto"``: held-out RMS errors, BIC of both, and the reason.
    online : dict or None
        Hunt-Crossley on-line estimator summary (recursive methods).
    changes : list of float or None
        Detected change times [s] (``detect_changes``).
    verdict : Verdict
    source : str
        Where the reported parameters come from: "base", "fit" or "online".
    t, q, tau, dq : ndarray, shape (N,)
        The log on its uniform grid [s, rad, Nm, rad/s] (for the figures).
    notes : list of str
    """

    model: str
    method: str
    segmentation: ContactSegmentation
    fit: ContactModelFit | None
    base: IdentificationResult | None
    alternative: ContactModelFit | None
    selection: dict | None
    online: dict | None
    changes: list | None
    verdict: Verdict
    source: str
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    dq: np.ndarray = field(repr=False)
    notes: list = field(default_factory=list)
    online_run: Any = field(default=None, repr=False)  # CausalHuntCrossley (its track)

    # --- values ----------------------------------------------------------------------

    def parameters(self) -> dict[str, float]:
        """The model's parameters (Ke, De or k, n, lambda)."""
        if self.source == "online":
            return {"k": self.online["k"], "n": self.online["n"], "lambda": self.online["lambda"]}
        if self.source == "fit":
            return {k: v for k, v in self.fit.params.items() if k != "torque_offset"}
        return {"Ke": self.base.Ke, "De": self.base.De}

    @property
    def q_c(self) -> float | None:
        """Contact angle [rad] (None: not estimated, q measured from the contact)."""
        if self.source == "base":
            return self.base.q_c
        return self.fit.q_c if (self.fit.n_par > 2 or self.model == "hc") else None

    @property
    def torque_offset(self) -> float:
        """The force sensor's no-contact torque [Nm]."""
        if self.fit is not None and "torque_offset" in self.fit.params:
            return self.segmentation.torque_offset + self.fit.params["torque_offset"]
        return self.segmentation.torque_offset

    @property
    def no_contact(self) -> bool:
        """True when the log shows no contact at all (its verdict says so)."""
        return self.verdict.text.startswith("poor: no contact found")

    @property
    def fit_percent(self) -> float:
        """In-contact NRMSE fit of the torque [%] of the reported parameters."""
        if self.source == "online" and "fit_percent" in self.online:
            return self.online["fit_percent"]
        return self.fit.fit_percent if self.fit is not None else self.base.fit_percent

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary with the keys of ``tendonarm identify --json``."""
        out: dict[str, Any] = self.base.to_dict() if self.base is not None else {}
        out["method"] = self.method
        out["model"] = self.model
        for key in ("Ke", "De", "Ke_std", "De_std"):
            out.pop(key, None)
        for name, value in self.parameters().items():
            out[name] = _num(value)
            std = None
            if self.source == "fit":
                std = self.fit.stds.get(name)
            elif self.source == "base":
                std = getattr(self.base, f"{name}_std", None)
            out[f"{name}_std"] = _num(std)
        out["q_c"] = _num(self.q_c)
        if self.fit is not None:
            out["q_c_std"] = _num(self.fit.stds.get("q_c")) if self.q_c is not None else None
            out["q_c_segments"] = [_num(v) for v in self.fit.q_c_segments]
            out["correlation"] = {k: _num(v) for k, v in self.fit.correlation.items()}
            out["bounds_active"] = list(self.fit.bounds_active)
        out["torque_offset"] = _num(self.torque_offset)
        seg = self.segmentation
        out["segments"] = [] if self.no_contact else seg.times(self.t)
        out["contact_fraction"] = 0.0 if self.no_contact else seg.fraction
        out["contact"] = {
            "mode": seg.mode, "continuous": seg.continuous,
            "threshold_on": _num(seg.threshold_on), "threshold_off": _num(seg.threshold_off),
            "noise_std": _num(seg.noise_std),
        }  # fmt: skip
        out["fit_percent"] = _num(self.fit_percent)
        out["verdict"] = self.verdict.text
        if not self.verdict.good:
            out["verdict_reasons"] = list(self.verdict.reasons)
        if self.alternative is not None:
            a = self.alternative
            out["alternative"] = {"model": a.model, **{k: _num(v) for k, v in a.params.items()},
                                  "fit_percent": _num(a.fit_percent)}  # fmt: skip
        if self.selection is not None:
            out["selection"] = _jsonable(self.selection)
        if self.online is not None:
            out["online"] = _jsonable(self.online)
        if self.changes is not None:
            out["changes"] = [float(c) for c in self.changes]
        notes = list(out.get("details", {}).get("notes", [])) if self.base is not None else []
        out["notes"] = notes + list(self.notes)
        out.setdefault("details", {})["notes"] = out["notes"]  # where they were before
        return out

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = []
        if self.source == "base" and self.fit is None:
            lines = [ln for ln in self.base.summary().splitlines() if not ln.startswith("note")]
            lines.insert(1, "model       kv (Kelvin-Voigt)")
        else:
            lines.append(f"method      {self.method}")
            lines.append(f"model       {self.model} ({_NAMES[self.model]})")
            stds = self.fit.stds if self.source == "fit" else {}
            units = {
                "Ke": "Nm/rad",
                "De": "Nm s/rad",
                "k": "Nm/rad^n",
                "n": "",
                "lambda": "Nm s/rad^(n+1)",
            }
            for name, v in self.parameters().items():
                s = stds.get(name)
                tail = f" +- {s:.3g}" if s is not None and math.isfinite(s) else ""
                lines.append(f"{name:<11} {v:.6g}{tail} {units[name]}".rstrip())
            if self.q_c is not None:
                s = self.fit.stds.get("q_c") if self.fit is not None else None
                tail = f" +- {s:.3g}" if s is not None and math.isfinite(s) else ""
                lines.append(f"q_c         {self.q_c:.6g}{tail} rad")
            lines.append(f"fit         {self.fit_percent:.2f} % (in-contact torque, NRMSE)")
        seg = self.segmentation
        if self.no_contact:
            lines.append("contact     none found")
        else:
            lines.append(
                f"contact     {seg.n_segments} segment(s), {100 * seg.fraction:.1f} % of the time"
                + ("" if seg.continuous else f", sensor offset {seg.torque_offset:.4g} Nm")
            )
        if self.selection is not None:
            lines.append(f"selection   {self.selection['reason']}")
        if self.changes is not None:
            at = ", ".join(f"{c:.3f}" for c in self.changes)
            lines.append(
                f"changes     {len(self.changes)} detected" + (f" at {at} s" if at else "")
            )
        lines.append(f"verdict     {self.verdict.text}")
        notes = list(self.base.details.get("notes", [])) if self.base is not None else []
        for note in notes + list(self.notes):
            lines.append(f"note        {note}")
        return "\n".join(lines)


# --------------------------------------------------------------------------- pipeline


def _contact_data(ctx, seg: ContactSegmentation) -> ContactData:
    if seg.n_segments == 1:  # one segment (continuous contact): views, not copies of the log
        idx = slice(*seg.segments[0])
        sid = np.broadcast_to(np.int64(0), (idx.stop - idx.start,))
    else:
        idx, sid = seg.index(), seg.segment_ids()
    y = ctx.tau[idx] - seg.torque_offset if seg.torque_offset != 0 else ctx.tau[idx]
    return ContactData(ctx.t[idx], ctx.q[idx], ctx.dq_s[idx], y, sid, seg.n_segments)


def _fit(model: str, data: ContactData, seg: ContactSegmentation, offset: bool,
         kv: ContactModelFit | None = None) -> ContactModelFit:  # fmt: skip
    if model == "kv":
        return fit_kelvin_voigt(data, offset=offset, hinge=not seg.continuous)
    return fit_hunt_crossley(data, kv=kv, fit_offset=seg.continuous)


def _select(
    data: ContactData, kv: ContactModelFit, hc: ContactModelFit, hinge: bool
) -> tuple[str, dict]:
    cv = {m: cross_validate(data, m, hinge=hinge) for m in ("kv", "hc")}
    bic = {"kv": kv.bic, "hc": hc.bic}
    hc_wins = cv["hc"] < cv["kv"] and bic["hc"] < bic["kv"] and not hc.ill_posed
    if hc.ill_posed:
        reason = f"kv: the Hunt-Crossley fit is ill-posed ({hc.ill_posed})"
    elif hc_wins:
        reason = (
            f"hc: lower held-out RMS error ({cv['hc']:.4g} vs {cv['kv']:.4g} Nm) and lower "
            f"BIC ({bic['hc']:.1f} vs {bic['kv']:.1f})"
        )
    elif cv["hc"] < cv["kv"]:
        reason = (
            f"kv: Hunt-Crossley's held-out error is lower ({cv['hc']:.4g} vs {cv['kv']:.4g} "
            f"Nm) but its BIC is not ({bic['hc']:.1f} vs {bic['kv']:.1f}): the simpler model"
        )
    else:
        reason = (
            f"kv: Hunt-Crossley does not predict held-out segments better ({cv['hc']:.4g} vs "
            f"{cv['kv']:.4g} Nm)"
        )
    return ("hc" if hc_wins else "kv"), {"held_out_rms": cv, "bic": bic, "reason": reason}


def _penetration_steps(q: np.ndarray) -> tuple[float, float]:
    """Span of the angle readings in contact (central 90 %) in angle quanta, and the quantum."""
    quantum = angle_quantum(q)
    if not math.isfinite(quantum) or quantum <= 0:
        return math.inf, quantum
    lo, hi = np.quantile(q, [0.05, 0.95])
    return float(hi - lo) / quantum, quantum


def _check_options(model: str, method: str, detect_changes: bool) -> None:
    """Refuse an unknown model or method, and change detection where it cannot run."""
    if model not in MODELS:
        raise TendonarmError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    if method not in offline.METHODS:
        raise TendonarmError(f"method must be one of {', '.join(offline.METHODS)}, got {method!r}")
    if detect_changes and method not in _RECURSIVE:
        raise TendonarmError(
            f"--detect-changes needs a recursive method (rls, svf-rls), not {method!r}"
        )
    if detect_changes and model != "kv":
        raise TendonarmError(
            "--detect-changes applies to --model kv (the recursive Kelvin-Voigt estimators)"
        )


def _missing_contact_angle(seg, data, chosen: str, offset: bool, fit_percent: float) -> str | None:
    """Why a continuous Kelvin-Voigt fit with ``q_c = 0`` is poor when ``--offset`` mends it."""
    if not (seg.continuous and chosen == "kv" and not offset) or fit_percent >= GOOD_FIT:
        return None
    Ke, q_c, fit = _straight_law_with_offset(data.q, data.dq, data.y)
    if not (fit >= GOOD_FIT and Ke > 0):
        return None
    return (
        f"the force does not vanish at q = 0 (with the contact angle estimated: Ke = "
        f"{Ke:.4g}, q_c = {q_c:.4g} rad, fit {fit:.1f} %)"
    )


def _straight_law_with_offset(q, dq, y) -> tuple[float, float, float]:
    """``y = Ke (q - q_c) + De dq`` (De >= 0) from its 3 x 3 normal equations: Ke, q_c, fit [%].

    Sums only, no (N, 3) design matrix: it runs on a long log's verdict.
    """
    m = y.size
    s_q, s_dq, s_y = float(np.sum(q)), float(np.sum(dq)), float(np.sum(y))
    A = np.array([
        [_sum_of_products(q, q), _sum_of_products(q, dq), s_q],
        [_sum_of_products(q, dq), _sum_of_products(dq, dq), s_dq],
        [s_q, s_dq, float(m)],
    ])  # fmt: skip
    g = np.array([_sum_of_products(q, y), _sum_of_products(dq, y), s_y])
    theta = np.linalg.solve(A, g)
    if theta[1] < 0:  # De at its bound: the 2 x 2 problem in (Ke, c)
        keep = [0, 2]
        theta = np.zeros(3)
        theta[keep] = np.linalg.solve(A[np.ix_(keep, keep)], g[keep])
    yy = _sum_of_products(y, y)
    rss = max(yy - 2.0 * theta @ g + theta @ A @ theta, 0.0)
    var = yy - s_y**2 / m
    fit = 100.0 * (1.0 - math.sqrt(rss / var)) if var > 0 else math.nan
    Ke = float(theta[0])
    return Ke, (-float(theta[2]) / Ke if Ke != 0 else math.nan), fit


def _verdict(chosen, seg, data, fit, base, alternative, selection, q_read, offset):
    """The result's :class:`~tendonarm.ident.verdict.Verdict` (fit, bounds, resolution, rival)."""
    q_in = q_read[seg.index()]
    if not seg.continuous:  # over the confirmed part: the onsets' ramps lag the stop's angle
        q_in = q_in[data.y > seg.threshold_on]
    steps, quantum = _penetration_steps(q_in)
    other = None
    if alternative is not None and selection is None:  # auto already compared, held out
        other = (alternative.model, alternative.fit_percent, alternative.rms)
    ref = fit
    if ref is None:
        white = base.whiteness  # before the residual is held here (two at once, a long log)
        e = base.residual
        rms = float(np.sqrt(np.mean(e**2))) if e.size else math.nan
        verdict = judge(chosen, base.fit_percent, penetration_steps=steps, quantum=quantum,
                        other=other, rms=rms, whiteness=white,
                        compared=selection is not None,
                        q_c_missing=_missing_contact_angle(
                            seg, data, chosen, offset, base.fit_percent))  # fmt: skip
    else:
        from tendonarm.ident.whiteness import bartlett_test

        e = data.y - ref.yhat
        try:
            white = bartlett_test(e) if np.ptp(e) > 0 else None
        except TendonarmError:
            white = None
        binding = list(ref.binding)
        q_c_missing = _missing_contact_angle(seg, data, chosen, offset, ref.fit_percent)
        if q_c_missing:  # the bounds bind because q_c = 0 is wrong, not the law
            binding = []
        elif (ref.model == "kv" and "Ke" in ref.bounds_active
              and not any("Ke" in b for b in binding)):  # fmt: skip
            binding.insert(
                0, "Ke >= 0: the torque does not rise with the angle (is there contact?)"
            )
        no_contact = None
        if seg.continuous and ref.model == "kv" and "Ke" in ref.bounds_active and not q_c_missing:
            # no free motion was found, yet the torque does not rise with the angle:
            # the joint never pressed into anything (the lever's free-motion run)
            no_contact = (
                f"the torque does not rise with the angle (it spans {np.ptp(data.y):.3g} Nm "
                "with no free-motion level to tell contact from)"
            )
        verdict = judge(
            chosen, ref.fit_percent, ill_posed=ref.ill_posed, binding=binding,
            no_contact=no_contact,
            penetration_steps=steps, quantum=quantum, other=other, rms=ref.rms, whiteness=white,
            compared=selection is not None, q_c_missing=q_c_missing,
        )  # fmt: skip
    return verdict


def _online_hunt_crossley(ctx, seg, online: str, Tf, threshold):
    """The causal on-line Hunt-Crossley estimator over the raw log (nothing from the fit)."""
    from tendonarm.ident.hunt_crossley_causal import hunt_crossley_causal

    if seg.continuous:
        raise TendonarmError(
            "the causal on-line Hunt-Crossley estimator finds each contact where the "
            "torque leaves its free level; this log has no free motion: use --method ls"
        )
    on = hunt_crossley_causal(ctx.t, ctx.q, ctx.tau, method=online, Tf=Tf, threshold=threshold)
    return on.to_dict(), on


def _judge_online(online: dict, data, fit, seg, verdict: Verdict) -> Verdict:
    """The on-line estimate's own fit of the contacts, against the off-line fit's.

    Its final (k, n, lambda) are held and only each segment's contact angle is fitted
    (as for a held-out segment): the fit % the on-line parameters can reach at best.
    A verdict that judged the off-line fit must not vouch for numbers it did not make.
    """
    fixed = {"k": online["k"], "n": online["n"], "lambda": online["lambda"],
             "torque_offset": fit.params.get("torque_offset", 0.0)}  # fmt: skip
    reason = None
    if not all(math.isfinite(v) for v in fixed.values()):
        reason = "the on-line estimate is not finite"
    else:
        held = fit_hunt_crossley(data, fixed=fixed, n_range=(-math.inf, math.inf))
        online["fit_percent"] = held.fit_percent
        lo, hi = N_RANGE
        if not lo <= online["n"] <= hi:
            reason = f"the on-line n = {online['n']:.4g} is outside the sane range [{lo}, {hi}]"
        elif held.fit_percent < GOOD_FIT or fit.rms < MUCH_BETTER * held.rms:
            reason = (
                f"the on-line estimate fits the contacts {held.fit_percent:.1f} % against the "
                f"off-line fit's {fit.fit_percent:.1f} % (k = {fit.params['k']:.4g}, n = "
                f"{fit.params['n']:.4g}, lambda = {fit.params['lambda']:.4g}): it has not "
                f"converged on this log ({online.get('n_contacts', '?')} contacts found, "
                f"{seg.n_segments} segmented off-line)"
            )
    if reason is None:
        return verdict
    advice = "use --method ls for the off-line fit, or give the estimator a longer log"
    return Verdict(
        f"poor: {reason}",
        f"{advice} (Hunt-Crossley on-line: {reason})",
        [reason, *verdict.reasons],
    )


def _kelvin_voigt_continuous(ctx, data, method: str, options: dict, notes: list):
    """Today's estimator on a log in continuous contact; the bounded fit if it leaves the
    physical range. Returns ``(base, fit or None, changes or None)``."""
    base = offline.identify(ctx.t, ctx.q, ctx.tau, method, **options)
    changes = list(base.details.get("changes", [])) if options.get("detect_changes") else None
    fit = None
    if not (base.Ke >= 0 and base.De >= 0):
        fit = fit_kelvin_voigt(data, offset=options["offset"], hinge=False)
        notes.append(
            f"the {method} estimate Ke = {base.Ke:.4g}, De = {base.De:.4g} leaves the "
            "physical range (Ke, De >= 0): the bounded least-squares fit is reported"
        )
    return base, fit, changes


def _contact_samples(t, q, tau, resample, contact, contact_threshold, force_filter,
                     surface_known=False):  # fmt: skip
    """The log's context, its raw angle readings, contact segments, contact samples and notes."""
    ctx = offline._Context(t, q, tau, resample)
    q_read = ctx.q  # the readings, quantized by the encoder (for the resolution check)
    notes = list(ctx.notes)
    # the contacts are found on the readings; only the fit sees the filtered angle
    seg = segment_contacts(ctx.t, ctx.q, ctx.tau, mode=contact, threshold=contact_threshold,
                           surface_known=surface_known)  # fmt: skip
    notes += list(seg.notes)
    if force_filter is not None:
        ctx = offline._Context(ctx.t, sensor_filtered(ctx.q, ctx.T, force_filter), ctx.tau, False)
        notes.append(
            f"the angle passed through the force sensor's {force_filter:g} Hz first-order "
            "low-pass before the fit (the torque and the model carry the same lag)"
        )
    if surface_known and not seg.continuous:
        notes.append(_known_surface_rate(ctx, seg))
    data = _contact_data(ctx, seg)
    if data.y.size < 20:
        raise TendonarmError(f"only {data.y.size} samples in contact; nothing to identify")
    return ctx, q_read, seg, data, notes


def identify_contact(
    t: Any,
    q: Any,
    tau: Any,
    *,
    model: str = "kv",
    method: str = "ls",
    contact: str = "auto",
    contact_threshold: float | None = None,
    offset: bool = False,
    Tf: float | None = None,
    windup: str = "bounded",
    svf_cut: float | None = None,
    detect_changes: bool = False,
    online: str = "single-stage",
    resample: bool = False,
    force_filter: float | None = None,
    surface_known: bool = False,
) -> ContactIdentification:
    """Identify a contact model from a log (module docstring).

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s], joint angle [rad] (contact towards +q), torque [Nm].
    model : {"kv", "hc", "auto"}
    method : {"ls", "oe", "rls", "svf-rls"}
    contact : {"auto", "all"}
    contact_threshold : float, optional
        Hysteresis threshold on the offset-corrected torque [Nm].
    offset, surface_known : bool
        Estimate q_c in continuous Kelvin-Voigt contact (intermittent contact and Hunt-Crossley
        always do); q is a penetration [m] into a known surface: :func:`_known_surface_rate`.
    Tf, windup : see :func:`~tendonarm.ident.offline.fit_recursive`.
    svf_cut : float, optional
        SVF bandwidth [rad/s] of today's estimators.
    detect_changes : bool
        Change detection of the recursive Kelvin-Voigt methods.
    online : {"single-stage", "two-stage"}
        On-line Hunt-Crossley estimator (model hc with a recursive method).
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.
    force_filter : float, optional
        Cut-off [Hz] of the first-order low-pass filter inside the force sensor's
        signal path (40 Hz on the TU/e haptic lever). The angle goes through the
        same filter before anything is fitted, so that the model's torque and the
        measured one carry the same lag (:func:`sensor_filtered`); None: the
        torque is taken as unfiltered.

    Returns
    -------
    ContactIdentification
    """
    _check_options(model, method, detect_changes)
    ctx, q_read, seg, data, notes = _contact_samples(
        t, q, tau, resample, contact, contact_threshold, force_filter, surface_known
    )
    fit_qc = offset or not surface_known  # contact positions of intermittent Kelvin-Voigt
    base = fit = alternative = selection = online_out = changes = None
    chosen = model
    if model == "auto":
        kv = fit_kelvin_voigt(data, offset=fit_qc, hinge=not seg.continuous)
        hc = fit_hunt_crossley(data, kv=kv if fit_qc else None, fit_offset=seg.continuous)
        chosen, selection = _select(data, kv, hc, hinge=not seg.continuous)
        fit, alternative = (hc, kv) if chosen == "hc" else (kv, hc)
        if chosen == "kv" and seg.continuous:
            fit = None  # today's estimator reports it
    if chosen == "kv" and seg.continuous and fit is None:
        options: dict[str, Any] = {"offset": offset}
        if method != "rls":
            options["svf_cut"] = svf_cut
        if method in _RECURSIVE:
            options.update(Tf=Tf, windup=windup, detect_changes=detect_changes)
        base, fit, changes = _kelvin_voigt_continuous(ctx, data, method, options, notes)
    elif chosen == "kv" and fit is None:
        fit = fit_kelvin_voigt(data, offset=fit_qc)
        if method in _RECURSIVE:
            notes.append(
                f"intermittent contact: {method} runs over the contact samples with a shared "
                "contact angle; the bounded least-squares fit is reported beside it"
            )
            base = _recursive_in_contact(ctx, seg, method, Tf, windup, detect_changes, fit_qc)
            if detect_changes:  # back from the contact samples' own time axis
                idx = seg.index()
                k = np.rint((np.asarray(base.details.get("changes", [])) - ctx.t[0]) / ctx.T)
                changes = [float(ctx.t[idx[int(i)]]) for i in k.astype(int)]
        elif method == "oe":
            notes.append(
                "intermittent contact: the output-error fit in the torque domain equals the "
                "least-squares fit inside the segments"
            )
    elif chosen == "hc" and fit is None:
        kv = fit_kelvin_voigt(data, hinge=not seg.continuous)
        fit = fit_hunt_crossley(data, kv=kv, fit_offset=seg.continuous)
        alternative = kv if not seg.continuous else None
    if chosen == "kv" and alternative is None and not seg.continuous:
        alternative = fit_hunt_crossley(data, kv=fit if fit_qc else None, fit_offset=False)
    online_run = None
    if chosen == "hc" and method in _RECURSIVE:
        online_out, online_run = _online_hunt_crossley(ctx, seg, online, Tf, contact_threshold)
        notes.append(
            f"{online} causal on-line Hunt-Crossley estimator (its own contacts, contact "
            "angles and offset, from the past samples only); "
            f"the off-line fit gives k = {fit.params['k']:.4g}, n = {fit.params['n']:.4g}, "
            f"lambda = {fit.params['lambda']:.4g}"
        )
    if fit is not None:
        notes.extend(fit.notes)
    verdict = _verdict(chosen, seg, data, fit, base, alternative, selection, q_read, offset)
    if online_out is not None:
        verdict = _judge_online(online_out, data, fit, seg, verdict)
        source = "online"
    elif fit is None or (base is not None and not seg.continuous):
        source = "base"  # today's estimator, or the recursive one over the contacts
    else:
        source = "fit"
    return ContactIdentification(
        chosen, method, seg, fit, base, alternative, selection, online_out, changes, verdict,
        source, ctx.t, ctx.q, ctx.tau, ctx.dq_s, notes, online_run,
    )  # fmt: skip


def sensor_filtered(x: Any, T: float, cutoff: float) -> np.ndarray:
    """A signal through the force sensor's first-order low-pass filter.

    ``1 / (1 + s / (2 pi cutoff))``, discretized by the bilinear transform with the
    cut-off prewarped (:func:`scipy.signal.butter`, order 1), started in steady
    state at the first sample. Well below the cut-off it delays the signal by
    ``1 / (2 pi cutoff)`` (4 ms at 40 Hz), the lag the README of the TU/e lever
    names.

    Parameters
    ----------
    x : array_like, shape (N,)
        Uniformly sampled signal.
    T : float
        Sample time [s].
    cutoff : float
        Cut-off frequency [Hz], below the Nyquist frequency ``1 / (2 T)``.

    Returns
    -------
    ndarray, shape (N,)
    """
    from scipy import signal

    if not (math.isfinite(cutoff) and 0 < cutoff < 0.5 / T):
        raise TendonarmError(
            f"--force-filter must be a cut-off in Hz between 0 and the Nyquist frequency "
            f"{0.5 / T:g} Hz, got {cutoff}"
        )
    x = np.asarray(x, dtype=float)
    b, a = signal.butter(1, cutoff, fs=1.0 / T)
    return signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * x[0])[0]


def _recursive_in_contact(ctx, seg, method, Tf, windup, detect_changes, offset=True):
    """Today's recursive estimator over the contact samples only (offset-corrected)."""
    idx = seg.index()
    t = ctx.T * np.arange(idx.size) + ctx.t[0]  # contact samples back to back
    return offline.fit_recursive(
        t, ctx.q[idx], ctx.tau[idx] - seg.torque_offset, method, Tf=Tf, offset=offset,
        windup=windup, detect_changes=detect_changes,
    )  # fmt: skip


def _known_surface_rate(ctx, seg) -> str:
    """Smooth ``ctx``'s rate at the bandwidth whose Kelvin-Voigt fit explains the force best.

    For ``identify_contact(surface_known=True)``: ``q`` is the penetration [m]
    into a surface whose place is known (the ``penetration`` channel of a
    Cartesian object) and ``tau`` the normal force [N]. Kelvin-Voigt then fits
    no contact position unless ``offset`` (nor does the recursive fit over the
    contacts), the segmentation skips its friction checks (an approach, then a
    press, moves one way), and in intermittent contact the rate is smoothed here.

    A penetration measured from a known surface has no contact position to fit,
    and the least-squares Ke, De hardly depend on the rate's smoothing, but its
    fit does: four times the motion's 99 % bandwidth (the default) smears an
    impact faster than the motion (E6's approach at 0.75 Hz: 55 % fit), a wide
    one lets the encoders' noise in. The zero-phase low-pass of
    :func:`~tendonarm.ident.offline._smooth_derivative` is tried from that
    default up to a quarter of the Nyquist frequency in steps of sqrt(2); the
    best in-contact fit is kept in ``ctx``. Returns the note saying so.
    """
    f = f0 = ctx.f99
    best = (-math.inf, f0, ctx.dq_s, ctx.trim)
    while 4.0 * f < 0.25 / ctx.T:
        ctx.dq_s, ctx.trim = offline._smooth_derivative(ctx.q, ctx.T, f)
        score = fit_kelvin_voigt(_contact_data(ctx, seg), offset=False).fit_percent
        if score > best[0]:
            best = (score, f, ctx.dq_s, ctx.trim)
        f *= math.sqrt(2.0)
    _, f, ctx.dq_s, ctx.trim = best
    ctx.sl = slice(ctx.trim, ctx.q.size - ctx.trim)
    return (
        f"penetration from a known surface: its rate smoothed at {4.0 * f:.3g} Hz, the "
        f"bandwidth that explains the force best "
        f"(default {4.0 * f0:.3g} Hz)"
    )
