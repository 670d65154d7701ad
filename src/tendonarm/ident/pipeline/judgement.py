"""The verdict of a contact identification, from its fits (:func:`contact_verdict`), of
the on-line estimate (:func:`judge_online`) and of a moving object (:func:`moved_object`).

The rules themselves are :func:`tendonarm.ident.diagnostics.verdict.judge`; here they
are given the numbers of one identification.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.contact_models.fitting import N_RANGE
from tendonarm.ident.contact_models.hunt_crossley import fit_hunt_crossley
from tendonarm.ident.diagnostics.units import JOINT, ContactUnits
from tendonarm.ident.diagnostics.verdict import (
    GOOD_FIT,
    MUCH_BETTER,
    Verdict,
    VerdictCode,
    angle_quantum,
    judge,
)
from tendonarm.ident.numerics import sum_of_products

__all__ = ["MOVED", "contact_floor", "contact_verdict", "judge_online", "moved_object"]


def contact_floor(ctx, seg, data, fit):
    """The residual the sensors explain for ``fit`` (:func:`~tendonarm.ident.diagnostics.
    sensor_floor.sensor_floor`), or None: a Kelvin-Voigt or Hunt-Crossley fit of
    quantized angle readings with a free-motion torque noise."""
    from tendonarm.ident.diagnostics.sensor_floor import sensor_floor
    from tendonarm.ident.offline.context import smooth_derivative

    if fit is None or fit.model not in ("kv", "hc") or not math.isfinite(seg.noise_std):
        return None
    quantum = angle_quantum(data.q)  # in contact: a slow motion shows every step
    if not (math.isfinite(quantum) and quantum > 0):
        return None
    f99 = getattr(ctx, "rate_f99", ctx.f99)
    speed, _ = smooth_derivative(ctx.q, ctx.T, f99 / 4.0)
    wide, _ = smooth_derivative(ctx.q, ctx.T, 2.0 * f99)
    idx = slice(*seg.segments[0]) if seg.n_segments == 1 else seg.index()
    return sensor_floor(fit, data, speed[idx], wide[idx], quantum=quantum, T=ctx.T, f99=f99,
                        noise_std=seg.noise_std)  # fmt: skip


def _penetration_steps(q: np.ndarray) -> tuple[float, float]:
    """Span of the angle readings in contact (central 90 %) in angle quanta, and the quantum."""
    quantum = angle_quantum(q)
    if not math.isfinite(quantum) or quantum <= 0:
        return math.inf, quantum
    lo, hi = np.quantile(q, [0.05, 0.95])
    return float(hi - lo) / quantum, quantum


def _missing_contact_angle(
    seg, data, chosen: str, offset: bool, fit_percent: float, units: ContactUnits = JOINT
) -> str | None:
    """Why a continuous Kelvin-Voigt fit with ``q_c = 0`` is poor when ``--offset`` mends it."""
    if not (seg.continuous and chosen == "kv" and not offset) or fit_percent >= GOOD_FIT:
        return None
    Ke, q_c, fit = _straight_law_with_offset(data.q, data.dq, data.y)
    if not (fit >= GOOD_FIT and Ke > 0):
        return None
    return (
        f"the force does not vanish at q = 0 (with the contact angle estimated: Ke = "
        f"{Ke:.4g}, q_c = {q_c:.4g} {units.angle}, fit {fit:.1f} %)"
    )


def _straight_law_with_offset(q, dq, y) -> tuple[float, float, float]:
    """``y = Ke (q - q_c) + De dq`` (De >= 0) from its 3 x 3 normal equations: Ke, q_c, fit [%].

    Sums only, no (N, 3) design matrix: it runs on a long log's verdict.
    """
    m = y.size
    s_q, s_dq, s_y = float(np.sum(q)), float(np.sum(dq)), float(np.sum(y))
    A = np.array([
        [sum_of_products(q, q), sum_of_products(q, dq), s_q],
        [sum_of_products(q, dq), sum_of_products(dq, dq), s_dq],
        [s_q, s_dq, float(m)],
    ])  # fmt: skip
    g = np.array([sum_of_products(q, y), sum_of_products(dq, y), s_y])
    theta = np.linalg.solve(A, g)
    if theta[1] < 0:  # De at its bound: the 2 x 2 problem in (Ke, c)
        keep = [0, 2]
        theta = np.zeros(3)
        theta[keep] = np.linalg.solve(A[np.ix_(keep, keep)], g[keep])
    yy = sum_of_products(y, y)
    rss = max(yy - 2.0 * theta @ g + theta @ A @ theta, 0.0)
    var = yy - s_y**2 / m
    fit = 100.0 * (1.0 - math.sqrt(rss / var)) if var > 0 else math.nan
    Ke = float(theta[0])
    return Ke, (-float(theta[2]) / Ke if Ke != 0 else math.nan), fit


def contact_verdict(
    chosen, seg, data, fit, base, alternative, selection, q_read, offset, units=JOINT,
    undetermined=None, floor=None,
):  # fmt: skip
    """The result's :class:`~tendonarm.ident.diagnostics.verdict.Verdict` (fit, bounds,
    resolution, rival). ``undetermined`` (:mod:`~tendonarm.ident.pipeline.uncertainty`),
    when given, is the ill-posedness judged on the reported intervals; a parameter at
    a bound that is binding is reported as binding instead. ``floor``
    (:func:`contact_floor`): a low fit whose residual the sensors explain is not poor."""
    q_in = q_read[seg.index()]
    # over the confirmed part: the onsets' ramps lag the stop's angle
    if not seg.continuous and math.isfinite(seg.threshold_on):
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
        missing = _missing_contact_angle(seg, data, chosen, offset, base.fit_percent, units)
        ill = "; ".join(undetermined) if undetermined and not missing else None
        verdict = judge(chosen, base.fit_percent, penetration_steps=steps, quantum=quantum,
                        other=other, rms=rms, whiteness=white, ill_posed=ill,
                        compared=selection is not None, units=units,
                        q_c_missing=missing)  # fmt: skip
    else:
        from tendonarm.ident.signals.whiteness import bartlett_test

        e = data.y - ref.yhat
        try:
            white = bartlett_test(e) if np.ptp(e) > 0 else None
        except TendonarmError:
            white = None
        binding = list(ref.binding)
        q_c_missing = _missing_contact_angle(seg, data, chosen, offset, ref.fit_percent, units)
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
                "the torque does not rise with the angle (it spans "
                f"{np.ptp(data.y):.3g} {units.torque} "
                "with no free-motion level to tell contact from)"
            )
        ill = ref.ill_posed
        if undetermined is not None:
            bound = {b.split(" ")[0] for b in (*ref.binding, *binding)}
            skip = bool(q_c_missing or no_contact)
            kept = [
                u
                for u in undetermined
                if not ("at its bound" in u and (skip or u.split(":")[0] in bound))
            ]
            ill = "; ".join(kept) if kept else None
        verdict = judge(
            chosen, ref.fit_percent, ill_posed=ill, binding=binding,
            no_contact=no_contact,
            penetration_steps=steps, quantum=quantum, other=other, rms=ref.rms, whiteness=white,
            compared=selection is not None, q_c_missing=q_c_missing,
            units=units, floor=floor,
        )  # fmt: skip
    return verdict


def judge_online(online: dict, data, fit, seg, verdict: Verdict) -> tuple[dict, Verdict]:
    """The on-line estimate's own fit of the contacts, against the off-line fit's.

    Its final (k, n, lambda) are held and only each segment's contact angle is fitted
    (as for a held-out segment): the fit % the on-line parameters can reach at best.
    A verdict that judged the off-line fit must not vouch for numbers it did not make.
    Returns the on-line summary with that ``fit_percent`` (a new dict; ``online`` is
    not changed) and the verdict.
    """
    fixed = {"k": online["k"], "n": online["n"], "lambda": online["lambda"],
             "torque_offset": fit.params.get("torque_offset", 0.0)}  # fmt: skip
    found = None
    if not all(math.isfinite(v) for v in fixed.values()):
        found = (VerdictCode.ONLINE_NOT_FINITE, "the on-line estimate is not finite")
    else:
        held = fit_hunt_crossley(data, fixed=fixed, n_range=(-math.inf, math.inf))
        online = {**online, "fit_percent": held.fit_percent}
        lo, hi = N_RANGE
        if not lo <= online["n"] <= hi:
            found = (
                VerdictCode.ONLINE_N_OUT_OF_RANGE,
                f"the on-line n = {online['n']:.4g} is outside the sane range [{lo}, {hi}]",
            )
        elif held.fit_percent < GOOD_FIT or fit.rms < MUCH_BETTER * held.rms:
            found = (
                VerdictCode.ONLINE_NOT_CONVERGED,
                f"the on-line estimate fits the contacts {held.fit_percent:.1f} % against the "
                f"off-line fit's {fit.fit_percent:.1f} % (k = {fit.params['k']:.4g}, n = "
                f"{fit.params['n']:.4g}, lambda = {fit.params['lambda']:.4g}): it has not "
                f"converged on this log ({online.get('n_contacts', '?')} contacts found, "
                f"{seg.n_segments} segmented off-line)",
            )
    if found is None:
        return online, verdict
    advice = "use {method=ls} for the off-line fit, or give the estimator a longer log"
    return online, Verdict.poor([(*found, advice)], "Hunt-Crossley on-line", verdict)


#: Largest displacement of the object during contact, as a share of the penetration's span,
#: for which the penetration from the surface's first place still is the contact's own.
MOVED = 0.01


def moved_object(result, t: np.ndarray, s: np.ndarray):
    """The identification of a movable object's contact, judged poor if the object moved.

    A penetration is measured from the surface's first place, so when the object
    moves during contact by more than :data:`MOVED` of the penetration's span, Ke and
    De describe the contact in series with the object's motion.

    Parameters
    ----------
    result : ContactIdentification
        The identification of the object's penetration and normal force.
    t : ndarray, shape (N,)
        Time of the object's position [s].
    s : ndarray, shape (N,)
        The object's position along the normal [m] (the ``object_s`` channel).

    Returns
    -------
    ContactIdentification
        ``result`` itself, or a new one whose verdict says that the object moved.
    """
    if result.no_contact:
        return result
    inside = np.zeros(t.size, bool)
    for t0, t1 in result.segmentation.times(result.t):
        inside |= (t >= t0) & (t <= t1)
    s = s[inside]
    span = float(np.ptp(result.q[result.segmentation.index()]))
    moved = float(np.ptp(s)) if s.size else 0.0
    if not moved > MOVED * span:
        return result
    reason = (
        f"the object moved {moved:.3g} m during contact, {100 * moved / span:.0f} % of the "
        "penetration's span: the penetration is measured from the surface's first place, so "
        "Ke and De describe the contact in series with the object's motion"
    )
    verdict = Verdict(
        VerdictCode.OBJECT_MOVED,
        f"poor: {reason}",
        "identify a movable object only while it stays put (environment.object_mass and "
        f"object_damping large) ({reason})",
        (reason, *result.verdict.reasons),
        (VerdictCode.OBJECT_MOVED, *result.verdict.codes),
    )
    return dataclasses.replace(result, verdict=verdict)
