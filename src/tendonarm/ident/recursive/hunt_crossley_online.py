"""On-line (recursive) identification of a Hunt-Crossley contact ``F = delta^n (k + lambda dq)``.

Two estimators, both run sample by sample over the in-contact samples with a
known contact angle ``q_c`` (``delta = q - q_c``) and a known sensor offset:

- **single stage**, log-linearized (after Haddadi & Hashtrudi-Zaad, IEEE Trans.
  Robotics 28(3), 2012): taking logarithms,
  ``ln F = ln k + n ln delta + ln(1 + (lambda/k) dq)``, and to first order in
  ``(lambda/k) dq``, ``ln F ~ ln k + n ln delta + (lambda/k) dq``: one RLS on
  ``theta = [ln k, n, lambda/k]`` with ``gamma = [1, ln delta, dq]``, each row
  weighted by F (the noise of ``ln F`` is the force noise divided by F). The
  linearization biases the estimate when ``|lambda dq / k|`` is not small.
- **two stage** (after Diolaiti, Melchiorri & Stramigioli, IEEE Trans.
  Robotics 21(5), 2005): stage 1 is an RLS on ``[k, lambda]`` with
  ``gamma = delta^n_hat [1, dq]`` (the current exponent estimate), stage 2 an
  RLS on n from ``ln F - ln(k_hat + lambda_hat dq) = n ln delta``; each feeds
  the other. Stage 1 is :func:`~tendonarm.ident.recursive.rls_kernels.rls2_step`.

Samples with ``F`` or ``delta`` below a floor are skipped (their logarithms are
dominated by noise). The kernels are plain numeric Python compiled with numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm._jit import jit, jit_inline
from tendonarm.errors import NumericalError, TendonarmError
from tendonarm.ident.recursive.rls import RecursiveLeastSquares, forgetting_factor
from tendonarm.ident.recursive.rls_kernels import rls2_step

__all__ = ["ONLINE_METHODS", "OnlineHuntCrossley", "hunt_crossley_online", "two_stage_step"]

#: Names of the on-line Hunt-Crossley estimators.
ONLINE_METHODS = ("single-stage", "two-stage")


@dataclass(frozen=True, eq=False)
class OnlineHuntCrossley:
    """Result of an on-line Hunt-Crossley estimator run over a log.

    Attributes
    ----------
    method : str
        "single-stage" or "two-stage".
    k, n, lam : float
        Final estimates [Nm/rad^n], [-], [Nm s/rad^(n+1)].
    time : ndarray, shape (M,)
        Time of each used sample [s].
    track : ndarray, shape (M, 3)
        Estimates (k, n, lambda) after each used sample.
    n_used : int
        Samples used (above the floors).
    """

    method: str
    k: float
    n: float
    lam: float
    time: np.ndarray = field(repr=False)
    track: np.ndarray = field(repr=False)
    n_used: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"method": self.method, "k": self.k, "n": self.n, "lambda": self.lam,
                "n_used": int(self.n_used)}  # fmt: skip


@jit_inline
def two_stage_step(a0, a1, p00, p01, p11, n_hat, pn, ln_d, dq, F, beta):
    """One sample of Diolaiti's two-stage RLS, in scalars; ``ln_d = ln delta``.

    Returns the new ``(k, lambda, p00, p01, p11, n, p_n)``.
    """
    dn = math.exp(n_hat * ln_d)
    # stage 1: F = k delta^n + lambda delta^n dq with n = n_hat
    _, _, a0, a1, p00, p01, p11 = rls2_step(
        a0, a1, p00, p01, p11, dn, dn * dq, F, beta, 0, 0.0, 1e300
    )
    # stage 2: ln F - ln(k + lambda dq) = n ln delta
    g = a0 + a1 * dq
    if g > 0.0:
        yn = math.log(F) - math.log(g)
        r = ln_d * pn * ln_d
        c = pn * ln_d / (beta + r)
        n_hat += c * (yn - ln_d * n_hat)
        pn = (pn - c * ln_d * pn) / beta
    return a0, a1, p00, p01, p11, n_hat, pn


@jit
def _two_stage_kernel(delta, dq, F, beta, n0, k0, lam0, p_kl, p_n, out):
    """Diolaiti's two-stage RLS over the samples; ``out`` (M, 3) gets (k, n, lambda).

    Returns (status, row): 0 ok, 2 non-finite values at ``row``.
    """
    a0 = k0
    a1 = lam0
    p00 = p_kl
    p01 = 0.0
    p11 = p_kl
    n_hat = n0
    pn = p_n
    for i in range(F.shape[0]):
        a0, a1, p00, p01, p11, n_hat, pn = two_stage_step(
            a0, a1, p00, p01, p11, n_hat, pn, math.log(delta[i]), dq[i], F[i], beta
        )
        out[i, 0] = a0
        out[i, 1] = n_hat
        out[i, 2] = a1
        if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(n_hat)
                and math.isfinite(p00 + p11 + pn)):  # fmt: skip
            return 2, i
    return 0, -1


def hunt_crossley_online(
    t: Any,
    q: Any,
    dq: Any,
    force: Any,
    q_c: Any,
    *,
    method: str = "single-stage",
    Tf: float | None = None,
    force_floor: float = 0.0,
    start: tuple[float, float, float] | None = None,
) -> OnlineHuntCrossley:
    """Run an on-line Hunt-Crossley estimator over in-contact samples.

    Parameters
    ----------
    t, q, dq : array_like, shape (M,)
        Time [s], angle [rad] and angle rate [rad/s] of the samples in contact.
    force : array_like, shape (M,)
        Offset-corrected torque [Nm].
    q_c : float or array_like, shape (M,)
        Contact angle [rad] (per sample, e.g. per segment).
    method : {"single-stage", "two-stage"}
    Tf : float, optional
        Forgetting time constant [s]; None: no forgetting.
    force_floor : float
        Samples with ``force <= force_floor`` or ``delta <= 0`` are skipped [Nm].
    start : (k, n, lambda), optional
        Initial estimate of the two-stage method (default: k from the first
        samples with n = 1.5, lambda = 0); the single-stage one starts from zero
        with a negligible prior.

    Returns
    -------
    OnlineHuntCrossley

    See Also
    --------
    hunt_crossley_causal : the causal estimator over a raw log (its own contacts).
    fit_hunt_crossley : the off-line fit.

    References
    ----------
    .. [1] Haddadi & Hashtrudi-Zaad, IEEE Trans. Robotics 28(3), 555-566, 2012.
    .. [2] Diolaiti, Melchiorri & Stramigioli, IEEE Trans. Robotics 21(5), 925-935, 2005.
    .. [3] Hunt & Crossley, ASME J. Appl. Mech. 42(2), 440-445, 1975.
    """
    if method not in ONLINE_METHODS:
        raise TendonarmError(
            f"on-line method must be one of {', '.join(ONLINE_METHODS)}, got {method!r}"
        )
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    dq = np.asarray(dq, float)
    F = np.asarray(force, float)
    delta = q - np.broadcast_to(np.asarray(q_c, float), q.shape)
    keep = (F > max(force_floor, 0.0)) & (delta > 0.0)
    m = int(np.count_nonzero(keep))
    if m < 20:
        raise TendonarmError(
            f"only {m} in-contact samples have a positive force and penetration; "
            "the on-line Hunt-Crossley estimators need more"
        )
    t, delta, dq, F = t[keep], delta[keep], dq[keep], F[keep]
    T = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    beta = 1.0 if Tf is None else forgetting_factor(Tf, T)
    if method == "single-stage":
        # weighted by F: the noise of ln F is the force noise over F, so the rows of
        # small forces would otherwise dominate with their noise (and their bias)
        G = np.column_stack([np.ones(m), np.log(delta), dq]) * F[:, None]
        ms = np.mean(G**2, axis=0)
        ms[ms == 0] = 1.0
        rls = RecursiveLeastSquares(3, beta=beta, P0=np.diag(1e6 / ms), windup="none")
        tr = rls.run(G, np.log(F) * F, times=t)
        lnk, n, lam_k = tr.alpha[:, 0], tr.alpha[:, 1], tr.alpha[:, 2]
        with np.errstate(over="ignore"):
            k = np.exp(lnk)
        track = np.column_stack([k, n, lam_k * k])
    else:
        if start is None:
            d0 = delta[: max(20, m // 20)] ** 1.5
            k0 = float(np.sum(d0 * F[: d0.size]) / np.sum(d0 * d0))
            start = (k0, 1.5, 0.0)
        k0, n0, l0 = (float(v) for v in start)
        track = np.empty((m, 3))
        dscale = float(np.mean(delta**n0))
        status, row = _two_stage_kernel(
            np.ascontiguousarray(delta), np.ascontiguousarray(dq), np.ascontiguousarray(F),
            beta, n0, k0, l0, 1e6 / dscale**2, 1e6 / float(np.mean(np.log(delta) ** 2)), track,
        )  # fmt: skip
        if status != 0:
            raise NumericalError(
                f"the two-stage Hunt-Crossley estimator diverged at t = {t[row]:.6g} s"
            )
    k, n, lam = (float(v) for v in track[-1])
    return OnlineHuntCrossley(method, k, n, lam, t, track, m)
