"""Regressions for the environment's stiffness Ke and damping De.

Two linear-in-the-parameters forms of the Kelvin-Voigt contact
``tau = Ke (q - q_c) + De dq`` (design.md section 4):

1. **Continuous-time regression on state-variable-filtered signals** (SVF).
   Filtering both sides with a stable low-pass ``F(s) = wf^2 / (s + wf)^2``
   gives, exactly,

       tau_f = Ke q_f + De (s q)_f - Ke q_c 1_f,

   so ``y = tau_f`` and ``gamma = [q_f, (s q)_f (, 1_f)]`` with
   ``alpha = [Ke, De (, -Ke q_c)]``: Ke and De are estimated directly, at any
   sampling rate. ``F`` is discretized exactly for a piecewise-linear input
   (first-order hold, "foh"; also "zoh" and "tustin"). The filter starts in the
   steady state of the first sample, so ``1_f = 1``.

   ``(s q)_f`` can be obtained in two ways (``derivative=``):

   - ``"svf"``: the textbook SVF, the second state of the realization of ``F``
     driven by q. With the FOH its error in the damping term grows like
     ``(w T)^4`` (measured for multisines spread over a decade up to 100 Hz and
     200 Hz at T = 1 ms: 0.16 % and 2.4 % of De);
   - ``"central"`` (default): ``F`` applied to a central difference of order 16
     of q, exact to 1e-6 up to 150 Hz and to 1.4e-3 at 250 Hz at T = 1 ms. It
     looks 8 samples ahead; an on-line implementation (:class:`StreamingSVF`)
     therefore delays every signal by those 8 samples, which keeps the relation
     exact and costs 8 ms of latency.

   Because ``F`` is linear, the sampled identity ``F_d[tau] = Ke F_d[q] +
   De F_d[dq]`` holds whatever discretization of ``F`` is used; only the
   derivative estimate introduces an error.

2. **The seed's discrete inverted model, erratum corrected** (6.6-6.11,
   design.md section 5). The inverse model ``q / tau = 1 / (De s + Ke)``
   discretized exactly with a zero-order hold is

       q(t) = a0 q(t-1) + (1 - a0)/Ke tau(t-1),    a0 = exp(-Ke T / De),

   (the thesis writes ``b0 = 1/De`` and ``tau(t)``: dimensionally wrong). With an
   offset, ``q - q_c`` obeys the same law, adding the regressor 1 with
   coefficient ``(1 - a0) q_c``. At T = 1 ms and the thesis's environment
   (Ke = 3.78, De = 3.85) ``a0 = 0.99902``, and ``Ke = (1 - a0)/b0`` is badly
   conditioned: its relative condition number ``a0 / (1 - a0)`` is about 1000,
   so a 1e-5 error in a0 is a 1 % error in Ke (:func:`discrete_sensitivity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.signals.svf import (
    DERIVATIVE_ORDER,
    central_derivative,
    central_difference_coefficients,
    signal_array,
    svf_discretize,
    svf_kernel,
    svf_lowpass_kernel,
)

__all__ = [
    "DiscreteSensitivity",
    "Regression",
    "discrete_regression",
    "discrete_sensitivity",
    "discrete_to_physical",
    "physical_to_discrete",
    "physical_to_svf",
    "r_factor",
    "regression_condition",
    "svf_regression",
    "svf_to_physical",
]


@dataclass(frozen=True, eq=False)
class Regression:
    """A linear regression ``y(t) = gamma(t)^T alpha`` built from a log.

    Attributes
    ----------
    Gamma : ndarray, shape (N, n)
        Regressors, one row per sample.
    y : ndarray, shape (N,)
        Regressand.
    names : tuple of str
        Names of the n parameters, e.g. ("Ke", "De", "-Ke*q_c") or ("a0", "b0").
    start, stop : int
        Rows ``start:stop`` are free of filter start-up and derivative edge effects.
    T : float
        Sample time [s].
    kind : {"svf", "discrete"}
    offset : bool
        Whether the constant regressor (contact offset q_c) is included.
    svf_cut : float or None
        ``wf`` of the SVF [rad/s] (svf only).
    derivative : str or None
        "central" or "svf" (svf only).
    delay : int
        Samples by which a causal on-line implementation lags (central: order/2).
    filter : tuple or None
        ``(Phi, g0, g1)`` of the SVF applied to y (for the covariance of the estimate).
    """

    Gamma: np.ndarray
    y: np.ndarray
    names: tuple[str, ...]
    start: int
    stop: int
    T: float
    kind: str
    offset: bool
    svf_cut: float | None = None
    derivative: str | None = None
    delay: int = 0
    filter: tuple | None = None

    @property
    def n_parameters(self) -> int:
        """Number of parameters n."""
        return int(self.Gamma.shape[1])

    def valid(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Gamma[start:stop], y[start:stop])``."""
        return self.Gamma[self.start : self.stop], self.y[self.start : self.stop]

    def to_physical(self, alpha: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Convert parameter vector(s) ``alpha`` (..., n) to ``(Ke, De, q_c)``."""
        if self.kind == "svf":
            return svf_to_physical(alpha, self.offset)
        a = np.asarray(alpha, dtype=float)
        c = a[..., 2] if self.offset else None
        return discrete_to_physical(a[..., 0], a[..., 1], self.T, c)


def svf_regression(
    q: Any,
    tau: Any,
    T: float,
    svf_cut: float,
    offset: bool = False,
    *,
    derivative: str = "central",
    order: int = DERIVATIVE_ORDER,
    method: str = "foh",
) -> Regression:
    """Continuous-time regression ``tau_f = Ke q_f + De (s q)_f (- Ke q_c)`` on SVF signals.

    Parameters
    ----------
    q : array_like, shape (N,)
        Joint angle [rad], uniformly sampled.
    tau : array_like, shape (N,)
        External torque [Nm].
    T : float
        Sample time [s].
    svf_cut : float
        Bandwidth ``wf`` of ``F(s) = wf^2/(s+wf)^2`` [rad/s]; it must pass the
        band of the motion.
    offset : bool
        Add the constant regressor for the contact angle q_c (then
        ``alpha[2] = -Ke q_c``).
    derivative : {"central", "svf"}
        How ``(s q)_f`` is formed (module docstring).
    order : int
        Order of the central difference.
    method : {"foh", "zoh", "tustin"}
        Discretization of F.

    Returns
    -------
    Regression
        ``alpha = [Ke, De (, -Ke q_c)]``; rows before the SVF has settled
        (8 / (wf T) samples) and within ``order/2`` of the ends are outside
        ``start:stop``.
    """
    qa = signal_array(q, "q")
    ta = signal_array(tau, "tau")
    if qa.size != ta.size:
        raise TendonarmError(f"q and tau differ in length ({qa.size} vs {ta.size})")
    if derivative not in ("central", "svf"):
        raise TendonarmError(f"derivative must be 'central' or 'svf', got {derivative!r}")
    Phi, g0, g1 = svf_discretize(svf_cut, T, method)
    n = qa.size
    names = ["Ke", "De"] + (["-Ke*q_c"] if offset else [])
    # filtered straight into the columns: no (N, 2) filter buffers, no stacking copy
    Gamma = np.empty((n, len(names)))
    p = 0
    if derivative == "central":
        p = central_difference_coefficients(order).size
        svf_lowpass_kernel(qa, Phi, g0, g1, True, Gamma[:, 0])
        dq = central_derivative(qa, T, order)
        svf_lowpass_kernel(dq, Phi, g0, g1, True, Gamma[:, 1])
        del dq
    else:
        Qf = np.empty((n, 2))
        svf_kernel(qa, Phi, g0, g1, True, Qf)
        Gamma[:, :2] = Qf
        del Qf
    if offset:
        Gamma[:, 2] = 1.0  # F applied to a constant from its steady state
    y = np.empty(n)
    svf_lowpass_kernel(ta, Phi, g0, g1, True, y)
    settle = math.ceil(8.0 / (float(svf_cut) * T))
    start = min(max(settle, p), n)
    stop = max(n - p, start)
    return Regression(
        Gamma=Gamma,
        y=y,
        names=tuple(names),
        start=start,
        stop=stop,
        T=float(T),
        kind="svf",
        offset=bool(offset),
        svf_cut=float(svf_cut),
        derivative=derivative,
        delay=p,
        filter=(Phi, g0, g1),
    )


def discrete_regression(q: Any, tau: Any, T: float, offset: bool = False) -> Regression:
    """The seed's inverted discrete model, corrected: ``q(t) = a0 q(t-1) + b0 tau(t-1) (+ c)``.

    ``a0 = exp(-Ke T/De)``, ``b0 = (1 - a0)/Ke`` (exact zero-order hold of
    ``1/(De s + Ke)``), ``c = (1 - a0) q_c``. Row t of the result is time t+1 of
    the log (the first sample has no predecessor).

    Parameters
    ----------
    q : array_like, shape (N,)
        Joint angle [rad].
    tau : array_like, shape (N,)
        External torque [Nm].
    T : float
        Sample time [s].
    offset : bool
        Add the constant regressor for q_c.

    Returns
    -------
    Regression
        N - 1 rows, ``alpha = [a0, b0 (, c)]``.
    """
    qa = signal_array(q, "q")
    ta = signal_array(tau, "tau")
    if qa.size != ta.size:
        raise TendonarmError(f"q and tau differ in length ({qa.size} vs {ta.size})")
    cols = [qa[:-1], ta[:-1]]
    names = ["a0", "b0"]
    if offset:
        cols.append(np.ones(qa.size - 1))
        names.append("c")
    return Regression(
        Gamma=np.column_stack(cols),
        y=qa[1:].copy(),
        names=tuple(names),
        start=0,
        stop=qa.size - 1,
        T=float(T),
        kind="discrete",
        offset=bool(offset),
    )


def svf_to_physical(alpha: Any, offset: bool = False):
    """SVF parameters ``[Ke, De (, -Ke q_c)]`` (..., n) -> ``(Ke, De, q_c or None)``."""
    a = np.asarray(alpha, dtype=float)
    Ke, De = a[..., 0], a[..., 1]
    if not offset:
        return Ke, De, None
    with np.errstate(divide="ignore", invalid="ignore"):
        q_c = np.where(Ke != 0, -a[..., 2] / Ke, np.nan)
    return Ke, De, q_c


def physical_to_svf(Ke: Any, De: Any, q_c: Any = None) -> np.ndarray:
    """``(Ke, De[, q_c])`` -> SVF parameter vector ``[Ke, De (, -Ke q_c)]`` (..., n)."""
    Ke = np.asarray(Ke, dtype=float)
    De = np.asarray(De, dtype=float)
    cols = [Ke, De] if q_c is None else [Ke, De, -Ke * np.asarray(q_c, dtype=float)]
    return np.stack(np.broadcast_arrays(*cols), axis=-1)


def physical_to_discrete(Ke: Any, De: Any, T: float, q_c: Any = None) -> np.ndarray:
    """``(Ke, De[, q_c])`` -> ``[a0, b0 (, c)]`` of the exact ZOH model.

    ``a0 = exp(-Ke T / De)``, ``b0 = (1 - a0) / Ke``, ``c = (1 - a0) q_c``
    (``-expm1`` keeps ``1 - a0`` accurate when a0 is close to 1).
    """
    Ke = np.asarray(Ke, dtype=float)
    De = np.asarray(De, dtype=float)
    with np.errstate(divide="ignore"):
        x = -Ke * T / De
    a0 = np.exp(x)
    one_minus = -np.expm1(x)
    b0 = one_minus / Ke
    cols = [a0, b0] if q_c is None else [a0, b0, one_minus * np.asarray(q_c, dtype=float)]
    return np.stack(np.broadcast_arrays(*cols), axis=-1)


def discrete_to_physical(a0: Any, b0: Any, T: float, c: Any = None):
    """``[a0, b0 (, c)]`` -> ``(Ke, De, q_c or None)``; NaN where no physical pair exists.

    ``Ke = (1 - a0)/b0``, ``De = -Ke T / ln(a0)``, ``q_c = c / (1 - a0)``.
    A physical environment needs ``0 < a0 < 1`` and ``b0 > 0``.
    """
    a0 = np.asarray(a0, dtype=float)
    b0 = np.asarray(b0, dtype=float)
    ok = (a0 > 0) & (a0 < 1) & (b0 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        Ke = np.where(ok, (1.0 - a0) / b0, np.nan)
        De = np.where(ok, -Ke * T / np.log(np.where(ok, a0, 0.5)), np.nan)
        q_c = None if c is None else np.where(ok, np.asarray(c, float) / (1.0 - a0), np.nan)
    return Ke, De, q_c


@dataclass(frozen=True)
class DiscreteSensitivity:
    """How errors in the discrete parameters (a0, b0) map onto (Ke, De).

    Attributes
    ----------
    a0, b0 : float
        The exact ZOH parameters of the environment.
    dKe_da0, dKe_db0, dDe_da0, dDe_db0 : float
        Partial derivatives of ``Ke = (1 - a0)/b0`` and ``De = -Ke T/ln a0``.
    cond_Ke_a0, cond_De_a0 : float
        Relative condition numbers ``|a0/Ke dKe/da0|`` (= a0/(1 - a0)) and
        ``|a0/De dDe/da0|``: the relative error in Ke (De) per relative error in a0.
    a0_error_for_1pct_Ke : float
        Absolute error in a0 that alone makes a 1 % error in Ke: ``0.01 (1 - a0)``.
    """

    a0: float
    b0: float
    dKe_da0: float
    dKe_db0: float
    dDe_da0: float
    dDe_db0: float
    cond_Ke_a0: float
    cond_De_a0: float
    a0_error_for_1pct_Ke: float

    def to_dict(self) -> dict[str, float]:
        """Fields as a JSON-ready dict."""
        return {k: float(v) for k, v in self.__dict__.items()}


def discrete_sensitivity(Ke: float, De: float, T: float) -> DiscreteSensitivity:
    """Sensitivity of the (Ke, De) recovered from the discrete model to its (a0, b0).

    Parameters
    ----------
    Ke : float
        [Nm/rad], > 0.
    De : float
        [Nm s/rad], > 0.
    T : float
        Sample time [s].

    Returns
    -------
    DiscreteSensitivity

    Examples
    --------
    >>> s = discrete_sensitivity(3.7819, 3.8482, 1e-3)
    >>> round(s.a0, 5), round(s.cond_Ke_a0)
    (0.99902, 1017)
    """
    a0, b0 = (float(v) for v in physical_to_discrete(Ke, De, T))
    la = math.log(a0)
    om = -math.expm1(-Ke * T / De)  # 1 - a0
    dKe_da0 = -1.0 / b0
    dKe_db0 = -om / b0**2
    # De = -(1 - a0) T / (b0 ln a0)
    dDe_da0 = (T / b0) * (1.0 / la + om / (a0 * la * la))
    dDe_db0 = om * T / (b0 * b0 * la)
    return DiscreteSensitivity(
        a0=a0,
        b0=b0,
        dKe_da0=dKe_da0,
        dKe_db0=dKe_db0,
        dDe_da0=dDe_da0,
        dDe_db0=dDe_db0,
        cond_Ke_a0=abs(a0 * dKe_da0 / Ke),
        cond_De_a0=abs(a0 * dDe_da0 / De),
        a0_error_for_1pct_Ke=0.01 * om,
    )


def regression_condition(Gamma: Any) -> float:
    """2-norm condition number of the regressor matrix after scaling its columns to unit norm.

    Column scaling removes the mere difference of units; what remains measures how
    nearly collinear the regressors are (the loss of digits in least squares is
    about ``log10`` of it).

    Parameters
    ----------
    Gamma : array_like, shape (N, n)

    Returns
    -------
    float
    """
    G = np.asarray(Gamma, dtype=float)
    norms = np.sqrt([np.einsum("i,i->", G[:, j], G[:, j]) for j in range(G.shape[1])])
    if np.any(norms == 0):
        return math.inf
    # the singular values of G / norms are those of its R factor (no (N, n) copy)
    s = np.linalg.svd(r_factor(G, norms), compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


_R_BLOCK = 1 << 16  # rows per block of r_factor: (65536, n) at a time, ~1.5 MB


def r_factor(G: np.ndarray, scale: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
    """R of the QR factorization of ``[G / scale, y]`` (or ``G / scale``), shape (m, m).

    Accumulated over blocks of rows (TSQR: the R of ``[R_so_far; next block]``),
    as backward stable as one Householder QR of the whole matrix and without a
    copy of it. ``G`` (N, n) with N >= n + 1 rows; ``scale`` (n,) divides its columns.
    """
    m = G.shape[1] + (y is not None)
    R = np.empty((0, m))
    for a in range(0, G.shape[0], _R_BLOCK):
        block = np.empty((min(_R_BLOCK, G.shape[0] - a), m))
        np.divide(G[a : a + _R_BLOCK], scale, out=block[:, : G.shape[1]])
        if y is not None:
            block[:, -1] = y[a : a + _R_BLOCK]
        R = np.linalg.qr(np.concatenate([R, block]), mode="r")
    return R
