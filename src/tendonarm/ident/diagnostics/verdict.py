"""Verdicts: whether an identified contact model is supported by the data.

Every contact identification ends in ``"good"`` or ``"poor: <reason>"``, and a
poor one comes with one ``warning: ...`` line saying what to try. The reasons,
checked in this order (all that apply are kept in ``reasons``; the first one is
the verdict's):

0. **no contact found**: the log shows no free motion, yet the torque does not
   rise with the angle (Ke >= 0 binding in continuous contact): nothing pressed;
1. **ill-posed**: two parameters are not separable (correlation beyond 0.999)
   or one is not determined (relative standard deviation beyond 0.3), e.g.
   Hunt-Crossley on a log whose penetration hardly varies;
2. **too stiff for the sensor's resolution**: the penetration in contact spans
   fewer than :data:`MIN_ENCODER_STEPS` angle quanta while the fit is below
   :data:`GOOD_FIT` (a rigid stop: the torque rises at a constant angle reading);
3. **a binding bound**: the data ask for an unphysical value (releasing the
   bound would improve the fit by more than a point);
4. **low fit**: below :data:`GOOD_FIT` % (NRMSE of the in-contact torque), unless the
   residual is what the sensors explain: within
   :data:`~tendonarm.ident.diagnostics.sensor_floor.FLOOR_MARGIN` of the floor a correct
   law leaves behind the torque noise and the angle's quantization
   (:mod:`~tendonarm.ident.diagnostics.sensor_floor`; a small force over a slow press
   gives a low NRMSE fit even to the true law);
5. **another model explains the data much better**: its residual RMS is below
   :data:`MUCH_BETTER` of this one's.

Residual whiteness (Bartlett's test) is reported with a low fit but never makes
a verdict poor on its own: a force sensor with a low-pass filter (40 Hz on the
TU/e lever) leaves coloured residuals even behind a correct model.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.ident.diagnostics.units import JOINT, ContactUnits
from tendonarm.ident.options import Spelling, python_spelling, render

__all__ = [
    "GOOD",
    "GOOD_FIT",
    "MIN_ENCODER_STEPS",
    "MUCH_BETTER",
    "Verdict",
    "VerdictCode",
    "angle_quantum",
    "judge",
]

#: Lowest fit of a good result [%].
GOOD_FIT = 80.0

#: Fewest angle quanta the penetration must span for a stiffness to be resolved.
MIN_ENCODER_STEPS = 100

#: Another model is "much better" when its residual RMS is below this share of ours.
MUCH_BETTER = 0.67

_MODEL_NAMES = {
    "kv": "Kelvin-Voigt", "hc": "Hunt-Crossley", "sls": "the standard linear solid",
    "hcu": "Hunt-Crossley with unloading", "zhc": "Zener with a Hunt-Crossley spring",
}  # fmt: skip


class VerdictCode(enum.StrEnum):
    """What a verdict found, as a code (like :class:`scipy.optimize.OptimizeResult`'s
    ``status``): ``GOOD``, or the reason of a poor one (module docstring).

    The value is the code's name in JSON (``verdict_code``, ``verdict_reason_codes``).
    """

    GOOD = "good"
    Q_C_MISSING = "q_c_missing"
    NO_CONTACT = "no_contact"
    ILL_POSED = "ill_posed"
    TOO_STIFF = "too_stiff_for_resolution"
    BINDING_BOUND = "binding_bound"
    LOW_FIT = "low_fit"
    OTHER_MODEL_BETTER = "other_model_better"
    ONLINE_NOT_FINITE = "online_not_finite"
    ONLINE_N_OUT_OF_RANGE = "online_n_out_of_range"
    ONLINE_NOT_CONVERGED = "online_not_converged"
    ONLINE_NOISY_REGRESSOR = "online_noisy_regressor"
    OBJECT_MOVED = "object_moved"
    NOT_SAME_MATERIAL = "not_same_material"


@dataclass(frozen=True)
class Verdict:
    """The judgement of a result: a code, its reason, and what to try.

    Attributes
    ----------
    code : VerdictCode
        :attr:`VerdictCode.GOOD`, or the code of the first reason.
    text : str
        ``"good"`` or ``"poor: <reason>"``.
    advice : str or None
        What to try, for a poor verdict: a message template whose parameter
        references (``{offset=True}``) the caller spells
        (:func:`tendonarm.ident.options.render`); :attr:`warning` spells them as Python does.
    reasons : tuple of str
        Every reason that applies, first the verdict's.
    codes : tuple of VerdictCode
        The code of each reason.

    See Also
    --------
    judge : the rules that make one.
    """

    code: VerdictCode
    text: str
    advice: str | None = None
    reasons: tuple[str, ...] = ()
    codes: tuple[VerdictCode, ...] = ()

    @property
    def good(self) -> bool:
        """True for a good verdict."""
        return self.code is VerdictCode.GOOD

    @property
    def warning(self) -> str | None:
        """What to try (a poor verdict), with the parameters named as in Python."""
        return self.warning_in(python_spelling)

    def warning_in(self, spell: Spelling) -> str | None:
        """What to try, with the parameters spelled by ``spell`` (None for a good verdict).

        Parameters
        ----------
        spell : callable
            ``spell(name, value) -> str`` (:mod:`tendonarm.ident.options`).

        Returns
        -------
        str or None
        """
        return None if self.advice is None else render(self.advice, spell)

    @classmethod
    def poor(cls, found: list, context: str, earlier: Verdict | None = None) -> Verdict:
        """A poor verdict from ``(code, reason, advice)`` triples, first the verdict's.

        Parameters
        ----------
        found : list of (VerdictCode, str, str)
            The reasons that apply, each with its code and its advice template.
        context : str
            Who is judged (``"Kelvin-Voigt"``): the advice ends with ``(context: reason)``.
        earlier : Verdict, optional
            A verdict whose reasons follow these (a later check added to an earlier one).

        Returns
        -------
        Verdict
        """
        code, reason, advice = found[0]
        before = () if earlier is None else earlier.reasons
        before_codes = () if earlier is None else earlier.codes
        return cls(
            code,
            f"poor: {reason}",
            f"{advice} ({context}: {reason})",
            (*(r for _, r, _ in found), *before),
            (*(c for c, _, _ in found), *before_codes),
        )


GOOD = Verdict(VerdictCode.GOOD, "good")


def angle_quantum(q: Any) -> float:
    """Smallest step of the angle readings [rad] (the encoder's resolution), or NaN.

    The 5th percentile of the positive differences between the sorted distinct
    readings; NaN when the readings are not quantized (more distinct values
    than a tenth of the samples, e.g. after interpolation).
    """
    u = np.unique(np.asarray(q, dtype=float))
    if u.size < 3 or u.size > 0.1 * np.size(q):
        return math.nan
    d = np.diff(u)
    d = d[d > 0]
    return float(np.quantile(d, 0.05)) if d.size else math.nan


def judge(
    model: str,
    fit_percent: float,
    *,
    ill_posed: str | None = None,
    no_contact: str | None = None,
    binding: list | tuple = (),
    penetration_steps: float = math.inf,
    quantum: float = math.nan,
    other: tuple[str, float, float] | None = None,
    rms: float = math.nan,
    whiteness: Any = None,
    compared: bool = False,
    q_c_missing: str | None = None,
    units: ContactUnits = JOINT,
    floor: Any = None,
) -> Verdict:
    """Verdict of a fitted contact model (module docstring).

    Parameters
    ----------
    model : {"kv", "hc", "sls", "hcu", "zhc"}
    fit_percent : float
        In-contact NRMSE fit [%].
    ill_posed : str, optional
        Why the parameters are not determined.
    no_contact : str, optional
        Why the log shows no contact at all.
    binding : sequence of str
        Binding bounds.
    penetration_steps : float
        Angle span in contact, in angle quanta.
    quantum : float
        The angle quantum [rad].
    other : (model, fit_percent, rms), optional
        The other model's fit of the same samples.
    rms : float
        This model's residual RMS [Nm].
    whiteness : BartlettResult, optional
    compared : bool
        Both models were fitted and compared (``--model auto``): a low fit is then
        not mended by another model.
    q_c_missing : str, optional
        Why a fit with ``q_c = 0`` fails where one with the contact angle would not.
    units : ContactUnits, optional
        The units the reasons state (default joint: rad, Nm).
    floor : SensorFloor, optional
        The residual the sensors explain
        (:func:`~tendonarm.ident.diagnostics.sensor_floor.sensor_floor`): a low fit with
        ``rms`` within its margin is not a reason.

    Returns
    -------
    Verdict
    """
    name = _MODEL_NAMES[model]
    reasons: list[tuple[VerdictCode, str, str]] = []
    if q_c_missing:
        reasons.append((
            VerdictCode.Q_C_MISSING,
            f"q_c = 0 does not fit: {q_c_missing}",
            "estimate the contact angle with {offset=True}",
        ))  # fmt: skip
    if no_contact:
        reasons.append((
            VerdictCode.NO_CONTACT,
            f"no contact found: {no_contact}",
            "this log has no contact to identify; check the columns (is compression "
            "positive?) or record one that presses into the environment",
        ))  # fmt: skip
    if ill_posed:
        reasons.append((
            VerdictCode.ILL_POSED,
            f"ill-posed, {ill_posed}",
            "excite the contact over a wider range of penetration"
            + (", or fit {model=kv}" if model != "kv" else ""),
        ))  # fmt: skip
    fit_low = not (math.isfinite(fit_percent) and fit_percent >= GOOD_FIT)
    if fit_low and penetration_steps < MIN_ENCODER_STEPS:
        reasons.append((
            VerdictCode.TOO_STIFF,
            f"the contact is too stiff for the angle sensor's resolution (the penetration "
            f"spans {penetration_steps:.0f} steps of {quantum:.3g} {units.angle})",
            "a stiffer-than-resolvable contact: measure the penetration with a finer "
            "sensor, or treat the environment as rigid",
        ))  # fmt: skip
    for b in binding:
        reasons.append((
            VerdictCode.BINDING_BOUND,
            f"a physical bound is binding: {b}",
            f"the data ask for unphysical {name} parameters; try another {{model}}",
        ))  # fmt: skip
    limited = fit_low and floor is not None and floor.explains(rms, fit_percent)
    if fit_low and not limited:
        fit_text = "n/a" if not math.isfinite(fit_percent) else f"{fit_percent:.1f} %"
        white = ""
        if whiteness is not None and not whiteness.passed:
            white = f", residuals not white (Bartlett {whiteness.statistic:.2f})"
        advice = (
            "none of Kelvin-Voigt, Hunt-Crossley and the hysteretic laws describes this "
            "environment; check the "
            "columns and {contact}"
            if compared
            else f"{name} does not describe this environment; try {{model=auto}}, check the "
            "columns and {contact}"
        )
        reasons.append((VerdictCode.LOW_FIT, f"fit {fit_text} < {GOOD_FIT:g} %{white}", advice))
    if other is not None and math.isfinite(rms) and rms > 0:
        o_model, o_fit, o_rms = other
        if math.isfinite(o_rms) and o_rms < MUCH_BETTER * rms:
            o_name = _MODEL_NAMES[o_model]
            reasons.append((
                VerdictCode.OTHER_MODEL_BETTER,
                f"{o_name} explains the data much better (fit {o_fit:.1f} % vs "
                f"{fit_percent:.1f} %)",
                f"use {{model={o_model}}}",
            ))  # fmt: skip
    if not reasons:
        return GOOD
    return Verdict.poor(reasons, name)
