"""The in-loop (on-line RLS) estimate of a simulated run, judged from its log.

The controller's estimator (design.md section 6) regresses the state-variable
filtered torque on the filtered penetration and rate,
``tau_f = Ke (q - q_c)_f + De (s q)_f``, by RLS with forgetting, and logs
``Ke_hat``, ``De_hat``, the diagonal of ``P`` (``P_Ke``, ``P_De``) and whether
it updated. :func:`judge_inloop` turns that into what ``identify`` gives:

- the final estimate, with standard deviations ``sqrt(sigma^2 P)``, ``sigma^2``
  the variance of the filtered prediction error of the final estimate over the
  samples where the estimator updated (after the filters' settling time
  ``6 / svf_cut``, as the estimator waits) (the regression's noise; ``P`` is the
  RLS's unscaled covariance, started at ``P0 I``);
- ``converged``: over the last forgetting time ``Tf`` of updates the estimate
  moved by less than :data:`CONVERGED_SHARE` of itself and less than two of its
  standard deviations;
- a verdict (:class:`~tendonarm.ident.diagnostics.Verdict`): good, or poor with
  its reasons and their codes: not converged
  (:attr:`~tendonarm.ident.diagnostics.VerdictCode.ONLINE_NOT_CONVERGED`), a fit of the
  filtered torque below 80 % (``LOW_FIT``), a parameter whose relative sd exceeds 0.3
  (``ILL_POSED``), no update at all (``NO_CONTACT``). In the dict as in
  ``identify``'s JSON: ``verdict`` (text), ``verdict_code``, and for a poor one
  ``verdict_reasons`` with ``verdict_reason_codes``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm.ident.diagnostics import Verdict, VerdictCode
from tendonarm.ident.diagnostics.verdict import GOOD

__all__ = ["CONVERGED_SHARE", "judge_inloop"]

#: Largest relative change over the last forgetting time of a converged estimate.
CONVERGED_SHARE = 0.02


def _svf(x: np.ndarray, wf: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``wf^2/(s + wf)^2`` and ``s wf^2/(s + wf)^2`` of ``x`` (bilinear transform)."""
    from scipy.signal import bilinear, lfilter

    b0, a0 = bilinear([wf * wf], [1.0, 2.0 * wf, wf * wf], 1.0 / T)
    b1, a1 = bilinear([wf * wf, 0.0], [1.0, 2.0 * wf, wf * wf], 1.0 / T)
    return lfilter(b0, a0, x), lfilter(b1, a1, x)


def judge_inloop(
    T: float, Ke_hat: Any, De_hat: Any, P_Ke: Any, P_De: Any, updating: Any, q: Any,
    tau: Any, *, q_c: float, svf_cut: float, Tf: float,
) -> dict[str, Any]:  # fmt: skip
    """Final on-line estimate with its sd from P, convergence and a verdict (module docstring).

    Parameters
    ----------
    T : float
        Control period [s].
    Ke_hat, De_hat, P_Ke, P_De, updating : array_like, shape (N,)
        The estimator's log channels (Nm/rad, Nm s/rad, their P diagonal, 0/1/2).
    q, tau : array_like, shape (N,)
        Measured joint angle [rad] and external torque [Nm] (as the estimator saw them).
    q_c : float
        Contact angle the estimator uses [rad].
    svf_cut : float
        Its state-variable filter's bandwidth [rad/s].
    Tf : float
        Its forgetting time [s].

    Returns
    -------
    dict
        ``Ke``, ``Ke_std``, ``De``, ``De_std``, ``converged``, ``verdict``, ``fit_percent``,
        ``drift`` (change of Ke over the last Tf of updates [Nm/rad]), ``updates``.
    """
    Ke_hat, De_hat, P_Ke, P_De = (np.asarray(x, float) for x in (Ke_hat, De_hat, P_Ke, P_De))
    upd = np.asarray(updating) > 0
    upd[: round(6.0 / (svf_cut * T))] = False  # the filters' start transient (the estimator's)
    if not np.any(upd):
        found = [(VerdictCode.NO_CONTACT, "the on-line estimator never updated (no contact seen)",
                  "check q_c and that the run presses into the environment")]  # fmt: skip
        return {"Ke": None, "Ke_std": None, "De": None, "De_std": None, "converged": False,
                **_verdict_fields(found), "fit_percent": None, "drift": None,
                "updates": 0}  # fmt: skip
    Ke, De = float(Ke_hat[-1]), float(De_hat[-1])
    xf, vf = _svf(np.asarray(q, float) - q_c, svf_cut, T)
    yf, _ = _svf(np.asarray(tau, float), svf_cut, T)
    e = yf[upd] - Ke * xf[upd] - De * vf[upd]
    s2 = float(np.mean(e**2))
    spread = float(np.linalg.norm(yf[upd] - np.mean(yf[upd])))
    fit = 100.0 * (1.0 - math.sqrt(s2 * e.size) / spread) if spread > 0 else math.nan
    Ke_std, De_std = math.sqrt(s2 * P_Ke[-1]), math.sqrt(s2 * P_De[-1])
    idx = np.flatnonzero(upd)
    window = idx[idx >= idx[-1] - round(Tf / T)]
    drift = float(Ke_hat[window[-1]] - Ke_hat[window[0]])
    converged = abs(drift) <= CONVERGED_SHARE * abs(Ke) and abs(drift) <= 2.0 * Ke_std
    found = []
    if not converged:
        found.append((VerdictCode.ONLINE_NOT_CONVERGED,
            f"not converged: Ke moved by {drift:+.3g} Nm/rad over the last {Tf:g} s of updates "
            f"({abs(drift) / max(Ke_std, 1e-300):.3g} of its sd from P)",
            "run longer in contact: the estimate still moves"))  # fmt: skip
    if not fit >= 80.0:
        found.append((VerdictCode.LOW_FIT, f"fit of the filtered torque {fit:.1f} % < 80 %",
                      "check q_c and the state-variable filter's bandwidth"))  # fmt: skip
    for name, v, s in (("Ke", Ke, Ke_std), ("De", De, De_std)):
        if not (v != 0 and s <= 0.3 * abs(v)):
            reason = f"{name} is not determined ({v:.4g} +- {s:.3g})"
            advice = "excite the contact over a wider range of penetration and rate"
            found.append((VerdictCode.ILL_POSED, reason, advice))
    return {
        "Ke": Ke, "Ke_std": Ke_std, "De": De, "De_std": De_std, "converged": bool(converged),
        **_verdict_fields(found), "fit_percent": fit, "drift": drift, "updates": int(idx.size),
    }  # fmt: skip


def _verdict_fields(found: list) -> dict[str, Any]:
    """``verdict``, ``verdict_code`` and for a poor one its reasons and their codes."""
    verdict = GOOD if not found else Verdict.poor(found, "in-loop RLS")
    out = {"verdict": verdict.text, "verdict_code": verdict.code.value}
    if not verdict.good:
        out["verdict_reasons"] = list(verdict.reasons)
        out["verdict_reason_codes"] = [c.value for c in verdict.codes]
    return out
