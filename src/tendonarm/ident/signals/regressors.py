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

from tendonarm._jit import jit
from tendonarm.errors import TendonarmError

__all__ = [
    "DiscreteSensitivity",
    "Regression",
    "StreamingSVF",
    "central_derivative",
    "central_difference_coefficients",
    "discrete_regression",
    "discrete_sensitivity",
    "discrete_to_physical",
    "physical_to_discrete",
    "physical_to_svf",
    "regression_condition",
    "state_variable_filter",
    "svf_discretize",
    "svf_regression",
    "svf_to_physical",
]

#: Default order of the central difference used for ``(s q)_f`` (8 samples each side).
DERIVATIVE_ORDER = 16


# --------------------------------------------------------------------------- coefficients


def central_difference_coefficients(order: int = DERIVATIVE_ORDER) -> np.ndarray:
    """Weights ``c_j`` of the maximally flat central difference of even ``order``.

    ``dx(k) ~= sum_{j=1}^{p} c_j (x(k+j) - x(k-j)) / T`` with ``p = order/2`` and
    ``c_j = (-1)^(j+1) (p!)^2 / (j (p-j)! (p+j)!)``; the error is O(T^order).

    Parameters
    ----------
    order : int
        Even order 2..40.

    Returns
    -------
    ndarray, shape (order/2,)
    """
    if not (isinstance(order, int | np.integer) and 2 <= order <= 40 and order % 2 == 0):
        raise TendonarmError(f"derivative order must be an even integer in 2..40, got {order!r}")
    p = int(order) // 2
    f = math.factorial
    return np.array(
        [(-1) ** (j + 1) * f(p) ** 2 / (j * f(p - j) * f(p + j)) for j in range(1, p + 1)],
        dtype=np.float64,
    )


def _stencil_table(p: int) -> np.ndarray:
    """Row r-1 holds the order-2r central weights (zero padded), r = 1..p; for the edges."""
    table = np.zeros((p, p))
    for r in range(1, p + 1):
        table[r - 1, :r] = central_difference_coefficients(2 * r)
    return table


def _exp_remainder(n: int, x: float) -> float:
    """``1 - exp(-x) sum_{k<=n} x^k/k!`` for x > 0: the regularized incomplete gamma ``P(n+1, x)``.

    Below x = 1 as the series ``exp(-x) sum_{k>n} x^k/k!`` (the difference would
    cancel to ``x^(n+1)/(n+1)!``), above directly (the result is then at least
    ``P(n+1, 1)``, 0.08 for n = 2, so no digits are lost).
    """
    if x < 1.0:
        term = x ** (n + 1) / math.factorial(n + 1)
        s = 0.0
        k = n + 1
        while term > 1e-17 * s:
            s += term
            k += 1
            term *= x / k
        return math.exp(-x) * s
    return 1.0 - math.exp(-x) * sum(x**k / math.factorial(k) for k in range(n + 1))


def svf_discretize(svf_cut: float, T: float, method: str = "foh"):
    """Discretize the SVF ``F(s) = wf^2/(s + wf)^2`` realized with states ``[x_f, (s x)_f]``.

    The continuous realization is ``d/dt [x1, x2] = [x2, -wf^2 x1 - 2 wf x2 + wf^2 u]``,
    so ``x1 = F u`` and ``x2 = s F u``. The discrete recursion is

        x(k+1) = Phi x(k) + g0 u(k) + g1 u(k+1)

    - ``"foh"``: exact for an input linear between samples (triangle hold);
    - ``"zoh"``: exact for an input held constant (``g1 = 0``);
    - ``"tustin"``: trapezoidal rule (``g0 = g1``).

    The exact forms are written out: ``A`` has the double eigenvalue ``-wf``, so
    ``exp(A s) = exp(-wf s) [[1 + wf s, s], [-wf^2 s, 1 - wf s]]`` and the hold
    integrals ``int_0^T exp(A s) B s^j ds`` are regularized incomplete gamma
    functions ``P(j + 2, x)`` of ``x = wf T`` (:func:`_exp_remainder`). They equal
    the exponential of the augmented matrix ``[[A T, B T, 0], [0, 0, 1], [0, 0, 0]]``
    to rounding (``scipy.linalg.expm``, which would wake BLAS's threads for a 4 x 4).

    Parameters
    ----------
    svf_cut : float
        ``wf`` [rad/s], > 0.
    T : float
        Sample time [s].
    method : {"foh", "zoh", "tustin"}

    Returns
    -------
    Phi : ndarray, shape (2, 2)
    g0, g1 : ndarray, shape (2,)
    """
    wf = float(svf_cut)
    if not (math.isfinite(wf) and wf > 0):
        raise TendonarmError(f"svf_cut must be a positive frequency in rad/s, got {svf_cut}")
    if not (math.isfinite(T) and T > 0):
        raise TendonarmError(f"sample time must be > 0 s, got {T}")
    if method in ("foh", "zoh"):
        x = wf * T
        ex = math.exp(-x)
        P2, P3 = _exp_remainder(1, x), _exp_remainder(2, x)
        Phi = ex * np.array([[1.0 + x, T], [-wf * x, 1.0 - x]])
        # zero-order hold: int_0^T exp(A s) B ds = [P(2, x), wf x exp(-x)]
        G1 = np.array([P2, wf * x * ex])
        if method == "zoh":
            return Phi, G1, np.zeros(2)
        # first-order hold: g0 = int_0^T exp(A s) B s/T ds, g1 = G1 - g0
        g0 = np.array([2.0 * P3 / x, (0.5 * x * x * ex - P3) / T])
        g1 = np.array([P2 - 2.0 * P3 / x, (0.5 * x * x * ex + P3) / T])
        return Phi, g0, g1
    A = np.array([[0.0, 1.0], [-wf * wf, -2.0 * wf]])
    B = np.array([0.0, wf * wf])
    if method == "tustin":
        L = np.linalg.inv(np.eye(2) - 0.5 * T * A)
        Phi = L @ (np.eye(2) + 0.5 * T * A)
        g = L @ B * (0.5 * T)
        return Phi, g.copy(), g.copy()
    raise TendonarmError(f"SVF discretization must be 'foh', 'zoh' or 'tustin', got {method!r}")


# --------------------------------------------------------------------------- kernels


@jit
def _svf_step(Phi, g0, g1, x1, x2, a, b):
    """One step of the discretized SVF from the state (x1, x2) with inputs u[k] = a, u[k+1] = b."""
    y1 = Phi[0, 0] * x1 + Phi[0, 1] * x2 + g0[0] * a + g1[0] * b
    y2 = Phi[1, 0] * x1 + Phi[1, 1] * x2 + g0[1] * a + g1[1] * b
    return y1, y2


@jit
def _svf_run(u, Phi, g0, g1, steady, xf, sxf, with_rate):
    """Run the discretized SVF over ``u`` into xf = x_f and, ``with_rate``, sxf = (s x)_f.

    ``xf``, ``sxf`` of shape (N,), e.g. columns of a matrix. ``steady``: start in
    the steady state of ``u[0]`` (x_f = u[0], (s x)_f = 0), otherwise at rest (0, 0).
    """
    n = u.shape[0]
    if steady:
        x1 = u[0]
    else:
        x1 = 0.0
    x2 = 0.0
    xf[0] = x1
    if with_rate:
        sxf[0] = x2
    for k in range(n - 1):
        x1, x2 = _svf_step(Phi, g0, g1, x1, x2, u[k], u[k + 1])
        xf[k + 1] = x1
        if with_rate:
            sxf[k + 1] = x2


@jit
def _svf_kernel(u, Phi, g0, g1, steady, out):
    """Run the discretized SVF over ``u``; out[:, 0] = x_f, out[:, 1] = (s x)_f (:func:`_svf_run`).

    ``out`` of shape (N, 2).
    """
    _svf_run(u, Phi, g0, g1, steady, out[:, 0], out[:, 1], True)


@jit
def _svf_lowpass_kernel(u, Phi, g0, g1, steady, out):
    """``x_f`` alone into ``out`` of shape (N,) (a column of a matrix): no (N, 2) buffer."""
    _svf_run(u, Phi, g0, g1, steady, out, out, False)


@jit
def _svf_adjoint_kernel(x, start, Phi, g0, g1, out):
    """``out = H^T z``, the SVF's adjoint, for ``z`` = x at rows start.. of out, zero elsewhere.

    The SVF run backwards in time from rest, ``x_f`` only: the arithmetic of
    :func:`_svf_kernel` on the reversed ``z``, without building z or reversing.
    """
    n = out.shape[0]
    stop = start + x.shape[0]
    x1 = 0.0
    x2 = 0.0
    out[n - 1] = x1
    for k in range(n - 1):
        i = n - 1 - k  # u[k] = z[i], u[k + 1] = z[i - 1]
        a = 0.0
        if start <= i < stop:
            a = x[i - start]
        b = 0.0
        if start <= i - 1 < stop:
            b = x[i - 1 - start]
        x1, x2 = _svf_step(Phi, g0, g1, x1, x2, a, b)
        out[i - 1] = x1


@jit
def _central_kernel(x, table, T, out):
    """Central difference of order 2p inside, shrinking stencils near the edges."""
    n = x.shape[0]
    p = table.shape[0]
    for i in range(n):
        r = min(p, i, n - 1 - i)
        if r == 0:
            # ends: second-order one-sided differences
            if i == 0:
                out[i] = (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * T)
            else:
                out[i] = (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) / (2.0 * T)
            continue
        acc = 0.0
        for j in range(1, r + 1):
            acc += table[r - 1, j - 1] * (x[i + j] - x[i - j])
        out[i] = acc / T


# --------------------------------------------------------------------------- filters


def _signal(x: Any, name: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise TendonarmError(f"{name} must be one-dimensional, got shape {a.shape}")
    if a.size < 3:
        raise TendonarmError(f"{name} needs at least 3 samples, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise TendonarmError(f"{name} contains NaN or inf")
    return a


def state_variable_filter(x: Any, T: float, svf_cut: float, method: str = "foh") -> np.ndarray:
    """Filter a signal with the SVF ``F(s) = wf^2/(s+wf)^2``: returns ``[x_f, (s x)_f]``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Uniformly sampled signal.
    T : float
        Sample time [s].
    svf_cut : float
        ``wf`` [rad/s].
    method : {"foh", "zoh", "tustin"}
        Discretization, see :func:`svf_discretize`.

    Returns
    -------
    ndarray, shape (N, 2)
        Filtered signal (unit of x) and its filtered derivative (unit of x per s).
        The filter starts in the steady state of ``x[0]``.
    """
    u = _signal(x, "x")
    Phi, g0, g1 = svf_discretize(svf_cut, T, method)
    out = np.empty((u.size, 2))
    _svf_kernel(u, Phi, g0, g1, True, out)
    return out


def central_derivative(x: Any, T: float, order: int = DERIVATIVE_ORDER) -> np.ndarray:
    """Zero-phase derivative of a sampled signal by a central difference of ``order``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal, N >= 3.
    T : float
        Sample time [s].
    order : int
        Even order; the stencil uses ``order/2`` samples on each side. Within
        ``order/2`` samples of the ends lower orders are used.

    Returns
    -------
    ndarray, shape (N,)
        Derivative (unit of x per s).
    """
    u = _signal(x, "x")
    table = _stencil_table(central_difference_coefficients(order).size)
    out = np.empty(u.size)
    _central_kernel(u, table, float(T), out)
    return out


# --------------------------------------------------------------------------- regressions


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
    qa = _signal(q, "q")
    ta = _signal(tau, "tau")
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
        _svf_lowpass_kernel(qa, Phi, g0, g1, True, Gamma[:, 0])
        dq = central_derivative(qa, T, order)
        _svf_lowpass_kernel(dq, Phi, g0, g1, True, Gamma[:, 1])
        del dq
    else:
        Qf = np.empty((n, 2))
        _svf_kernel(qa, Phi, g0, g1, True, Qf)
        Gamma[:, :2] = Qf
        del Qf
    if offset:
        Gamma[:, 2] = 1.0  # F applied to a constant from its steady state
    y = np.empty(n)
    _svf_lowpass_kernel(ta, Phi, g0, g1, True, y)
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
    qa = _signal(q, "q")
    ta = _signal(tau, "tau")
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


# --------------------------------------------------------------------------- conversions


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
    s = np.linalg.svd(_r_factor(G, norms), compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


_R_BLOCK = 1 << 16  # rows per block of _r_factor: (65536, n) at a time, ~1.5 MB


def _r_factor(G: np.ndarray, scale: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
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


# --------------------------------------------------------------------------- streaming


class StreamingSVF:
    """On-line SVF regressor for a user's own sampling loop (plain Python floats).

    Each :meth:`update` takes the newest ``(q, tau)`` and returns
    ``(gamma, y)`` for the SVF regression (``gamma = (q_f, (s q)_f[, 1])``,
    ``y = tau_f``), ready for :meth:`RecursiveLeastSquares.update
    <tendonarm.ident.recursive.RecursiveLeastSquares.update>`. With
    ``derivative="central"`` the regression row refers to the sample ``delay``
    steps back and ``None`` is returned while the first ``2 delay`` samples
    fill the window.

    Parameters
    ----------
    svf_cut : float
        ``wf`` [rad/s].
    T : float
        Sample time [s].
    offset : bool
        Append the constant regressor (contact offset).
    derivative : {"central", "svf"}
        See :func:`svf_regression`; ``"svf"`` has no delay.
    order : int
        Order of the central difference.
    method : {"foh", "zoh", "tustin"}
        Discretization of F.
    """

    __slots__ = (
        "T",
        "_buf_q",
        "_buf_tau",
        "_c",
        "_count",
        "_delay",
        "_derivative",
        "_fd",
        "_fq",
        "_ft",
        "_g",
        "_offset",
        "_prev",
        "_started",
    )  # fmt: skip

    def __init__(
        self,
        svf_cut: float,
        T: float,
        offset: bool = False,
        *,
        derivative: str = "central",
        order: int = DERIVATIVE_ORDER,
        method: str = "foh",
    ):
        Phi, g0, g1 = svf_discretize(svf_cut, T, method)
        if derivative not in ("central", "svf"):
            raise TendonarmError(f"derivative must be 'central' or 'svf', got {derivative!r}")
        self._g = (
            float(Phi[0, 0]), float(Phi[0, 1]), float(Phi[1, 0]), float(Phi[1, 1]),
            float(g0[0]), float(g0[1]), float(g1[0]), float(g1[1]),
        )  # fmt: skip
        self.T = float(T)
        self._offset = bool(offset)
        self._derivative = derivative
        self._c = tuple(float(c) for c in central_difference_coefficients(order))
        self._delay = len(self._c) if derivative == "central" else 0
        self._buf_q: list[float] = []
        self._buf_tau: list[float] = []
        self._count = 0
        self._started = False
        self._fq = [0.0, 0.0]
        self._fd = [0.0, 0.0]
        self._ft = [0.0, 0.0]
        self._prev = (0.0, 0.0, 0.0)

    @property
    def delay(self) -> int:
        """Samples by which the returned regression row lags the newest input."""
        return self._delay

    def _step(self, s: list, a: float, b: float) -> None:
        p00, p01, p10, p11, a0, a1, b0, b1 = self._g
        x1, x2 = s
        s[0] = p00 * x1 + p01 * x2 + a0 * a + b0 * b
        s[1] = p10 * x1 + p11 * x2 + a1 * a + b1 * b

    def update(self, q: float, tau: float):
        """Feed one sample; return ``(gamma, y)`` or None while the window fills.

        Parameters
        ----------
        q : float
            Joint angle [rad].
        tau : float
            External torque [Nm].

        Returns
        -------
        (tuple of float, float) or None
        """
        q = float(q)
        tau = float(tau)
        if self._derivative == "central":
            p = self._delay
            bq = self._buf_q
            bt = self._buf_tau
            bq.append(q)
            bt.append(tau)
            if len(bq) < 2 * p + 1:
                return None
            if len(bq) > 2 * p + 1:
                del bq[0]
                del bt[0]
            d = 0.0
            for j, c in enumerate(self._c, start=1):
                d += c * (bq[p + j] - bq[p - j])
            d /= self.T
            qi = bq[p]
            ti = bt[p]
        else:
            qi, ti, d = q, tau, 0.0
        if not self._started:
            self._started = True
            self._fq = [qi, 0.0]
            self._fd = [d, 0.0]
            self._ft = [ti, 0.0]
        else:
            q0, t0, d0 = self._prev
            self._step(self._fq, q0, qi)
            self._step(self._ft, t0, ti)
            if self._derivative == "central":
                self._step(self._fd, d0, d)
        self._prev = (qi, ti, d)
        dqf = self._fd[0] if self._derivative == "central" else self._fq[1]
        gamma = (self._fq[0], dqf, 1.0) if self._offset else (self._fq[0], dqf)
        return gamma, self._ft[0]
