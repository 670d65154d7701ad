"""Contact segmentation of a log: where the joint touches the environment, and the sensor offset.

Real contact is intermittent: the joint moves freely, touches, presses, leaves.
A contact model holds only inside contact, so a fit must be restricted to the
contact intervals, and the force sensor's no-contact reading (its offset, left
over after the start-up zeroing) must be removed first.

:func:`segment_contacts` does this in five steps:

1. **Is there free motion at all?** The lowest tenth of the torque samples is a
   candidate free-motion set; if it fails, the lowest twentieth, then fortieth
   (free motion can be brief: a pre-loaded spring that the joint leaves for a
   moment at the end of each stroke). A set is accepted as free motion when (a) the torque
   there does not follow the angle (its slope against the angle is below 0.3 of
   the slope in the upper half: a spring that is always loaded fails this), (b)
   the joint moves there (the set spans at least a tenth of the angle range,
   central 90 % of each: a
   torque held constant, as in a quasi-static ramp, fails this). Otherwise the log
   is one continuous contact.
2. **Offset and noise** of the free-motion torque: median and 1.4826 MAD.
3. **Hysteresis threshold** on the offset-corrected torque (the thesis's
   ``sp.Fthr``, a fixed 1 N there): contact begins above ``threshold_on`` and ends
   below ``threshold_off``. The default ``threshold_on`` is six noise standard
   deviations, at least 3 % of the 99th percentile of the corrected torque;
   ``threshold_off`` is 0.15 of it, so a contact is kept down to small forces.
   Contacts shorter than ``min_duration`` are dropped. Steps 2 and 3 are repeated
   (the offset and the noise are re-estimated from the samples outside contact and
   at least ``min_duration`` away from it) until the segments no longer change.
   The distance matters: the ramps into and out of a contact, below the
   thresholds, would widen the noise, which raises the threshold, which leaves
   more of the ramps outside (the TU/e spring run e never converged that way,
   its threshold growing from 0.04 to 0.36 Nm in six rounds).
4. **Consistency with the angle.** A contact is where the joint has entered the
   environment: a segment whose largest angle stays below the median angle at
   which the contacts begin is dropped (a torque bump in free space, e.g. an
   inertial artefact). If most free-motion samples do not lie at smaller angles
   than the contacts (a friction damper: the torque follows the velocity, not the
   position), the log is treated as one continuous contact, with a note: "most"
   is 70 % of the free-motion samples below the median angle in contact. The same
   holds when the joint moves mostly one way outside the contacts (the mean sign
   of its velocity there exceeds 0.75 in magnitude): free motion goes out and
   back, whereas a friction force changes with the direction of motion. With
   ``surface_known`` (a Cartesian object's penetration, where an approach and a
   press move one way) these two checks are not made.
5. **Onsets.** A contact is *confirmed* above ``threshold_on`` but *begins* where
   the torque last rose above ``threshold_off`` (both ends of a contact at the
   same level): the loading ramp, which shows where the surface is, belongs to the
   contact. Steps 1-4 decide on the confirmed contacts only.
6. **Guards.** Each segment (the samples a model is fitted to) takes ``guard``
   samples of the free motion on either side (default ``min_duration``, at most
   half the gap to the next contact) where its torque ramps from the free level (its
   edge below ``threshold_on``; a jump, as where a pre-loaded spring is left, gets
   none: a law without the jump would be fitted to it); ``mask`` stays the contact
   proper. Every
   contact law predicts no force outside the surface, so these samples cost a law
   nothing, but without them the samples fitted are chosen by the noisy torque:
   a contact starts and ends where the noise happened to lift the torque above
   ``threshold_off``, so its edges carry noise of one sign. On seeded
   Hunt-Crossley-with-unloading lever logs (scripts/materials_synthetic.py, 100
   seeds) that biased n by +1.4 % and m by +2.7 % (median), k by +4.4 %; with
   20 ms guards +0.2 %, +0.03 % and +1.4 %.

With ``contact_angle`` (the surface's angle is known, as in a simulated joint
contact: ``log.json``'s ``environment.q_c``) the contact is where the measured
angle is beyond it, not where the torque rises: a Kelvin-Voigt contact left
quickly pulls (``De dq < -Ke delta``), so its lowest torques are in contact and
steps 1-5 would read the log as one continuous contact. Runs shorter than
``min_duration`` are dropped, gaps shorter than it closed; the offset and noise
come from the samples away from contact. No guards: the angle, not the noisy
torque, chose the samples. But within one encoder step of ``q_c`` the reading cannot
tell which side the joint is on, and the torque can: a contact is widened by the sample
before it (and the one after it) when that sample reads within a step of ``q_c`` and its
torque is beyond six noise sigmas. A contact entered at speed jumps by ``De dq`` at its
first sample, the one that carries most of the damping; arm1x2's 2.5 s step entered at
0.42 rad/s and its first sample in contact read 0.4 step below ``q_c``, so the contact
began one sample late and De came out 3.740 [3.713, 3.767] for the true 3.848 (with the
sample, 3.859 [3.772, 3.945]).

The environment pushes back while ``q > q_c`` (design.md section 2); a sensor
that reads compression as negative torque must be flipped by the user.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm._jit import jit
from tendonarm.ident.options import OptionError
from tendonarm.ident.segmentation.thresholds import (
    CONSISTENT_SHARE,
    FREE_ANGLE_SHARE,
    FREE_QUANTILES,
    FREE_SLOPE_RATIO,
    OFF_SHARE,
    ON_MIN_SHARE,
    ON_SIGMAS,
    ONE_WAY_SHARE,
)

__all__ = ["CONTACT_MODES", "ContactSegmentation", "segment_contacts"]

#: Values of ``contact=`` (``--contact``).
CONTACT_MODES = ("auto", "all")


@dataclass(frozen=True, eq=False)
class ContactSegmentation:
    """Where a log is in contact.

    Attributes
    ----------
    mode : str
        "auto" (detected) or "all" (the whole log taken as contact).
    mask : ndarray of bool, shape (N,)
        True inside contact.
    segments : tuple of (int, int)
        Sample ranges ``[start, stop)`` of the contacts, in time order, each with its
        guards of free motion (the samples a model is fitted to; step 6).
    torque_offset : float
        The force sensor's no-contact reading [Nm] (0 when the log has no free motion).
    noise_std : float
        Standard deviation of the no-contact torque [Nm] (NaN without free motion).
    threshold_on, threshold_off : float
        Hysteresis thresholds on the offset-corrected torque [Nm] (NaN for "all",
        for a continuous contact and for contacts found from a known surface angle).
    continuous : bool
        No free motion was found (or ``mode="all"``): one segment, the whole log.
    notes : list of str
        What was decided and why (dropped segments, continuous contact).
    """

    mode: str
    mask: np.ndarray = field(repr=False)
    segments: tuple[tuple[int, int], ...]
    torque_offset: float
    noise_std: float
    threshold_on: float
    threshold_off: float
    continuous: bool
    notes: list[str] = field(default_factory=list)

    @property
    def fraction(self) -> float:
        """Share of the samples in contact [-]."""
        return float(np.count_nonzero(self.mask)) / max(self.mask.size, 1)

    @property
    def contacts(self) -> list[tuple[int, int]]:
        """Sample ranges ``[start, stop)`` of the contacts proper (``mask``), without the
        guards of ``segments``."""
        return _runs(self.mask)

    @property
    def n_segments(self) -> int:
        """Number of contact segments."""
        return len(self.segments)

    def segment_ids(self) -> np.ndarray:
        """Segment number of each in-contact sample, shape (n_contact,), in time order."""
        return np.concatenate(
            [np.full(b - a, i, dtype=np.int64) for i, (a, b) in enumerate(self.segments)]
        )

    def index(self) -> np.ndarray:
        """Sample numbers of the in-contact samples, shape (n_contact,)."""
        return np.concatenate([np.arange(a, b) for a, b in self.segments])

    def times(self, t: Any) -> list[list[float]]:
        """Start and end time of each segment [s], ``[[t0, t1], ...]``."""
        t = np.asarray(t, dtype=float)
        return [[float(t[a]), float(t[b - 1])] for a, b in self.segments]


@jit
def _hysteresis(x, on, off, out):
    """Contact flag with hysteresis: enter above ``on``, leave below ``off`` (in place)."""
    inside = False
    for i in range(x.shape[0]):
        if inside:
            if x[i] < off:
                inside = False
        elif x[i] > on:
            inside = True
        out[i] = inside


def _with_onsets(x: np.ndarray, runs: list[tuple[int, int]], off: float) -> list[tuple[int, int]]:
    """Each run started back where ``x`` last rose above ``off`` (not before the previous run)."""
    out: list[tuple[int, int]] = []
    prev = 0
    for a, b in runs:
        below = np.flatnonzero(x[prev:a] <= off)
        a = prev + int(below[-1]) + 1 if below.size else prev
        out.append((a, b))
        prev = b
    return out


def _away_from(mask: np.ndarray, guard: int) -> np.ndarray:
    """Samples outside ``mask`` and at least ``guard`` samples from it (both ways)."""
    near = np.convolve(mask.astype(np.int8), np.ones(2 * guard + 1, np.int8), "same") > 0
    away = ~near
    return away if np.count_nonzero(away) >= 20 else ~mask


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(
        zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True)
    )


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    dx = x - x.mean()
    den = float(np.einsum("i,i->", dx, dx))
    return float(np.einsum("i,i->", dx, y - y.mean())) / den if den > 0 else 0.0


def _spread(x: np.ndarray) -> float:
    """Range of the central 90 % of ``x`` (an encoder glitch does not widen it)."""
    lo, hi = np.quantile(x, [0.05, 0.95])
    return float(hi - lo)


def _free_motion(q: np.ndarray, tau: np.ndarray) -> tuple[float | None, np.ndarray | None, str]:
    """The share of the lowest torques that is free motion and their mask, or None, None
    and why not (step 1)."""
    # what the candidates are measured against: the angle range, the upper half's slope
    span = _spread(q)
    hi = tau >= np.quantile(tau, 0.5)
    s_hi = _slope(q[hi], tau[hi])
    first_why = ""
    for share in FREE_QUANTILES:
        lo = tau <= np.quantile(tau, share)
        why = _not_free(q, tau, lo, span, s_hi)
        if not why:
            return share, lo, ""
        first_why = first_why or why
    return None, None, first_why


def _not_free(q: np.ndarray, tau: np.ndarray, lo: np.ndarray, span: float, s_hi: float) -> str:
    """Why the samples ``lo`` are not free motion ("" when they are).

    ``span``: the angle range (:func:`_spread`); ``s_hi``: the torque's slope against
    the angle over the upper half of the torques.
    """
    share = _spread(q[lo]) / span if span > 0 else 0.0
    if share < FREE_ANGLE_SHARE:
        return (
            f"the lowest torques occur over {100 * share:.0f} % of the angle range only "
            "(no free motion)"
        )
    ratio = _slope(q[lo], tau[lo]) / s_hi if s_hi != 0 else math.inf
    if not abs(ratio) < FREE_SLOPE_RATIO:
        return f"even the lowest torques follow the angle (slope {ratio:.2f} of the contact's)"
    return ""


def _no_contact(threshold, on, peak, min_duration) -> OptionError:
    if threshold is None:
        return OptionError(
            f"no contact found: the torque never rises {on:.4g} Nm (six noise standard "
            "deviations) above its free level for "
            f"{min_duration * 1e3:g} ms; nothing to identify (give {{contact_threshold}}, or "
            "{contact=all} if the log is in contact throughout)"
        )
    if peak <= on:
        return OptionError(
            f"{{contact_threshold}} {on:g} Nm is above the largest offset-corrected torque "
            f"{peak:.4g} Nm: no contact found; give a smaller threshold or {{contact=all}}"
        )
    return OptionError(
        f"{{contact_threshold}} {on:g} Nm: no contact lasts {min_duration * 1e3:g} ms above it; "
        "give a smaller threshold or {contact=all}"
    )


def _check_mode_and_threshold(mode: str, threshold: float | None) -> None:
    """Refuse an unknown ``contact`` mode or an impossible ``contact_threshold``."""
    if mode not in CONTACT_MODES:
        raise OptionError(f"{{contact}} must be one of {', '.join(CONTACT_MODES)}, got {mode!r}")
    if threshold is not None and not (math.isfinite(threshold) and threshold > 0):
        raise OptionError(f"{{contact_threshold}} must be a positive torque [Nm], got {threshold}")
    if threshold is not None and mode == "all":
        raise OptionError("{contact_threshold} applies to {contact=auto}, not {contact=all}")


def _not_separated_by_the_angle(q, in_contact, direction) -> str | None:
    """Why the torque's contacts are not contacts by the angle (or None when they are)."""
    below = float(np.mean(q[~in_contact] < np.median(q[in_contact])))
    if below < CONSISTENT_SHARE:
        return (
            f"only {100 * below:.0f} % of the low-torque samples lie at smaller angles than "
            "the median angle in contact, so the torque does not separate into contact and "
            "free motion by the angle"
        )
    way = abs(float(np.mean(direction[~in_contact])))
    if way > ONE_WAY_SHARE:
        return (
            f"the joint moves one way in {100 * way:.0f} % of the low-torque samples; free "
            "motion goes both ways, a torque that follows the direction of motion is "
            "friction, not contact"
        )
    return None


def segment_contacts(
    t: Any,
    q: Any,
    tau: Any,
    *,
    mode: str = "auto",
    threshold: float | None = None,
    min_duration: float = 0.02,
    surface_known: bool = False,
    contact_angle: float | None = None,
    guard: float | None = None,
) -> ContactSegmentation:
    """Contact intervals and sensor offset of a log (module docstring).

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (increasing), joint angle [rad] (the environment entered towards +q),
        measured external torque [Nm] (compression positive).
    mode : {"auto", "all"}
        "all": the whole log is one contact, no offset is estimated (today's
        behaviour, for a continuously loaded environment).
    threshold : float, optional
        ``threshold_on`` [Nm] on the offset-corrected torque; default six noise
        standard deviations. ``threshold_off`` is 0.15 of it.
    min_duration : float
        Shortest contact kept [s].
    surface_known : bool
        q is a penetration into a known surface: no friction checks (step 4).
    contact_angle : float, optional
        The surface's angle [rad] where it is known: contact is ``q > contact_angle``
        (module docstring), not found from the torque.
    guard : float, optional
        Free motion fitted with each contact on either side [s] (step 6); default
        ``min_duration``, 0 for none (none with ``contact_angle``).

    Returns
    -------
    ContactSegmentation

    Raises
    ------
    TendonarmError
        For an unknown mode, a threshold that is not a positive number, or one
        that no sample exceeds (no contact at all).

    See Also
    --------
    identify_contact : the identification that fits the segments.
    hunt_crossley_causal : finds its contacts causally, with the same thresholds.
    """
    _check_mode_and_threshold(mode, threshold)
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    tau = np.asarray(tau, dtype=float)
    n = tau.size

    def whole(notes):
        return ContactSegmentation(
            mode, np.ones(n, dtype=bool), ((0, n),), 0.0, math.nan, math.nan, math.nan, True,
            notes,
        )  # fmt: skip

    if mode == "all":
        return whole([])
    T = float((t[-1] - t[0]) / max(n - 1, 1))
    n_min = max(2, math.ceil(min_duration / T))
    n_guard = n_min if guard is None else max(0, round(guard / T))
    if contact_angle is not None:  # chosen by the angle, not the noisy torque: no guards
        return _beyond_surface(q, tau, float(contact_angle), n_min, 0, whole)
    _, lo, why = _free_motion(q, tau)
    if lo is None:
        if threshold is not None:
            raise OptionError(
                f"{{contact_threshold}} {threshold:g} Nm: the log has no free motion to "
                f"measure it from ({why}); leave it out or use {{contact=all}}"
            )
        return whole([f"continuous contact: {why}"])
    w = max(1, n_min // 2)  # direction of motion over +-10 ms (the encoder steps)
    direction = np.zeros(n)
    direction[w:-w] = np.sign(q[2 * w :] - q[: -2 * w])
    offset = float(np.median(tau[lo]))
    sigma = 1.4826 * float(np.median(np.abs(tau[lo] - offset)))
    mask = np.zeros(n, dtype=bool)
    raw = np.empty(n, dtype=np.bool_)
    segments: list[tuple[int, int]] = []
    notes: list[str] = []
    for it in range(6):
        x = tau - offset
        p99 = float(np.quantile(x, 0.99))
        on = threshold if threshold is not None else max(ON_SIGMAS * sigma, ON_MIN_SHARE * p99)
        off = OFF_SHARE * on
        _hysteresis(x, on, off, raw)
        found = [(a, b) for a, b in _runs(raw) if b - a >= n_min]
        if not found and it > 0:  # re-estimated from the samples outside contact
            return whole(["continuous contact: the torque outside the contacts is not steady"])
        if not found:
            raise _no_contact(threshold, on, float(x.max()), min_duration)
        q_onset = float(np.median([q[a] for a, _ in found]))
        kept = [(a, b) for a, b in found if float(q[a:b].max()) >= q_onset]
        dropped = len(found) - len(kept)
        new = np.zeros(n, dtype=bool)
        for a, b in kept:
            new[a:b] = True
        if np.count_nonzero(~new) < n_min:
            return whole(["continuous contact: the torque never returns to its free level"])
        why = None if surface_known else _not_separated_by_the_angle(q, new, direction)
        if why is not None:
            return whole([f"continuous contact: {why}"])
        converged = np.array_equal(new, mask)
        mask = new
        segments = kept
        free_level = _away_from(mask, n_min)
        offset = float(np.median(tau[free_level]))
        sigma = 1.4826 * float(np.median(np.abs(tau[free_level] - offset)))
        if converged:
            break
    if dropped:
        notes.append(
            f"{dropped} torque rise(s) dropped: the joint stayed below the angle at which "
            "the contacts begin (not a contact)"
        )
    if not converged and threshold is None:
        notes += _unsettled(tau - offset, sigma, on)
    # the onsets last: the offset, the noise and the checks above see confirmed contacts only
    segments = _with_onsets(tau - offset, segments, off)
    mask = np.zeros(n, dtype=bool)
    for a, b in segments:
        mask[a:b] = True
    guarded = _guarded(segments, n, n_guard, tau - offset, on)
    return ContactSegmentation(mode, mask, guarded, offset, sigma, on, off, False, notes)


def _guarded(segments: list[tuple[int, int]], n: int, guard: int, x=None, on=math.inf) -> tuple:
    """Each segment widened by ``guard`` samples both ways, at most half of each gap (step 6);
    with the corrected torque ``x``, only at an edge whose torque is below ``on`` (a ramp,
    not a jump: a pre-loaded spring is left at its pre-load)."""
    out = []
    for i, (a, b) in enumerate(segments):
        lo = 0 if i == 0 else (segments[i - 1][1] + a) // 2
        hi = n if i == len(segments) - 1 else (b + segments[i + 1][0] + 1) // 2
        ga = guard if x is None or x[a] < on else 0
        gb = guard if x is None or x[b - 1] < on else 0
        out.append((max(lo, a - ga), min(hi, b + gb)))
    return tuple(out)


def _beyond_surface(q, tau, q_c, n_min, guard, whole) -> ContactSegmentation:
    """The contacts where the angle is beyond a known surface angle ``q_c`` (module docstring)."""
    inside = q > q_c
    runs = _runs(inside)
    for (_, b), (a, _) in itertools.pairwise(runs):  # close the gaps shorter than n_min
        if a - b < n_min:
            inside[b:a] = True
    runs = [(a, b) for a, b in _runs(inside) if b - a >= n_min]
    note = f"contacts where the angle exceeds the known surface angle {q_c:.6g} rad"
    mask = np.zeros(q.size, dtype=bool)
    for a, b in runs:
        mask[a:b] = True
    if not runs:
        raise OptionError(
            f"no contact found: the angle never exceeds the known surface angle {q_c:.6g} rad "
            f"for {n_min} samples; nothing to identify"
        )
    free = _away_from(mask, n_min)
    if np.count_nonzero(~mask) < n_min:
        return whole([f"continuous contact: {note} throughout"])
    offset = float(np.median(tau[free]))
    sigma = 1.4826 * float(np.median(np.abs(tau[free] - offset)))
    runs = _within_a_step(q, tau - offset, q_c, ON_SIGMAS * sigma, runs)
    mask[:] = False
    for a, b in runs:
        mask[a:b] = True
    return ContactSegmentation(
        "auto", mask, _guarded(runs, q.size, guard), offset, sigma, math.nan, math.nan, False,
        [note + " (not where the torque rises)"],
    )  # fmt: skip


def _encoder_step(q: np.ndarray) -> float:
    """The smallest non-zero change of an angle's readings [rad] (its encoder step, for a
    quantized angle; a tiny number for a smooth one)."""
    d = np.abs(np.diff(q))
    d = d[d > 1e-12]
    return float(d.min()) if d.size else 0.0


def _within_a_step(q, x, q_c, on, runs):
    """Each contact widened by the sample before it and the one after it when that sample's
    reading is within one encoder step of ``q_c`` and its corrected torque ``x`` exceeds
    ``on`` in magnitude (module docstring, the known surface angle)."""
    step = _encoder_step(q)
    near = (np.abs(q - q_c) <= step) & (np.abs(x) > on)
    out = []
    for i, (a, b) in enumerate(runs):
        lo = runs[i - 1][1] if i else 0
        hi = runs[i + 1][0] if i + 1 < len(runs) else q.size
        a = a - 1 if a - 1 >= lo and near[a - 1] else a
        b = b + 1 if b < hi and near[b] else b
        out.append((a, b))
    return out


def _unsettled(x: np.ndarray, sigma: float, on: float) -> list[str]:
    """A note when the default threshold would still move by over 5 % in another round."""
    nxt = max(ON_SIGMAS * sigma, ON_MIN_SHARE * float(np.quantile(x, 0.99)))
    if abs(nxt / on - 1.0) <= 0.05:
        return []
    return [
        f"the contact threshold had not settled after six rounds ({on:.4g} Nm, the next "
        f"round {nxt:.4g} Nm): the free motion is hard to tell from the contacts' edges; "
        "give --contact-threshold"
    ]
