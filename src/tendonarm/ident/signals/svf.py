"""The state-variable filter and the central derivative (thesis 5.3).

The SVF ``w^2 / (s + w)^2`` discretized exactly (:func:`svf_discretize`), run over a
signal (:func:`state_variable_filter`) or streamed (:class:`StreamingSVF`); the
central difference of order 16 (:func:`central_derivative`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm._jit import jit
from tendonarm.errors import TendonarmError

__all__ = [
    "DERIVATIVE_ORDER",
    "StreamingSVF",
    "central_derivative",
    "central_difference_coefficients",
    "signal_array",
    "state_variable_filter",
    "svf_adjoint_kernel",
    "svf_discretize",
    "svf_kernel",
    "svf_lowpass_kernel",
]

#: Default order of the central difference used for ``(s q)_f`` (8 samples each side).
DERIVATIVE_ORDER = 16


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
def svf_kernel(u, Phi, g0, g1, steady, out):
    """Run the discretized SVF over ``u``; out[:, 0] = x_f, out[:, 1] = (s x)_f (:func:`_svf_run`).

    ``out`` of shape (N, 2).
    """
    _svf_run(u, Phi, g0, g1, steady, out[:, 0], out[:, 1], True)


@jit
def svf_lowpass_kernel(u, Phi, g0, g1, steady, out):
    """``x_f`` alone into ``out`` of shape (N,) (a column of a matrix): no (N, 2) buffer."""
    _svf_run(u, Phi, g0, g1, steady, out, out, False)


@jit
def svf_adjoint_kernel(x, start, Phi, g0, g1, out):
    """``out = H^T z``, the SVF's adjoint, for ``z`` = x at rows start.. of out, zero elsewhere.

    The SVF run backwards in time from rest, ``x_f`` only: the arithmetic of
    :func:`svf_kernel` on the reversed ``z``, without building z or reversing.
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


def signal_array(x: Any, name: str) -> np.ndarray:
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
    u = signal_array(x, "x")
    Phi, g0, g1 = svf_discretize(svf_cut, T, method)
    out = np.empty((u.size, 2))
    svf_kernel(u, Phi, g0, g1, True, out)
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
    u = signal_array(x, "x")
    table = _stencil_table(central_difference_coefficients(order).size)
    out = np.empty(u.size)
    _central_kernel(u, table, float(T), out)
    return out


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
        "_delay",
        "_derivative",
        "_fd",
        "_fq",
        "_ft",
        "_g",
        "_offset",
        "_prev",
        "_started",
        "check_count",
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
        self.check_count = 0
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
