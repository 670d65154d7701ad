"""Comparing contact models: held-out segments (:func:`cross_validate`) and BIC
(:func:`select_model`, what ``model="auto"`` runs).
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm.ident.contact_models.fitting import ContactData, ContactModelFit
from tendonarm.ident.contact_models.hunt_crossley import fit_hunt_crossley
from tendonarm.ident.contact_models.kelvin_voigt import fit_kelvin_voigt

__all__ = ["cross_validate", "held_out_folds", "select_model"]


def held_out_folds(data: ContactData, n_blocks: int = 4) -> tuple[ContactData, list[list[int]]]:
    """Data whose segments can be held out, and two complementary folds of segment numbers.

    With one segment (continuous contact) it is cut into ``n_blocks`` blocks of
    time, each then with its own contact angle like a segment.
    """
    if data.n_seg >= 2:
        segs = list(range(data.n_seg))
        return data, [segs[0::2], segs[1::2]]
    m = data.y.size
    sid = np.minimum((np.arange(m) * n_blocks) // m, n_blocks - 1).astype(np.int64)
    blocks = ContactData(data.t, data.q, data.dq, data.y, sid, n_blocks)
    return blocks, [[0, 2], [1, 3]]


def cross_validate(data: ContactData, model: str, *, hinge: bool = True) -> float:
    """RMS torque error [Nm] on held-out segments (two folds).

    The material parameters are fitted on one fold's segments; on each held-out
    segment only its contact angle is fitted (an unseen touch has an unknown
    surface), for both models alike. ``hinge`` as in :func:`fit_kelvin_voigt`.
    """
    blocks, folds = held_out_folds(data)
    sq = 0.0
    m = 0
    for train, test in ((folds[0], folds[1]), (folds[1], folds[0])):
        d_train = blocks.subset(train)
        d_test = blocks.subset(test)
        if model == "kv":
            f = fit_kelvin_voigt(d_train, hinge=hinge)
            g = fit_kelvin_voigt(d_test, fixed=f.params, hinge=hinge)
        else:
            kv = fit_kelvin_voigt(d_train, hinge=hinge)
            f = fit_hunt_crossley(d_train, kv=kv)
            g = fit_hunt_crossley(d_test, fixed=f.params, kv=fit_kelvin_voigt(d_test, hinge=hinge))
        sq += g.rss
        m += g.n_obs
    return math.sqrt(sq / max(m, 1))


def select_model(
    data: ContactData, kv: ContactModelFit, hc: ContactModelFit, hinge: bool, unit: str = "Nm"
) -> tuple[str, dict]:
    """Kelvin-Voigt or Hunt-Crossley: Hunt-Crossley only when it predicts held-out segments
    better *and* has the lower BIC (it has one parameter more), and is not ill-posed.

    Parameters
    ----------
    data : ContactData
        The samples in contact.
    kv, hc : ContactModelFit
        Both models fitted to them.
    hinge : bool
        Intermittent contact (the force vanishes outside it).
    unit : str, optional
        Unit of the torque, for the reason's text.

    Returns
    -------
    (str, dict)
        The model chosen and ``{"held_out_rms", "bic", "reason"}``.
    """
    cv = {m: cross_validate(data, m, hinge=hinge) for m in ("kv", "hc")}
    bic = {"kv": kv.bic, "hc": hc.bic}
    hc_wins = cv["hc"] < cv["kv"] and bic["hc"] < bic["kv"] and not hc.ill_posed
    if hc.ill_posed:
        reason = f"kv: the Hunt-Crossley fit is ill-posed ({hc.ill_posed})"
    elif hc_wins:
        reason = (
            f"hc: lower held-out RMS error ({cv['hc']:.4g} vs {cv['kv']:.4g} {unit}) and lower "
            f"BIC ({bic['hc']:.1f} vs {bic['kv']:.1f})"
        )
    elif cv["hc"] < cv["kv"]:
        reason = (
            f"kv: Hunt-Crossley's held-out error is lower ({cv['hc']:.4g} vs {cv['kv']:.4g} "
            f"{unit}) but its BIC is not ({bic['hc']:.1f} vs {bic['kv']:.1f}): the simpler model"
        )
    else:
        reason = (
            f"kv: Hunt-Crossley does not predict held-out segments better ({cv['hc']:.4g} vs "
            f"{cv['kv']:.4g} {unit})"
        )
    return ("hc" if hc_wins else "kv"), {"held_out_rms": cv, "bic": bic, "reason": reason}
