"""Identification of a real contact: segmentation, a model, and a verdict (``tendonarm identify``).

:func:`identify_contact` chains the steps:

1. :func:`~tendonarm.ident.segmentation.segment_contacts` (``contact="auto"``) finds the
   contact segments and the force sensor's offset, or takes the whole log
   (``contact="all"``, or a log found to be in contact throughout);
2. the model, ``"kv"`` (Kelvin-Voigt), ``"hc"`` (Hunt-Crossley), the hysteretic laws
   ``"sls"``, ``"hcu"`` and ``"zhc"`` of :mod:`tendonarm.ident.materials`, or ``"auto"``: every
   one fitted and compared on held-out segments; a richer model is kept only when it
   is materially better there and its parameters are determined
   (:mod:`~tendonarm.ident.pipeline.selection`), and the reason is recorded;
3. the method: off-line (``ls``, ``oe``; for Hunt-Crossley both are its
   non-linear least squares, the force being algebraic in the motion) or
   recursive (``rls``, ``svf-rls``; for Hunt-Crossley the on-line estimators of
   :mod:`tendonarm.ident.recursive.hunt_crossley_online`);
4. intervals that hold for coloured residuals and what is not determined
   (:mod:`~tendonarm.ident.pipeline.uncertainty`), then a
   :class:`~tendonarm.ident.diagnostics.verdict.Verdict` that lists the undetermined
   parameters among its reasons (never under "good").

A Kelvin-Voigt log in continuous contact goes through today's estimators
(:func:`tendonarm.ident.offline.identify`), unchanged and as fast as before, and
is then checked against the physical bounds (Ke, De >= 0; a violated bound
is replaced by the bounded least-squares fit, with a note). Intermittent contact
is fitted inside the segments only (:mod:`tendonarm.ident.contact_models`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident import offline
from tendonarm.ident.contact_models.fitting import ContactData, ContactModelFit
from tendonarm.ident.contact_models.hunt_crossley import fit_hunt_crossley
from tendonarm.ident.contact_models.kelvin_voigt import (
    compensate_regressor_noise,
    fit_kelvin_voigt,
)
from tendonarm.ident.diagnostics.sensor_floor import FLOOR_MARGIN, FLOOR_MIN_FIT
from tendonarm.ident.diagnostics.units import JOINT, TASK_SPACE
from tendonarm.ident.diagnostics.verdict import GOOD_FIT
from tendonarm.ident.materials.fit import fit_material
from tendonarm.ident.offline.context import LogContext, smooth_derivative
from tendonarm.ident.options import OptionError
from tendonarm.ident.pipeline.contact_result import ContactIdentification
from tendonarm.ident.pipeline.judgement import contact_floor, contact_verdict, judge_online
from tendonarm.ident.pipeline.selection import select_contact_model
from tendonarm.ident.pipeline.uncertainty import fit_uncertainty
from tendonarm.ident.recursive.fit import fit_recursive
from tendonarm.ident.segmentation.segments import ContactSegmentation, segment_contacts

__all__ = ["MODELS", "RUN_MODELS", "check_options", "check_runs", "identify_contact",
           "sensor_filtered"]  # fmt: skip

#: Values of ``model=`` (``--model``).
MODELS = ("kv", "hc", "sls", "hcu", "zhc", "auto")

#: The hysteretic laws of :mod:`tendonarm.ident.materials`, fitted off-line only.
MATERIAL = ("sls", "hcu", "zhc")

_RECURSIVE = ("rls", "svf-rls")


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


def check_options(
    model: str = "kv",
    method: str = "ls",
    *,
    contact: str = "auto",
    contact_threshold: float | None = None,
    detect_changes: bool = False,
    online: str | None = None,
    Tf: float | None = None,
    windup: str = "bounded",
    svf_cut: float | None = None,
) -> None:
    """Refuse arguments of :func:`identify_contact` that are wrong or contradict each other.

    Runs before anything is read (``tendonarm identify`` calls it first, with its flags).

    Parameters
    ----------
    model, method, contact, contact_threshold, detect_changes, online, Tf, windup, svf_cut
        As for :func:`identify_contact`.

    Raises
    ------
    OptionError
        Naming the parameters (:mod:`tendonarm.ident.options`).
    """
    recursive = method in _RECURSIVE
    if model not in MODELS:
        raise OptionError(f"{{model}} must be one of {', '.join(MODELS)}, got {model!r}")
    if method not in offline.METHODS:
        raise OptionError(
            f"{{method}} must be one of {', '.join(offline.METHODS)}, got {method!r}"
        )
    if Tf is not None and not recursive:
        raise OptionError(
            f"{{Tf}} applies to the recursive methods (rls, svf-rls), not {method!r}"
        )
    if windup != "bounded" and not recursive:
        raise OptionError(
            f"{{windup}} applies to the recursive methods (rls, svf-rls), not {method!r}"
        )
    if Tf is not None and not Tf > 0:
        raise OptionError(f"{{Tf}} must be > 0 s, got {Tf}")
    if svf_cut is not None and not svf_cut > 0:
        raise OptionError(f"{{svf_cut}} must be > 0 rad/s, got {svf_cut}")
    if svf_cut is not None and method == "rls":
        raise OptionError("{svf_cut} does not apply to {method=rls} (no SVF)")
    if detect_changes and not recursive:
        raise OptionError(
            "{detect_changes} needs a recursive method ({method=rls} or svf-rls), "
            f"not {method!r}"
        )
    if model in MATERIAL and method not in ("ls", "oe"):
        raise OptionError(
            "{model=" + model + f"}} is fitted off-line only: use {{method=ls}}, not {method!r}"
        )
    if detect_changes and model != "kv":
        raise OptionError("{detect_changes} applies to {model=kv}, not {model=" + model + "}")
    if online is not None and not (model == "hc" and recursive):
        raise OptionError("{online} applies to {model=hc} with {method=rls} or svf-rls")
    if contact_threshold is not None and not (0 < contact_threshold < 1e300):
        raise OptionError(
            f"{{contact_threshold}} must be a positive torque [Nm], got {contact_threshold}"
        )
    if contact_threshold is not None and contact == "all":
        raise OptionError("{contact_threshold} applies to {contact=auto}, not {contact=all}")


#: The models several runs are fitted with (the laws of ``ident.materials``).
RUN_MODELS = ("kv", "sls", "hcu", "zhc")


def check_runs(logs: Any, model: str, method: str = "ls", *, contact: str = "auto",
               offset: bool = False, resample: bool = False) -> None:  # fmt: skip
    """Refuse options that several runs of one material do not take.

    Parameters
    ----------
    logs : list of (t, q, tau)
        The runs (at least two).
    model, method, contact, offset, resample
        As for :func:`identify_contact`.

    Raises
    ------
    OptionError
    """
    if not isinstance(logs, (list, tuple)) or len(logs) < 2:
        raise OptionError(
            "several runs need a list of at least two (t, q, tau); one log is identify_contact"
            "(t, q, tau)"
        )
    if model not in RUN_MODELS:
        raise OptionError(
            "several runs of one material are fitted with {model=kv}, sls, hcu or zhc (one law "
            "shared by every run), not " + repr(model)
        )
    if method not in ("ls", "oe"):
        raise OptionError(f"several runs are fitted off-line: {{method=ls}}, not {method!r}")
    if contact != "auto" or offset or resample:
        raise OptionError(
            "several runs are segmented as {contact=auto} does, each with its own contact "
            "angles and sensor offset: leave {contact}, {offset} and resample out"
        )


def _online_hunt_crossley(ctx, seg, online: str, Tf, threshold, fit, notes: list):
    """The causal on-line Hunt-Crossley estimator over the raw log (nothing from the fit;
    ``fit``, the off-line one, is noted beside it)."""
    from tendonarm.ident.recursive.hunt_crossley_causal import hunt_crossley_causal

    if seg.continuous:
        raise OptionError(
            "the causal on-line Hunt-Crossley estimator finds each contact where the "
            "torque leaves its free level; this log has no free motion: use {method=ls}"
        )
    on = hunt_crossley_causal(ctx.t, ctx.q, ctx.tau, method=online, Tf=Tf, threshold=threshold)
    notes.append(
        f"{online} causal on-line Hunt-Crossley estimator (its own contacts, contact "
        "angles and offset, from the past samples only); "
        f"the off-line fit gives k = {fit.params['k']:.4g}, n = {fit.params['n']:.4g}, "
        f"lambda = {fit.params['lambda']:.4g}"
    )
    return on.to_dict(), on


def _kelvin_voigt_intermittent(ctx, seg, data, method: str, recursive, fit_qc, notes: list):
    """Kelvin-Voigt in intermittent contact: the bounded fit, and with a recursive method
    today's estimator over the contact samples (``recursive`` = ``(Tf, windup,
    detect_changes)``). Returns ``(fit, base or None, changes or None)``."""
    Tf, windup, detect_changes = recursive
    fit = fit_kelvin_voigt(data, offset=fit_qc)
    base = changes = None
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
    return fit, base, changes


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
                     surface_known=False, contact_angle=None):  # fmt: skip
    """The log's context, its raw angle readings, contact segments, contact samples and notes."""
    ctx = LogContext(t, q, tau, resample)
    q_read = ctx.q  # the readings, quantized by the encoder (for the resolution check)
    notes = list(ctx.notes)
    # the contacts are found on the readings; only the fit sees the filtered angle
    seg = segment_contacts(ctx.t, ctx.q, ctx.tau, mode=contact, threshold=contact_threshold,
                           surface_known=surface_known, contact_angle=contact_angle)  # fmt: skip
    notes += list(seg.notes)
    if force_filter is not None:
        ctx = LogContext(ctx.t, sensor_filtered(ctx.q, ctx.T, force_filter), ctx.tau, False)
        notes.append(
            f"the angle passed through the force sensor's {force_filter:g} Hz first-order "
            "low-pass before the fit (the torque and the model carry the same lag)"
        )
    if (surface_known or contact_angle is not None) and not seg.continuous:
        notes.append(_known_surface_rate(ctx, seg, fit_qc=not surface_known))
    data = _contact_data(ctx, seg)
    if data.y.size < 20:
        raise TendonarmError(f"only {data.y.size} samples in contact; nothing to identify")
    return ctx, q_read, seg, data, notes


def identify_contact(
    t: Any,
    q: Any = None,
    tau: Any = None,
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
    online: str | None = None,
    resample: bool = False,
    force_filter: float | None = None,
    surface_known: bool = False,
    names: list | None = None,
    intervals: str = "sandwich",
    contact_angle: float | list | None = None,
) -> ContactIdentification:
    """Identify a contact model from a log, or one material from several (module docstring).

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s], joint angle [rad] (contact towards +q), torque [Nm]. Several runs of
        one material: ``t`` a list of ``(t, q, tau)``, ``q`` and ``tau`` left out; the
        result is then a :class:`~tendonarm.ident.materials.JointFit` (shared material
        parameters, every run with its own contact angles and sensor offset, the
        leave-one-run-out spread and a consistency verdict), for ``model`` kv, sls or
        hcu and ``method`` ls or oe.
    model : {"kv", "hc", "sls", "hcu", "zhc", "auto"}
        Kelvin-Voigt, Hunt-Crossley, the standard linear solid, Hunt-Crossley with
        Lankarani-Nikravesh unloading (:mod:`tendonarm.ident.materials`; off-line only),
        or every one compared on held-out segments
        (:func:`~tendonarm.ident.pipeline.selection.select_contact_model`).
    method : {"ls", "oe", "rls", "svf-rls"}
    contact : {"auto", "all"}
    contact_threshold : float, optional
        Hysteresis threshold on the offset-corrected torque [Nm].
    offset, surface_known : bool
        Estimate q_c in continuous Kelvin-Voigt contact (intermittent contact and Hunt-Crossley
        always do); q is a penetration [m] into a known surface: :func:`_known_surface_rate`.
    Tf, windup : see :func:`~tendonarm.ident.fit_recursive`.
    svf_cut : float, optional
        SVF bandwidth [rad/s] of today's estimators.
    detect_changes : bool
        Change detection of the recursive Kelvin-Voigt methods.
    online : {"single-stage", "two-stage"}, optional
        On-line Hunt-Crossley estimator of model hc with a recursive method
        (default single-stage); refused with any other model or method.
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.
    force_filter : float, optional
        Cut-off [Hz] of the force sensor's own first-order low-pass (40 Hz on the TU/e
        lever): the angle goes through it before the fit, so that model and measurement
        carry the same lag (:func:`sensor_filtered`); None: the torque is unfiltered.
    names : list of str, optional
        Several runs: their names (default run1, run2, ...).
    intervals : {"sandwich", "bootstrap"}
        How the reported intervals are made: the block sandwich, or a bootstrap of whole
        contact segments (200 refits; one run, at least 5 segments)
        (:mod:`~tendonarm.ident.pipeline.uncertainty`).
    contact_angle : float, optional
        The surface angle [rad] where it is known (a simulated joint contact's
        ``environment.q_c``): the contacts are where ``q`` exceeds it, not where the
        torque rises (:func:`~tendonarm.ident.segmentation.segment_contacts`); each
        segment's contact angle is still fitted. Not with ``contact_threshold``.
        Several runs: a list, one per run (None where it is not known).

    Returns
    -------
    ContactIdentification or JointFit

    See Also
    --------
    segment_contacts, fit_kelvin_voigt, fit_hunt_crossley, hunt_crossley_causal : the steps.
    ContactIdentification : the result, with its verdict's code and its units.

    References
    ----------
    .. [1] The thesis (docs/design.md), 5.3-5.6; Hunt & Crossley, ASME J. Appl. Mech.
       42(2), 440-445, 1975; Haddadi & Hashtrudi-Zaad, IEEE Trans. Robotics 28(3), 2012.
    """
    check_options(model, method, contact=contact, contact_threshold=contact_threshold,
                  detect_changes=detect_changes, online=online, Tf=Tf, windup=windup,
                  svf_cut=svf_cut)  # fmt: skip
    if intervals not in ("sandwich", "bootstrap"):
        raise OptionError(f"{{intervals}} must be sandwich or bootstrap, got {intervals!r}")
    if q is None and tau is None:
        if intervals != "sandwich":
            raise OptionError("several runs give sandwich {intervals} (no segment bootstrap)")
        check_runs(t, model, method, contact=contact, offset=offset, resample=resample)
        from tendonarm.ident.materials.joint import identify_runs

        if contact_angle is not None and not isinstance(contact_angle, (list, tuple)):
            raise OptionError("several runs take a list of contact angles, one per run (None "
                              "where it is not known)")  # fmt: skip
        return identify_runs(list(t), model, names=names, force_filter=force_filter,
                             contact_threshold=contact_threshold,
                             surface_known=surface_known,
                             contact_angles=contact_angle)  # fmt: skip
    online = online or "single-stage"
    units = TASK_SPACE if surface_known else JOINT
    if contact_angle is not None and contact_threshold is not None:
        raise OptionError("{contact_threshold} and a known contact angle exclude each other")
    ctx, q_read, seg, data, notes = _contact_samples(
        t, q, tau, resample, contact, contact_threshold, force_filter, surface_known,
        contact_angle,
    )  # fmt: skip
    fit_qc = offset or not surface_known  # contact positions of intermittent Kelvin-Voigt
    base = fit = alternative = selection = online_out = changes = None
    chosen = model
    if model == "auto":
        fit, alternative, chosen, selection = _auto(ctx, seg, data, fit_qc, units)
    elif model in MATERIAL:
        fit = fit_material(data, model, T=ctx.T)
        alternative = fit_kelvin_voigt(data, offset=fit_qc, hinge=not seg.continuous)
    if chosen == "kv" and seg.continuous and fit is None:
        options: dict[str, Any] = {"offset": offset}
        if method != "rls":
            options["svf_cut"] = svf_cut
        if method in _RECURSIVE:
            options.update(Tf=Tf, windup=windup, detect_changes=detect_changes)
        base, fit, changes = _kelvin_voigt_continuous(ctx, data, method, options, notes)
    elif chosen == "kv" and fit is None:
        fit, base, changes = _kelvin_voigt_intermittent(
            ctx, seg, data, method, (Tf, windup, detect_changes), fit_qc, notes
        )
    elif chosen == "hc" and fit is None:
        kv = fit_kelvin_voigt(data, hinge=not seg.continuous)
        fit = fit_hunt_crossley(data, kv=kv, fit_offset=seg.continuous)
        alternative = kv if not seg.continuous else None
    if chosen == "kv" and alternative is None and not seg.continuous:
        alternative = fit_hunt_crossley(data, kv=fit if fit_qc else None, fit_offset=False)
    online_run = None
    if chosen == "hc" and method in _RECURSIVE:
        online_out, online_run = _online_hunt_crossley(
            ctx, seg, online, Tf, contact_threshold, fit, notes
        )
    hinge = not seg.continuous
    floor = contact_floor(ctx, seg, data, fit)
    if floor is not None and base is None and chosen == "kv":
        # a known surface's contacts are chosen by the angle: all of them in contact
        pushed = hinge and contact_angle is None
        fixed = compensate_regressor_noise(
            fit, data, floor.rate_error**2 + floor.smoothing_error**2, floor.angle_error**2,
            hinge=pushed,
        )  # fmt: skip
        if fixed is not None:
            fit, hinge = fixed, pushed
            floor = contact_floor(ctx, seg, data, fit)
    if fit is not None:
        notes.extend(fit.notes)
        notes.extend(_data_limit(fit, data, seg))
    uncertainty = fit_uncertainty(fit, data, hinge=hinge, base=base, method=intervals,
                                  T=ctx.T)  # fmt: skip
    if floor is not None:
        uncertainty = {**uncertainty, "sensor_floor": floor}
        if fit.fit_percent < GOOD_FIT:
            notes.append(_floor_note(fit, floor, units))
    verdict = contact_verdict(
        chosen,
        seg,
        data,
        fit,
        base,
        alternative,
        selection,
        q_read,
        offset,
        units,
        undetermined=uncertainty["undetermined"],
        floor=floor,
    )
    if online_out is not None:
        online_out, verdict = judge_online(online_out, data, fit, seg, verdict)
        source = "online"
    elif fit is None or (base is not None and not seg.continuous):
        source = "base"  # today's estimator, or the recursive one over the contacts
    else:
        source = "fit"
    return ContactIdentification(
        chosen, method, seg, fit, base, alternative, selection, online_out, changes, verdict,
        source, ctx.t, ctx.q, ctx.tau, ctx.dq_s, tuple(notes), online_run,
        units, uncertainty,
    )  # fmt: skip


#: Below this fit [%] an intermittent contact's result says what a two-branch law could reach
#: (issue 21's goal for the foam).
DATA_LIMIT_FIT = 90.0


def _data_limit(fit, data: ContactData, seg: ContactSegmentation) -> list[str]:
    """A note on what the data allow (:func:`~tendonarm.ident.materials.bound.two_branch_bound`)
    where a fit of intermittent contacts stays below :data:`DATA_LIMIT_FIT`."""
    from tendonarm.ident.materials.bound import BOUND_KNOTS, two_branch_bound

    qc = getattr(fit, "q_c_segments", None)
    if seg.continuous or qc is None or len(qc) != data.n_seg:
        return []
    if not fit.fit_percent < DATA_LIMIT_FIT:
        return []
    bound = two_branch_bound(data, qc)
    if not math.isfinite(bound):
        return []
    reach = (f": no such law reaches {DATA_LIMIT_FIT:g} % on these samples"
             if bound < DATA_LIMIT_FIT else "")  # fmt: skip
    if fit.fit_percent > bound + 0.5:
        reach += "; this law's relaxation or inertia terms explain more"
    return [
        f"data limit: a law with separate loading and unloading branches of the penetration "
        f"(cubic splines of {BOUND_KNOTS} knots each, and a damping, on this fit's contact "
        f"angles) explains {bound:.1f} % of the contact torque, this fit {fit.fit_percent:.1f} %"
        + reach
    ]


def _floor_note(fit, floor, units) -> str:
    """The note of a low fit: its residual against what the sensors explain."""
    if floor.explains(fit.rms, fit.fit_percent):
        return (f"sensor limit: fit {fit.fit_percent:.1f} % < {GOOD_FIT:g} %, but "
                f"{floor.text(fit.rms, units)}: the law is not what limits the fit, the "
                "angle sensor is")  # fmt: skip
    why = (f"more than {FLOOR_MARGIN:g}x" if not floor.ratio(fit.rms) <= FLOOR_MARGIN
           else f"but the fit is below {FLOOR_MIN_FIT:g} %")  # fmt: skip
    return (f"sensor limit: {floor.text(fit.rms, units)}, {why}: the sensors do not excuse "
            "the low fit")  # fmt: skip


def _auto(ctx, seg, data, fit_qc, units):
    """``model="auto"``: every model fitted, then :func:`select_contact_model`.
    Returns ``(fit or None, alternative, chosen, selection)``."""
    kv = fit_kelvin_voigt(data, offset=fit_qc, hinge=not seg.continuous)
    fits = {
        "kv": kv,
        "hc": fit_hunt_crossley(data, kv=kv if fit_qc else None, fit_offset=seg.continuous),
        **{m: fit_material(data, m, T=ctx.T) for m in MATERIAL},
    }
    chosen, selection = select_contact_model(data, fits, not seg.continuous, units.torque, ctx.T)
    fit = fits[chosen]
    alternative = fits["hc"] if chosen == "kv" else kv
    if chosen == "kv" and seg.continuous:
        fit = None  # today's estimator reports it
    return fit, alternative, chosen, selection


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
        raise OptionError(
            f"{{force_filter}} must be a cut-off in Hz between 0 and the Nyquist frequency "
            f"{0.5 / T:g} Hz, got {cutoff}"
        )
    x = np.asarray(x, dtype=float)
    b, a = signal.butter(1, cutoff, fs=1.0 / T)
    return signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * x[0])[0]


def _recursive_in_contact(ctx, seg, method, Tf, windup, detect_changes, offset=True):
    """Today's recursive estimator over the contact samples only (offset-corrected)."""
    idx = seg.index()
    t = ctx.T * np.arange(idx.size) + ctx.t[0]  # contact samples back to back
    return fit_recursive(
        t, ctx.q[idx], ctx.tau[idx] - seg.torque_offset, method, Tf=Tf, offset=offset,
        windup=windup, detect_changes=detect_changes,
    )  # fmt: skip


def _known_surface_rate(ctx, seg, fit_qc: bool = False) -> str:
    """Smooth ``ctx``'s rate at the bandwidth whose Kelvin-Voigt fit explains the force best.

    For ``identify_contact(surface_known=True)``: ``q`` is the penetration [m]
    into a surface whose place is known (the ``penetration`` channel of a
    Cartesian object) and ``tau`` the normal force [N]. Kelvin-Voigt then fits
    no contact position unless ``offset`` (nor does the recursive fit over the
    contacts), the segmentation skips its friction checks (an approach, then a
    press, moves one way), and in intermittent contact the rate is smoothed here.
    So is it for a joint contact whose surface angle is known (``contact_angle``;
    ``fit_qc``: the Kelvin-Voigt fits that score a bandwidth fit each segment's
    contact angle): a simulated contact is entered at speed and its torque jumps
    by ``De dq``, which the default smoothing smears (arm1x2 on Ke 8, De 2.5, a
    0.4 rad sine: 63 % fit, De 1.76 at 2 Hz; 95 %, De 2.50 at 10 Hz).

    A penetration measured from a known surface has no contact position to fit,
    and the least-squares Ke, De hardly depend on the rate's smoothing, but its
    fit does: four times the motion's 99 % bandwidth (the default) smears an
    impact faster than the motion (E6's approach at 0.75 Hz: 55 % fit), a wide
    one lets the encoders' noise in. The zero-phase low-pass of
    :func:`~tendonarm.ident.offline.context.smooth_derivative` is tried from that
    default up to a quarter of the Nyquist frequency in steps of sqrt(2); the
    best in-contact fit is kept in ``ctx``. Returns the note saying so.
    """
    f = f0 = ctx.f99
    best = (-math.inf, f0, ctx.dq_s, ctx.trim)
    while 4.0 * f < 0.25 / ctx.T:
        ctx.dq_s, ctx.trim = smooth_derivative(ctx.q, ctx.T, f)
        score = fit_kelvin_voigt(_contact_data(ctx, seg), offset=fit_qc).fit_percent
        if score > best[0]:
            best = (score, f, ctx.dq_s, ctx.trim)
        f *= math.sqrt(2.0)
    _, f, ctx.dq_s, ctx.trim = best
    ctx.rate_f99 = f
    ctx.sl = slice(ctx.trim, ctx.q.size - ctx.trim)
    return (
        f"{'contact angle' if fit_qc else 'penetration'} from a known surface: its rate "
        f"smoothed at {4.0 * f:.3g} Hz, the "
        f"bandwidth that explains the force best "
        f"(default {4.0 * f0:.3g} Hz)"
    )
