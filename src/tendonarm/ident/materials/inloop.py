"""The in-loop (on-line RLS) estimate of a run, judged from its log.

The controller's estimator (design.md section 6) regresses the state-variable
filtered torque on the filtered penetration and rate,
``tau_f = Ke (q - q_c)_f + De (s q)_f``, by RLS with forgetting ``beta`` from a
start ``alpha_0 = (Ke_hat, De_hat)`` with covariance ``P0 I``, and logs
``Ke_hat``, ``De_hat``, the diagonal of ``P`` (``P_Ke``, ``P_De``) and whether it
updated (``rls_updating``: 1, or 2 where a change restarted it). :class:`InloopJudge`
(chunk by chunk, for a streamed run) and :func:`judge_inloop` (whole arrays) rebuild the
regressors from the log through the same filters and turn that into what ``identify`` gives:

- the final estimate, with standard deviations ``sqrt(sigma^2 P)`` from the
  final ``P`` of the log, ``sigma^2`` the mean square of the filtered
  prediction error of the final estimate over the samples where the estimator
  updated (``P`` is the RLS's unscaled covariance). It assumes white errors:
  the filtered errors are not, so it is a lower bound;
- the start's pull. After ``n`` updates the estimate is exactly
  ``alpha = B alpha_0 + (I - B) alpha_d`` with ``B = beta^n P / P0`` and
  ``alpha_d`` the forgetting-weighted least-squares estimate of the data alone
  (``P^-1 = beta^n I / P0 + sum beta^(n-i) gamma_i gamma_i^T``, summed here from
  the rebuilt regressors; its diagonal is checked against the logged one). The
  pull is ``alpha - alpha_d``; ``converged`` is True when it is within two
  standard deviations or within :data:`CONVERGED_SHARE` of the estimate, for Ke
  and De;
- the regressor's noise (errors in variables): white angle noise of variance
  ``s_n^2`` (the encoder's quantization ``step^2 / 12`` and its noise) passes
  the filters into the regressors, ``N = s_n^2 sum_k h_k h_k^T`` (``h`` the
  filters' impulse responses), and shrinks the estimate towards zero,
  ``alpha = (I - R^-1 W N) alpha_true`` with ``R = sum beta^(n-i) gamma_i
  gamma_i^T`` (of the noisy regressors) and ``W = sum beta^(n-i)`` (the
  large-sample errors-in-variables bias): where ``alpha - alpha_true`` exceeds
  two standard deviations and
  :data:`CONVERGED_SHARE` of the estimate the regressor is too noisy for the
  penetration it sees;
- a verdict (:class:`~tendonarm.ident.diagnostics.Verdict`): good, or poor with
  its reasons and their codes: no update at all (``NO_CONTACT``), not converged
  (``ONLINE_NOT_CONVERGED``), a noisy regressor (``ONLINE_NOISY_REGRESSOR``), a fit
  of the filtered torque below 80 % (``LOW_FIT``), a parameter whose relative sd
  exceeds 0.3 (``ILL_POSED``). In the dict as in ``identify``'s JSON: ``verdict``
  (text), ``verdict_code``, and for a poor one ``verdict_reasons`` with
  ``verdict_reason_codes``; the figures behind it in ``details``.

After a change alarm (``rls_updating = 2``) the estimator restarts from ``P0``
at the estimate it had: the sums restart there too (its filters' restart is not
rebuilt: the estimator waits their settling time before it updates again).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm.ident.diagnostics import Verdict, VerdictCode
from tendonarm.ident.diagnostics.verdict import GOOD

__all__ = ["CONVERGED_SHARE", "InloopJudge", "judge_inloop", "svf_filters"]

#: Largest relative pull of the start (or bias of a noisy regressor) of a good estimate.
CONVERGED_SHARE = 0.02

#: Samples of the impulse responses summed for the regressor noise (many time constants).
_IMPULSE = 20000


def svf_filters(svf_cut: float, T: float) -> tuple:
    """Tustin of ``wf^2/(s + wf)^2`` and ``s wf^2/(s + wf)^2``: ``((b, a), (b, a))``."""
    from scipy.signal import bilinear

    w2 = svf_cut * svf_cut
    den = [1.0, 2.0 * svf_cut, w2]
    return bilinear([w2], den, 1.0 / T), bilinear([w2, 0.0], den, 1.0 / T)


class InloopJudge:
    """The in-loop estimate judged, accumulated chunk by chunk (module docstring).

    Parameters
    ----------
    T : float
        Control period [s].
    beta : float
        The RLS's forgetting factor (``exp(-T / Tf)``).
    P0 : float
        Its initial covariance ``P0 I`` (also after a change alarm).
    start : tuple of float
        ``(Ke_hat, De_hat)`` it starts from.
    filters : tuple
        ``((b, a) of the penetration filter, (b, a) of the rate filter)``; the torque
        passes the first.
    x0 : float
        The penetration the filters start at rest with [rad or m] (the torque's start at 0).
    regressor_noise : float
        Standard deviation of the white noise of the penetration samples [rad or m];
        0: not assessed.
    units : tuple of str
        Units of Ke and De, for the reasons' text.
    """

    def __init__(self, T, beta, P0, start, filters, x0=0.0, regressor_noise=0.0,
                 units=("Nm/rad", "Nm s/rad")):  # fmt: skip
        from scipy.signal import lfilter, lfilter_zi

        self.T, self.beta, self.P0 = float(T), float(beta), float(P0)
        self.units = units
        (bq, aq), (bd, ad) = filters
        self._f = [(bq, aq), (bd, ad), (bq, aq)]
        self._z = [lfilter_zi(bq, aq) * x0, lfilter_zi(bd, ad) * x0, lfilter_zi(bq, aq) * 0.0]
        imp = np.zeros(_IMPULSE)
        imp[0] = 1.0
        h = np.array([lfilter(bq, aq, imp), lfilter(bd, ad, imp)])
        self._noise = regressor_noise**2 * (h @ h.T)
        self.alpha0 = np.asarray(start, float)
        self._restart()
        self.alpha = self.alpha0.copy()
        self.P_diag = np.full(2, self.P0)
        self.changes = 0

    def _restart(self) -> None:
        self.n = 0  # updates since the (re)start
        self.R = np.zeros((2, 2))  # sum beta^(n-i) gamma gamma^T
        self.W = 0.0  # sum beta^(n-i)
        self.S = np.zeros((4, 4))  # unweighted sums of [g0, g1, y, 1] outer products

    def add(self, Ke_hat, De_hat, P_Ke, P_De, updating, x, y) -> InloopJudge:
        """Accumulate one stretch of the run (all arrays shape (n,), consecutive samples).

        Parameters
        ----------
        Ke_hat, De_hat, P_Ke, P_De, updating : array_like, shape (n,)
            The estimator's log channels.
        x, y : array_like, shape (n,)
            The penetration ``q - q_c`` [rad or m] and the torque or force [Nm or N] the
            estimator saw (measured).

        Returns
        -------
        InloopJudge
            ``self``.
        """
        from scipy.signal import lfilter

        x, y = np.asarray(x, float), np.asarray(y, float)
        g = []
        for i, u in enumerate((x, x, y)):
            out, self._z[i] = lfilter(*self._f[i], u, zi=self._z[i])
            g.append(out)
        flag = np.asarray(updating)
        ke, de = np.asarray(Ke_hat, float), np.asarray(De_hat, float)
        first = 0
        alarms = np.flatnonzero(flag == 2)
        if alarms.size:  # restart at the last alarm, from the estimate just before it
            k = int(alarms[-1])
            self.changes += alarms.size
            self._restart()
            self.alpha0 = np.array([ke[k - 1], de[k - 1]]) if k > 0 else self.alpha.copy()
            first = k
        upd = np.flatnonzero(flag[first:] > 0) + first
        m = upd.size
        if m:
            G = np.column_stack([g[0][upd], g[1][upd]])
            w = self.beta ** (m - 1 - np.arange(m))
            self.R = self.beta**m * self.R + (G * w[:, None]).T @ G
            self.W = self.beta**m * self.W + float(w.sum())
            Z = np.column_stack([G, g[2][upd], np.ones(m)])
            self.S += Z.T @ Z
            self.n += m
        if ke.size:
            self.alpha = np.array([ke[-1], de[-1]])
            self.P_diag = np.array([float(np.asarray(P_Ke)[-1]), float(np.asarray(P_De)[-1])])
        return self

    def result(self) -> dict[str, Any]:
        """The judgement: ``Ke``, ``Ke_std``, ``De``, ``De_std``, ``converged``, the verdict.

        Returns
        -------
        dict
            The keys of the module docstring; ``details``: ``fit_percent``, ``updates``,
            ``sigma`` (the filtered error's RMS), ``prior_weight`` (the diagonal of ``B``),
            ``pull`` and ``data_only`` (``alpha - alpha_d``, ``alpha_d``), ``noise_bias``,
            ``P_rebuilt`` (the diagonal of the rebuilt ``P``), ``changes``. Without any
            update the values are None and the verdict is ``no_contact``.
        """
        if self.n == 0:
            found = [(VerdictCode.NO_CONTACT,
                      "the on-line estimator never updated (no contact seen)",
                      "check q_c and that the run presses into the environment")]  # fmt: skip
            return {"Ke": None, "Ke_std": None, "De": None, "De_std": None, "converged": False,
                    **_verdict_fields(found), "details": {"updates": 0}}  # fmt: skip
        a = self.alpha
        S, n = self.S, self.n
        # mean square of e = y - g^T a over the updates, from the sums
        s2 = max(float(S[2, 2] - 2.0 * a @ S[:2, 2] + a @ S[:2, :2] @ a) / n, 0.0)
        spread = float(S[2, 2] - S[2, 3] ** 2 / n)
        fit = 100.0 * (1.0 - math.sqrt(s2 * n / spread)) if spread > 0 else math.nan
        std = np.sqrt(s2 * self.P_diag)
        prior = self.beta**n / self.P0
        P = np.linalg.inv(self.R + prior * np.eye(2))
        B = prior * P
        pull = np.linalg.solve(np.eye(2) - B, B @ (self.alpha0 - a))
        try:  # a = (I - R^-1 W N) a_true for noisy regressors (errors in variables)
            shrink = np.eye(2) - np.linalg.solve(self.R, self.W * self._noise)
            bias = a - np.linalg.solve(shrink, a)
        except np.linalg.LinAlgError:
            bias = np.full(2, math.nan)
        converged = bool(np.all(np.abs(pull) <= _tolerance(a, std)))
        found = self._reasons(a, std, pull, bias, fit, converged)
        details = {
            "fit_percent": _finite(fit), "updates": n, "sigma": math.sqrt(s2),
            "prior_weight": _finite(np.diag(B)), "pull": _finite(pull),
            "data_only": _finite(a - pull), "noise_bias": _finite(bias),
            "P_rebuilt": _finite(np.diag(P)), "changes": self.changes,
        }  # fmt: skip
        return {"Ke": _finite(a[0]), "Ke_std": _finite(std[0]), "De": _finite(a[1]),
                "De_std": _finite(std[1]), "converged": converged, **_verdict_fields(found),
                "details": details}  # fmt: skip

    def _reasons(self, a, std, pull, bias, fit, converged) -> list:
        """The ``(code, reason, advice)`` triples of a poor verdict (empty: good)."""
        (uk, ud), found = self.units, []
        if not converged:
            share = np.diag(self.beta**self.n / self.P0 * np.linalg.inv(
                self.R + self.beta**self.n / self.P0 * np.eye(2)))  # fmt: skip
            found.append((VerdictCode.ONLINE_NOT_CONVERGED,
                f"not converged: the start (Ke {self.alpha0[0]:.4g} {uk}, De "
                f"{self.alpha0[1]:.4g} {ud}, P0 {self.P0:g}) still holds {100 * share[0]:.0f} % "
                f"of the information on Ke and pulls it by {pull[0]:+.3g} {uk} "
                f"({abs(pull[0]) / max(std[0], 1e-300):.3g} sd), De by {pull[1]:+.3g}; the data "
                f"alone give Ke {a[0] - pull[0]:.4g}, De {a[1] - pull[1]:.4g}",
                "run longer in contact, or raise controller.estimator_P0"))  # fmt: skip
        if np.any(np.abs(bias) > _tolerance(a, std)):
            found.append((VerdictCode.ONLINE_NOISY_REGRESSOR,
                f"the regressor is too noisy for the penetration it sees: the angle noise "
                f"biases Ke by {bias[0]:+.3g} {uk} ({100 * bias[0] / a[0]:+.1f} %), De by "
                f"{bias[1]:+.3g} (errors in variables)",
                "press deeper or faster, or lower controller.estimator_svf_cut"))  # fmt: skip
        if not fit >= 80.0:
            found.append((VerdictCode.LOW_FIT, f"fit of the filtered torque {fit:.1f} % < 80 %",
                          "check q_c and the state-variable filter's bandwidth"))  # fmt: skip
        for name, v, s in (("Ke", a[0], std[0]), ("De", a[1], std[1])):
            if not (v != 0 and s <= 0.3 * abs(v)):
                reason = f"{name} is not determined ({v:.4g} +- {s:.3g})"
                advice = "excite the contact over a wider range of penetration and rate"
                found.append((VerdictCode.ILL_POSED, reason, advice))
        return found


def _finite(v: Any) -> Any:
    """A float, or a list of floats, with None for what is not finite (JSON has no NaN)."""
    if np.ndim(v):
        return [_finite(x) for x in np.asarray(v, float)]
    return float(v) if math.isfinite(v) else None


def _tolerance(a: np.ndarray, std: np.ndarray) -> np.ndarray:
    """What a good estimate may be off by: two sd, or CONVERGED_SHARE of itself."""
    return np.maximum(2.0 * std, CONVERGED_SHARE * np.abs(a))


def judge_inloop(
    T: float, Ke_hat: Any, De_hat: Any, P_Ke: Any, P_De: Any, updating: Any, q: Any,
    tau: Any, *, q_c: float, svf_cut: float, Tf: float, P0: float = 1.0,
    start: tuple[float, float] = (0.0, 0.0), filters: tuple | None = None,
    regressor_noise: float = 0.0, units: tuple[str, str] = ("Nm/rad", "Nm s/rad"),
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
        Its forgetting time [s] (``beta = exp(-T / Tf)``).
    P0 : float
        Its initial covariance ``P0 I``.
    start : tuple of float
        The ``(Ke_hat, De_hat)`` it started from.
    filters : tuple, optional
        The filters' coefficients (:class:`InloopJudge`); default :func:`svf_filters`.
    regressor_noise : float
        Standard deviation of the angle samples' white noise [rad]; 0: not assessed.
    units : tuple of str
        Units of Ke and De.

    Returns
    -------
    dict
        ``Ke``, ``Ke_std``, ``De``, ``De_std``, ``converged``, ``verdict``,
        ``verdict_code`` (and a poor one's reasons), ``details`` (:meth:`InloopJudge.result`).
    """
    q = np.asarray(q, float)
    judge = InloopJudge(
        T, math.exp(-T / Tf), P0, start, filters or svf_filters(svf_cut, T),
        x0=float(q[0]) - q_c if q.size else 0.0, regressor_noise=regressor_noise, units=units,
    )  # fmt: skip
    return judge.add(Ke_hat, De_hat, P_Ke, P_De, updating, q - q_c, tau).result()


def _verdict_fields(found: list) -> dict[str, Any]:
    """``verdict``, ``verdict_code`` and for a poor one its reasons and their codes."""
    verdict = GOOD if not found else Verdict.poor(found, "in-loop RLS")
    out = {"verdict": verdict.text, "verdict_code": verdict.code.value}
    if not verdict.good:
        out["verdict_reasons"] = list(verdict.reasons)
        out["verdict_reason_codes"] = [c.value for c in verdict.codes]
    return out
