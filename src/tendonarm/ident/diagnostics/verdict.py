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
4. **low fit**: below :data:`GOOD_FIT` % (NRMSE of the in-contact torque);
5. **another model explains the data much better**: its residual RMS is below
   :data:`MUCH_BETTER` of this one's.

Residual whiteness (Bartlett's test) is reported with a low fit but never makes
a verdict poor on its own: a force sensor with a low-pass filter (40 Hz on the
TU/e lever) leaves coloured residuals even behind a correct model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["GOOD_FIT", "MIN_ENCODER_STEPS", "MUCH_BETTER", "Verdict", "angle_quantum", "judge"]

#: Lowest fit of a good result [%].
GOOD_FIT = 80.0

#: Fewest angle quanta the penetration must span for a stiffness to be resolved.
MIN_ENCODER_STEPS = 100

#: Another model is "much better" when its residual RMS is below this share of ours.
MUCH_BETTER = 0.67

_MODEL_NAMES = {"kv": "Kelvin-Voigt", "hc": "Hunt-Crossley"}


@dataclass(frozen=True)
class Verdict:
    """The judgement of a result.

    Attributes
    ----------
    text : str
        ``"good"`` or ``"poor: <reason>"``.
    warning : str or None
        What to try, for a poor verdict (printed as ``warning: ...``).
    reasons : list of str
        Every reason that applies.
    """

    text: str
    warning: str | None = None
    reasons: list = field(default_factory=list)

    @property
    def good(self) -> bool:
        """True for a good verdict."""
        return self.text == "good"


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
) -> Verdict:
    """Verdict of a fitted contact model (module docstring).

    Parameters
    ----------
    model : {"kv", "hc"}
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

    Returns
    -------
    Verdict
    """
    name = _MODEL_NAMES[model]
    reasons: list[tuple[str, str]] = []
    if q_c_missing:
        reasons.append((
            f"q_c = 0 does not fit: {q_c_missing}",
            "estimate the contact angle with --offset",
        ))  # fmt: skip
    if no_contact:
        reasons.append((
            f"no contact found: {no_contact}",
            "this log has no contact to identify; check the columns (is compression "
            "positive?) or record one that presses into the environment",
        ))  # fmt: skip
    if ill_posed:
        reasons.append((
            f"ill-posed, {ill_posed}",
            "excite the contact over a wider range of penetration"
            + (", or fit --model kv" if model == "hc" else ""),
        ))  # fmt: skip
    fit_low = not (math.isfinite(fit_percent) and fit_percent >= GOOD_FIT)
    if fit_low and penetration_steps < MIN_ENCODER_STEPS:
        reasons.append((
            f"the contact is too stiff for the angle sensor's resolution (the penetration "
            f"spans {penetration_steps:.0f} steps of {quantum:.3g} rad)",
            "a stiffer-than-resolvable contact: measure the penetration with a finer "
            "sensor, or treat the environment as rigid",
        ))  # fmt: skip
    for b in binding:
        reasons.append((
            f"a physical bound is binding: {b}",
            f"the data ask for unphysical {name} parameters; try another --model",
        ))  # fmt: skip
    if fit_low:
        fit_text = "n/a" if not math.isfinite(fit_percent) else f"{fit_percent:.1f} %"
        white = ""
        if whiteness is not None and not whiteness.passed:
            white = f", residuals not white (Bartlett {whiteness.statistic:.2f})"
        advice = (
            "neither Kelvin-Voigt nor Hunt-Crossley describes this environment; check the "
            "columns and --contact"
            if compared
            else f"{name} does not describe this environment; try --model auto, check the "
            "columns and --contact"
        )
        reasons.append((f"fit {fit_text} < {GOOD_FIT:g} %{white}", advice))
    if other is not None and math.isfinite(rms) and rms > 0:
        o_model, o_fit, o_rms = other
        if math.isfinite(o_rms) and o_rms < MUCH_BETTER * rms:
            o_name = _MODEL_NAMES[o_model]
            reasons.append((
                f"{o_name} explains the data much better (fit {o_fit:.1f} % vs "
                f"{fit_percent:.1f} %)",
                f"use --model {o_model}",
            ))  # fmt: skip
    if not reasons:
        return Verdict("good")
    return Verdict(
        f"poor: {reasons[0][0]}",
        f"{reasons[0][1]} ({name}: {reasons[0][0]})",
        [r for r, _ in reasons],
    )
