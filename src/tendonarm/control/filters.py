"""Discrete filters of the controller: Tustin design and explicit-state kernels.

Design functions return ``(b, a)``: numerator and denominator coefficients in
ascending powers of ``z^-1`` with ``a[0] = 1`` (the ``lfilter`` / MATLAB
``tfdata(..., 'v')`` convention). Continuous transfer functions are given as
``(num, den)`` in descending powers of ``s`` (MATLAB ``tf(num, den)``).

:func:`tustin` is the bilinear map ``s = (2/T)(1 - z^-1)/(1 + z^-1)`` without
pre-warping, which is what Octave/MATLAB ``c2d(sys, T, 'tustin')`` computes.

Run time uses a :class:`FilterBank`: the coefficients of K filters padded to
one order n as plain arrays ``b``, ``a`` of shape (K, n+1), and a state array
``z`` of shape (K, n) that the caller owns. The kernels :func:`filter_step`,
:func:`filter_init`, :func:`filter_block`, :func:`filter_step_all`,
:func:`filter_chain` and :func:`filter_chain_init` are
numba-compiled (``tendonarm._jit.jit``) and take only those arrays, so a
compiled controller can call them from its own kernels; with
``NUMBA_DISABLE_JIT=1`` the same source runs as plain Python.

Numerics: a direct form of high order with poles near z = 1 is ill-conditioned
in float64. The thesis's reference pre-filter ``(5/(s+5))^4`` at T = 1 ms has
``sum(a) = 6.2e-10`` from coefficients of size 6, so its realized DC gain is
``1 + 4.7e-7`` and its step response settles 7e-7 off. The same filter run as
a cascade of first-order sections (:func:`lowpass_sections`,
:func:`filter_chain`) settles to 1e-14. Use sections for slow, high-order
low-passes where such an offset matters.

Example
-------
>>> b, a = lowpass(100.0, 2, 0.001)
>>> bank = FilterBank([(b, a)], names=["rfob"])
>>> z = bank.new_state()
>>> y0 = filter_init(bank.b, bank.a, z, 0, 1.0)   # start settled at u = 1
>>> round(filter_step(bank.b, bank.a, z, 0, 1.0), 12)
1.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.polynomial import polynomial as P

from tendonarm._jit import jit, jit_hot, jit_hot_inline

__all__ = [
    "FilterBank",
    "dc_gain",
    "filter_block",
    "filter_chain",
    "filter_chain_init",
    "filter_chain_n",
    "filter_init",
    "filter_step",
    "filter_step_all",
    "filter_step_n",
    "filtered_derivative",
    "lowpass",
    "lowpass_s",
    "lowpass_sections",
    "motor_loop_inverse",
    "motor_loop_inverse_sections",
    "motor_position_model",
    "motor_velocity_model",
    "pd_with_filter",
    "pseudo_derivative",
    "tustin",
]


# -- design ---------------------------------------------------------------------------------
def _poly(p, name: str) -> np.ndarray:
    p = np.atleast_1d(np.asarray(p, dtype=np.float64))
    if p.ndim != 1 or p.size == 0 or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a non-empty 1-D list of finite numbers, got {p!r}")
    nz = np.flatnonzero(p)
    if nz.size == 0:
        return np.zeros(1)
    return p[nz[0] :]


def tustin(num, den, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear (Tustin) discretization of ``num(s)/den(s)``, no pre-warping.

    Substitutes ``s = (2/T)(1 - w)/(1 + w)``, ``w = z^-1``, and multiplies
    numerator and denominator by ``(1 + w)^n``, n = deg den: the result equals
    Octave/MATLAB ``tfdata(c2d(tf(num, den), T, 'tustin'), 'v')``.

    Parameters
    ----------
    num, den : array_like
        Polynomials in descending powers of s; ``deg num <= deg den`` (proper).
    T : float
        Sample time [s].

    Returns
    -------
    b, a : ndarray, shape (n+1,)
        Coefficients in ascending powers of ``z^-1``, ``a[0] = 1``.

    Raises
    ------
    ValueError
        For an improper transfer function, a zero denominator or ``T <= 0``.
    """
    num = _poly(num, "num")
    den = _poly(den, "den")
    if not T > 0:
        raise ValueError(f"sample time T must be > 0, got {T}")
    if den[0] == 0.0:
        raise ValueError("den must not be the zero polynomial")
    n = den.size - 1
    if num.size - 1 > n:
        raise ValueError(
            f"improper transfer function (numerator degree {num.size - 1} > denominator "
            f"degree {n}); make it proper with a low-pass first"
        )
    h = 0.5 * T  # multiply through by (T/2)^n: each s^j term gets (T/2)^(n-j)

    def substitute(p: np.ndarray) -> np.ndarray:
        out = np.zeros(n + 1)
        for j, coef in enumerate(p[::-1]):  # j = power of s
            if coef == 0.0:
                continue
            term = P.polymul(P.polypow([1.0, -1.0], j), P.polypow([1.0, 1.0], n - j))
            out[: term.size] += coef * h ** (n - j) * term
        return out

    b = substitute(num)
    a = substitute(den)
    return b / a[0], a / a[0]


def _first_order_sections(cuts_num, cuts_den, gain: float, T: float):
    """Tustin of ``gain * prod(s + cn) / prod(s + cd)`` built section by section.

    ``s + c`` maps to ``((2 + cT) - (2 - cT) w) / (T (1 + w))``; pairing the
    factors keeps every coefficient well scaled.
    """
    if len(cuts_num) > len(cuts_den):
        raise ValueError("improper transfer function: more zeros than poles")
    b = np.array([gain])
    a = np.array([1.0])
    # np.convolve, not polymul: polymul trims a zero trailing coefficient (c T = 2 exactly)
    for c in cuts_num:
        b = np.convolve(b, [(2.0 + c * T) / T, -(2.0 - c * T) / T])
    for c in cuts_den:
        a = np.convolve(a, [(2.0 + c * T) / T, -(2.0 - c * T) / T])
    # the (1 + w) factors of unmatched poles move to the numerator
    b = P.polymul(b, P.polypow([1.0, 1.0], len(cuts_den) - len(cuts_num)))
    b = np.concatenate([b, np.zeros(a.size - b.size)])
    return b / a[0], a / a[0]


def lowpass_s(cut: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(cut / (s + cut))^order`` as ``(num, den)`` in descending powers of s."""
    _check_cut(cut, "cut")
    order = _check_order(order)
    den = np.poly(np.full(order, -float(cut))) if order else np.ones(1)
    return np.array([float(cut) ** order]), np.asarray(den, dtype=np.float64)


def lowpass(cut: float, order: int, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Tustin of the ``order``-fold low-pass ``(cut / (s + cut))^order``.

    Parameters
    ----------
    cut : float
        Cut-off (the pole) [rad/s].
    order : int
        Number of first-order factors (0 gives a unit gain).
    T : float
        Sample time [s].

    Returns
    -------
    b, a : ndarray, shape (order+1,)
        ``a[0] = 1``; DC gain 1.
    """
    _check_cut(cut, "cut")
    order = _check_order(order)
    return _first_order_sections([], [float(cut)] * order, float(cut) ** order, T)


def lowpass_sections(cut: float, order: int, T: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`lowpass` as ``order`` first-order sections, to run with :func:`filter_chain`.

    Each section is ``b = cT/(2+cT) [1, 1]``, ``a = [1, -(2-cT)/(2+cT)]``,
    with DC gain 1 to round-off, whatever the cut-off.

    Returns
    -------
    list of (b, a), each of shape (2,)
    """
    _check_cut(cut, "cut")
    order = _check_order(order)
    return [_first_order_sections([], [float(cut)], float(cut), T) for _ in range(order)]


def motor_velocity_model(J: float, D: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Tustin of a motor's torque-to-velocity model ``1 / (J s + D)``.

    This is the thesis's ``motor1 = c2d(tf(1, [J D]), T, 'tustin')`` (and its
    ``mp.motor``): input motor torque [Nm], output angular velocity [rad/s];
    DC gain ``1/D``. Integrate the output (or use
    :func:`motor_position_model`) for the angle.

    Parameters
    ----------
    J : float
        Rotor inertia [kg m^2].
    D : float
        Viscous friction [Nm s/rad].
    T : float
        Sample time [s].
    """
    if not J > 0 or not D >= 0:
        raise ValueError(f"need J > 0 and D >= 0, got J = {J}, D = {D}")
    return tustin([1.0], [J, D], T)


def motor_position_model(J: float, D: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Tustin of a motor's torque-to-angle model ``1 / (J s^2 + D s)``.

    Has a pole at ``z = 1`` (an integrator): :func:`filter_init` refuses it.

    Parameters
    ----------
    J : float
        Rotor inertia [kg m^2].
    D : float
        Viscous friction [Nm s/rad].
    T : float
        Sample time [s].
    """
    if not J > 0 or not D >= 0:
        raise ValueError(f"need J > 0 and D >= 0, got J = {J}, D = {D}")
    return tustin([1.0], [J, D, 0.0], T)


def motor_loop_inverse(
    mTC: float, fCcut: float, T: float, *, loop_order: int = 3, filter_order: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """The pre-filter ``G_F / G_m`` of the tension loop (4.4.1, Figure 4.5), one filter.

    The closed motor-angle loop is ``G_m = (mTC / (s + mTC))^3`` (triple pole
    placement of 4.4.2); its inverse is made proper by
    ``G_F = (fCcut / (s + fCcut))^4``:

    ``G_F / G_m = (s + mTC)^3 / mTC^3 * (fCcut / (s + fCcut))^4``.

    Parameters
    ----------
    mTC : float
        Triple pole of the motor loop [rad/s] (``cp.mTC``).
    fCcut : float
        Cut-off of G_F [rad/s] (``cp.fCcut``).
    T : float
        Sample time [s].
    loop_order, filter_order : int
        Orders of G_m and G_F; ``loop_order <= filter_order``.

    Returns
    -------
    b, a : ndarray, shape (filter_order+1,)
        DC gain 1.
    """
    _check_cut(mTC, "mTC")
    _check_cut(fCcut, "fCcut")
    loop_order, filter_order = _check_order(loop_order), _check_order(filter_order)
    if loop_order > filter_order:
        raise ValueError(
            f"G_F of order {filter_order} cannot make the inverse of a loop of order "
            f"{loop_order} proper"
        )
    gain = float(fCcut) ** filter_order / float(mTC) ** loop_order
    return _first_order_sections([float(mTC)] * loop_order, [float(fCcut)] * filter_order, gain, T)


def motor_loop_inverse_sections(
    mTC: float, fCcut: float, T: float, *, loop_order: int = 3, filter_order: int = 4
) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`motor_loop_inverse` as first-order sections for :func:`filter_chain`.

    ``loop_order`` sections ``(s + mTC)/mTC * fCcut/(s + fCcut)`` followed by
    ``filter_order - loop_order`` low-pass sections ``fCcut/(s + fCcut)``;
    every section has DC gain 1.

    Returns
    -------
    list of (b, a), each of shape (2,)
    """
    _check_cut(mTC, "mTC")
    _check_cut(fCcut, "fCcut")
    loop_order, filter_order = _check_order(loop_order), _check_order(filter_order)
    if loop_order > filter_order:
        raise ValueError(
            f"G_F of order {filter_order} cannot make the inverse of a loop of order "
            f"{loop_order} proper"
        )
    m, c = float(mTC), float(fCcut)
    lead = [_first_order_sections([m], [c], c / m, T) for _ in range(loop_order)]
    lag = [_first_order_sections([], [c], c, T) for _ in range(filter_order - loop_order)]
    return lead + lag


def pd_with_filter(Kp: float, Kd: float, cut: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Tustin of the PD with filter ``C(s) = (Kp + Kd s) cut / (s + cut)`` (4.4.2, 4.4.3).

    Parameters
    ----------
    Kp : float
        Proportional gain [output/input].
    Kd : float
        Derivative gain [output s/input].
    cut : float
        Filter pole [rad/s].
    T : float
        Sample time [s].

    Returns
    -------
    b, a : ndarray, shape (2,)
        DC gain Kp.
    """
    _check_cut(cut, "cut")
    return tustin([Kd * cut, Kp * cut], [1.0, cut], T)


def filtered_derivative(
    cut: float, order: int, T: float, derivative_order: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Tustin of ``s^k (cut / (s + cut))^order``, k = ``derivative_order`` <= ``order``.

    Differentiates a measured signal through a low-pass without a numerical
    double difference; e.g. k = 2 with the RFOB's 2nd-order G_L gives the
    filtered acceleration of (4.15).

    Parameters
    ----------
    cut : float
        Low-pass pole [rad/s].
    order : int
        Order of the low-pass.
    T : float
        Sample time [s].
    derivative_order : int
        Power k of s.

    Returns
    -------
    b, a : ndarray, shape (order+1,)
        DC gain 0 for k >= 1.
    """
    _check_cut(cut, "cut")
    order, k = _check_order(order), _check_order(derivative_order)
    if k > order:
        raise ValueError(f"s^{k} through a low-pass of order {order} is improper")
    num = np.zeros(k + 1)
    num[0] = float(cut) ** order
    return tustin(num, lowpass_s(cut, order)[1], T)


def pseudo_derivative(cut: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Tustin of the pseudo-derivative ``s cut / (s + cut)`` [1/s]: velocity from an angle.

    Parameters
    ----------
    cut : float
        Bandwidth [rad/s] (``ControllerParams.velocity_cut``).
    T : float
        Sample time [s].
    """
    return filtered_derivative(cut, 1, T, 1)


def dc_gain(b, a) -> float:
    """DC gain ``sum(b) / sum(a)`` of a discrete filter (inf for a pole at z = 1)."""
    sb, sa = float(np.sum(b)), float(np.sum(a))
    if sa == 0.0:
        return math.copysign(math.inf, sb) if sb != 0.0 else math.nan
    return sb / sa


def _check_cut(cut: float, name: str) -> None:
    if not (
        isinstance(cut, int | float | np.floating | np.integer) and math.isfinite(cut) and cut > 0
    ):
        raise ValueError(f"{name} must be a positive frequency in rad/s, got {cut!r}")


def _check_order(order: int) -> int:
    if isinstance(order, bool) or int(order) != order or order < 0:
        raise ValueError(f"filter order must be an integer >= 0, got {order!r}")
    return int(order)


# -- run time -------------------------------------------------------------------------------
class FilterBank:
    """K discrete filters with coefficients padded to a common order n.

    Parameters
    ----------
    filters : sequence of (b, a)
        Coefficients in powers of ``z^-1`` (any orders; ``a[0]`` need not be 1,
        each filter is normalized by it).
    names : sequence of str, optional
        A name per filter, for :meth:`index`.

    Attributes
    ----------
    b, a : ndarray, shape (K, n+1), C-contiguous float64
        Padded with trailing zeros; ``a[:, 0] = 1``. n >= 1.
    names : tuple of str
    order : int
        n, the padded order (the number of state entries per filter).
    orders : ndarray of int64, shape (K,)
        Each filter's own order (<= n), for :func:`filter_step_n`: a bank
        that mixes first-order filters with a fifth-order one need not run
        them all at order five.
    """

    __slots__ = ("a", "b", "names", "order", "orders")

    def __init__(self, filters: Sequence[tuple], names: Sequence[str] | None = None):
        filters = list(filters)
        if not filters:
            raise ValueError("a FilterBank needs at least one filter")
        pairs = []
        for k, (b, a) in enumerate(filters):
            b = np.atleast_1d(np.asarray(b, dtype=np.float64))
            a = np.atleast_1d(np.asarray(a, dtype=np.float64))
            if b.ndim != 1 or a.ndim != 1 or a.size == 0 or a[0] == 0.0:
                raise ValueError(
                    f"filter {k}: need 1-D b and a with a[0] != 0 (a[0] = 0 is non-causal)"
                )
            pairs.append((b / a[0], a / a[0]))
        # coefficients are in powers of z^-1, so any lengths are causal (FIR: a = [1])
        n = max(1, max(max(a.size, b.size) - 1 for b, a in pairs))
        self.b = np.zeros((len(pairs), n + 1))
        self.a = np.zeros((len(pairs), n + 1))
        for k, (b, a) in enumerate(pairs):
            self.b[k, : b.size] = b
            self.a[k, : a.size] = a
        self.order = n
        self.orders = np.array([max(a.size, b.size) - 1 for b, a in pairs], dtype=np.int64)
        if names is None:
            names = [f"f{k}" for k in range(len(pairs))]
        names = tuple(str(s) for s in names)
        if len(names) != len(pairs) or len(set(names)) != len(names):
            raise ValueError("names must be unique, one per filter")
        self.names = names

    def __len__(self) -> int:
        return self.b.shape[0]

    def __repr__(self) -> str:
        return f"FilterBank({len(self)} filters, order {self.order}: {', '.join(self.names)})"

    def new_state(self) -> np.ndarray:
        """Zero state, shape (K, n)."""
        return np.zeros((len(self), self.order))

    def index(self, name: str) -> int:
        """Row of the filter called ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no filter {name!r}; have {', '.join(self.names)}") from None

    def dc_gains(self) -> np.ndarray:
        """DC gain of every filter, shape (K,)."""
        return np.array([dc_gain(b, a) for b, a in zip(self.b, self.a, strict=True)])


@jit_hot_inline
def filter_step_n(b, a, z, i, u, n):
    """Advance filter ``i`` of order ``n`` by one sample (direct form II transposed).

    Parameters
    ----------
    b, a : ndarray, shape (K, n_max+1)
        Bank coefficients, ``a[i, 0] = 1``; those of filter ``i`` above
        order ``n`` are zero.
    z : ndarray, shape (K, n_max)
        State; row ``i`` is updated in place (its entries from ``n`` on stay zero).
    i : int
        Filter index.
    u : float
        Input sample.
    n : int
        The filter's own order (``FilterBank.orders[i]``), at most ``n_max``.

    Returns
    -------
    y : float
        Output sample, identical to ``scipy.signal.lfilter`` with the same state,
        and to :func:`filter_step` (the skipped terms are exact zeros).
    """
    if n == 0:
        return b[i, 0] * u
    # operation order of scipy's lfilter, so both round alike
    y = z[i, 0] + b[i, 0] * u
    if n == 1:  # the bank's commonest orders written out (the loop's operations, in order)
        z[i, 0] = u * b[i, 1] - y * a[i, 1]
        return y
    if n == 2:
        z[i, 0] = z[i, 1] + u * b[i, 1] - y * a[i, 1]
        z[i, 1] = u * b[i, 2] - y * a[i, 2]
        return y
    for k in range(n - 1):
        z[i, k] = z[i, k + 1] + u * b[i, k + 1] - y * a[i, k + 1]
    z[i, n - 1] = u * b[i, n] - y * a[i, n]
    return y


@jit_hot
def filter_step(b, a, z, i, u):
    """Advance filter ``i`` by one sample (direct form II transposed).

    Parameters
    ----------
    b, a : ndarray, shape (K, n+1)
        Bank coefficients, ``a[i, 0] = 1``.
    z : ndarray, shape (K, n)
        State; row ``i`` is updated in place.
    i : int
        Filter index.
    u : float
        Input sample.

    Returns
    -------
    y : float
        Output sample, identical to ``scipy.signal.lfilter`` with the same state.
    """
    return filter_step_n(b, a, z, i, u, z.shape[1])


@jit
def filter_init(b, a, z, i, u0):
    """Set row ``i`` of ``z`` to the steady state for the constant input ``u0``.

    A filter so initialized outputs ``dc_gain * u0`` from its first sample on
    (a reference pre-filter started at q0 does not move the arm).

    Parameters
    ----------
    b, a : ndarray, shape (K, n+1)
    z : ndarray, shape (K, n)
        Row ``i`` is overwritten.
    i : int
    u0 : float
        The constant input.

    Returns
    -------
    y0 : float
        The steady output ``sum(b) / sum(a) * u0``.

    Raises
    ------
    ValueError
        The filter has a pole at z = 1 (no steady state).
    """
    n = z.shape[1]
    sa = 0.0
    sb = 0.0
    scale = 0.0
    for k in range(n + 1):
        sa += a[i, k]
        sb += b[i, k]
        scale += abs(a[i, k])
    if abs(sa) <= 1e-14 * scale:
        raise ValueError("filter_init: the filter has a pole at z = 1 and no steady state")
    y = sb / sa * u0
    if n == 0:
        return y
    z[i, n - 1] = b[i, n] * u0 - a[i, n] * y
    for k in range(n - 2, -1, -1):
        z[i, k] = b[i, k + 1] * u0 - a[i, k + 1] * y + z[i, k + 1]
    return y


@jit
def filter_block(b, a, z, i, u):
    """Run filter ``i`` over a signal ``u`` (n_steps,), updating ``z``; returns y (n_steps,)."""
    y = np.empty(u.shape[0])
    for t in range(u.shape[0]):
        y[t] = filter_step(b, a, z, i, u[t])
    return y


@jit
def filter_step_all(b, a, z, u, out):
    """Advance every filter k of the bank with its own input ``u[k]``.

    Parameters
    ----------
    b, a : ndarray, shape (K, n+1)
    z : ndarray, shape (K, n)
        Updated in place.
    u : ndarray, shape (K,)
        One input per filter.
    out : ndarray, shape (K,)
        Receives the outputs; also returned.
    """
    for k in range(b.shape[0]):
        out[k] = filter_step(b, a, z, k, u[k])
    return out


@jit_hot
def filter_chain(b, a, z, i0, count, u):
    """Pass ``u`` through rows ``i0, ..., i0 + count - 1`` in series (a cascade).

    Parameters
    ----------
    b, a : ndarray, shape (K, n+1)
    z : ndarray, shape (K, n)
        Rows ``i0 .. i0+count-1`` are updated in place.
    i0, count : int
        First row and number of sections.
    u : float
        Input sample.

    Returns
    -------
    y : float
        Output of the last section.
    """
    y = u
    for k in range(i0, i0 + count):
        y = filter_step(b, a, z, k, y)
    return y


@jit_hot_inline
def filter_chain_n(b, a, z, orders, i0, count, u):
    """:func:`filter_chain` with section ``k`` at its own order ``orders[k]``.

    See :func:`filter_step_n`; the result equals :func:`filter_chain`'s.
    """
    y = u
    for k in range(i0, i0 + count):
        y = filter_step_n(b, a, z, k, y, orders[k])
    return y


@jit
def filter_chain_init(b, a, z, i0, count, u0):
    """Steady state of the cascade :func:`filter_chain` for the constant input ``u0``.

    Returns
    -------
    y0 : float
        The cascade's steady output.
    """
    y = u0
    for k in range(i0, i0 + count):
        y = filter_init(b, a, z, k, y)
    return y
