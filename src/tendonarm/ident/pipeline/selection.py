"""``model="auto"`` over every contact model: held-out segments, then only what is determined.

:func:`select_contact_model` fits every model of :data:`AUTO_ORDER` to the contact
samples, and each one again on half of the segments to predict the other half
(two folds, only the held-out segments' contact angles fitted:
:func:`~tendonarm.ident.contact_models.cross_validate` for Kelvin-Voigt and
Hunt-Crossley, :func:`held_out_rms` for the laws of :mod:`tendonarm.ident.materials`).
It starts from the simplest, Kelvin-Voigt, and moves to a richer model (more material
parameters) only when both hold:

- it is **materially better on held-out data**: its held-out RMS error is below
  ``1 - HELD_OUT_GAIN`` of the model kept so far (:data:`HELD_OUT_GAIN` = 5 %: a few
  per cent is what a free extra parameter buys on a filtered force sensor, measured on
  the TU/e springs: Hunt-Crossley with n at its bound 0.5 was 2 % better than
  Kelvin-Voigt);
- its parameters are **determined**: none at a physical bound, none with a relative
  sandwich standard deviation above 0.3, no pair correlated beyond 0.999
  (:func:`undetermined`, the list the result's verdict reports).

Every model's held-out RMS, BIC and undetermined parameters are kept in the
selection, with the reason of the choice.
"""

from __future__ import annotations

import math

from tendonarm.ident.contact_models.fitting import ContactData
from tendonarm.ident.contact_models.validation import cross_validate, held_out_folds

__all__ = ["AUTO_ORDER", "HELD_OUT_GAIN", "held_out_rms", "select_contact_model", "undetermined"]

#: The models ``auto`` compares, simplest first (material parameters: 2, 3, 3, 5; zhc 4 and
#: the sensor's inertia).
AUTO_ORDER = ("kv", "hc", "sls", "hcu", "zhc")

#: Least relative cut of the held-out RMS error for which a richer model is kept.
HELD_OUT_GAIN = 0.05

_MATERIAL = ("sls", "hcu", "zhc")


def held_out_rms(data: ContactData, model: str, T: float | None = None,
                 intermittent: bool = True) -> float:  # fmt: skip
    """RMS torque error [Nm] of a hysteretic law on held-out segments (two folds).

    As :func:`~tendonarm.ident.contact_models.cross_validate`: the law is fitted
    on one fold's segments; on the other fold only each segment's surface angle
    is fitted.

    Parameters
    ----------
    data : ContactData
        The samples in contact.
    model : {"sls", "hcu", "zhc", "kv"}
        A law of :data:`tendonarm.ident.materials.models.LAWS`.
    T : float, optional
        Sample time [s].
    intermittent : bool
        The contacts are separated by free motion. False: one continuous contact cut
        into blocks, whose offset a law with the sensor's inertia does not refit (as
        its fit of the whole contact does not, :func:`~tendonarm.ident.materials.fit_material`).

    Returns
    -------
    float
    """
    from tendonarm.ident.materials.fit import fit_material

    blocks, folds = held_out_folds(data)
    groups = None if intermittent else ()
    sq, m = 0.0, 0
    for train, test in ((folds[0], folds[1]), (folds[1], folds[0])):
        f = fit_material(blocks.subset(train), model, T=T, offset_groups=groups)
        g = fit_material(blocks.subset(test), model, T=T, fixed=f.params, offset_groups=groups)
        sq += g.rss
        m += g.n_obs
    return math.sqrt(sq / max(m, 1))


def undetermined(fit, data: ContactData, hinge: bool = True) -> list[str]:
    """What a fit's data do not determine, each with why ([] when everything is).

    The same list the fit's result reports
    (:func:`~tendonarm.ident.pipeline.uncertainty.fit_uncertainty`, judged on its
    sandwich intervals), so that ``auto`` rejects exactly what a verdict would.

    Parameters
    ----------
    fit : ContactModelFit or MaterialFit
    data : ContactData
        The samples it was fitted to.
    hinge : bool
        Intermittent contact.

    Returns
    -------
    list of str
        A parameter at a physical bound (a damping at 0 excepted), one not determined
        (relative standard deviation above 0.3 or a singular information matrix), a pair
        not separable.
    """
    from tendonarm.ident.pipeline.uncertainty import fit_uncertainty

    return list(fit_uncertainty(fit, data, hinge=hinge)["undetermined"])


def select_contact_model(data: ContactData, fits: dict, hinge: bool, unit: str = "Nm",
                         T: float | None = None) -> tuple[str, dict]:  # fmt: skip
    """The model ``auto`` keeps (module docstring) and why.

    Parameters
    ----------
    data : ContactData
        The samples in contact.
    fits : dict
        Model name -> its fit of ``data``, for every model of :data:`AUTO_ORDER`.
    hinge : bool
        Intermittent contact (Kelvin-Voigt and Hunt-Crossley's held-out fits).
    unit : str
        The torque's unit, for the reason's text.
    T : float, optional
        Sample time [s].

    Returns
    -------
    (str, dict)
        The model, and ``{"held_out_rms", "bic", "undetermined", "gain_threshold",
        "reason"}``.
    """
    cv = {}
    for m in AUTO_ORDER:
        cv[m] = (held_out_rms(data, m, T, intermittent=hinge) if m in _MATERIAL
                 else cross_validate(data, m, hinge=hinge))  # fmt: skip
    und = {m: undetermined(fits[m], data, hinge) for m in AUTO_ORDER}
    kept = AUTO_ORDER[0]
    why = []
    for m in AUTO_ORDER[1:]:
        gain = 1.0 - cv[m] / cv[kept] if cv[kept] > 0 else 0.0
        if gain < HELD_OUT_GAIN:
            why.append(f"{m} {100 * gain:+.1f} % held out")
        elif und[m]:
            why.append(f"{m} {100 * gain:+.1f} % held out but undetermined ({und[m][0]})")
        else:
            why.append(f"{m} {100 * gain:+.1f} % held out, determined: kept over {kept}")
            kept = m
    reason = (
        f"{kept}: held-out RMS error "
        + ", ".join(f"{m} {cv[m]:.4g}" for m in AUTO_ORDER)
        + f" {unit}; a richer model is kept only when it cuts the simpler one's by "
        f"{100 * HELD_OUT_GAIN:g} % and its parameters are determined (" + "; ".join(why) + ")"
    )
    selection = {
        "held_out_rms": cv,
        "bic": {m: fits[m].bic for m in AUTO_ORDER},
        "undetermined": und,
        "gain_threshold": HELD_OUT_GAIN,
        "reason": reason,
    }
    return kept, selection
