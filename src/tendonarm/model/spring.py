"""SAT springs: the exponential approximation, its inverse and stiffness, the plant's hysteresis.

Approximation (2.3, 4.6), per tendon i::

    f_a(l) = a1 exp(a2 l) + a3          for l > 0, and 0 for a slack tendon
    z(l)   = df_a/dl = a2 f_a + a1 a2   (4.8 with a3 = -a1: c = a2, d = a1 a2)

Plant (design.md section 2): the real spring's stretching and shrinking
curves differ. Its force is a backbone ``f_b`` (exponential, with the plant's
own constants) plus a hysteretic force ``h`` with Bouc-Wen-like dynamics::

    dh/dt = rate |dl/dt| (sign(dl/dt) h_max(l) - h),
    h_max(l) = width tanh(ratio f_b(l) / width),
    f_r = max(0, f_b(l) + h)   for l > 0, and 0 for a slack tendon.

``h`` saturates towards +h_max while the spring stretches and towards -h_max
while it shrinks, so the loop has positive area; its width grows with the
force and closes at slack, as in the thesis's Figure 2.4.
"""

from __future__ import annotations

import numpy as np

from tendonarm._jit import jit
from tendonarm._libm import libm_exp, libm_log
from tendonarm.model.params import HysteresisParams, SpringParams, as_array

__all__ = [
    "ExponentialSpring",
    "HystereticSpring",
    "hysteresis_loop",
]


# -- the law, once: plain arithmetic that runs on floats (kernels) and arrays (classes) -------
@jit
def sat_law(ex, l, a1, a2, a3):
    """The SAT law of a taut spring from ``ex = exp(a2 l)``: force, stiffness, energy.

    Returns ``(a1 ex + a3, a1 a2 ex, a1/a2 (ex - 1) + a3 l)``: the force
    ``f_a(l)`` [N] (before clipping at 0), ``z = df_a/dl`` [N/m] and
    ``int_0^l f_a`` [J]. The one source of these formulas: the scalar kernels
    call it with ``math.exp``, the NumPy classes with arrays and ``np.exp``
    (each keeps its own exp: numpy's differs from libm's by an ulp in a few
    per cent of arguments, and the logs stay bit for bit as they were).
    """
    return a1 * ex + a3, a1 * a2 * ex, a1 / a2 * (ex - 1.0) + a3 * l


@jit
def sat_inverse_ratio(f, a1, a3):
    """``(f - a3)/a1``: the spring is taut at tension ``f`` iff it exceeds 1; l = ln(it)/a2."""
    return (f - a3) / a1


@jit
def hysteresis_hmax(e, width):
    """``h_max = width tanh(v)`` from ``e = exp(-2 v)``, ``v = ratio f_b / width`` [N].

    ``tanh(v) = (1 - e)/(1 + e)``: one exp costs half a tanh, and the absolute
    error stays at rounding level (width * 1e-16 N).
    """
    return width * (1.0 - e) / (1.0 + e)


@jit
def sat_force(l, a1, a2, a3):
    """``f_a(l)`` for one spring [N]; zero when slack (l <= 0) and never negative."""
    return sat_force_energy(l, a1, a2, a3)[0]


@jit
def sat_force_energy(l, a1, a2, a3):
    """``(f_a(l), int_0^l f_b)``: the spring's force [N] and backbone energy [J] from one exp.

    :func:`sat_force` and :func:`backbone_energy` take their half of it; the
    plant's derivative needs both at every evaluation, and the ``exp`` is a
    spring's costliest arithmetic.
    """
    if l <= 0.0:
        return 0.0, 0.0
    return sat_taut_force_energy(libm_exp(a2 * l), l, a1, a2, a3)


@jit
def sat_taut_force_energy(ex, l, a1, a2, a3):
    """:func:`sat_force_energy` of a taut spring (``l > 0``) from ``ex = exp(a2 l)``."""
    f, _, e = sat_law(ex, l, a1, a2, a3)
    return (f if f > 0.0 else 0.0), e


@jit
def sat_stiffness(l, a1, a2, a3):
    """``z = df_a/dl = a1 a2 exp(a2 l)`` [N/m] while taut, 0 when slack."""
    if l <= 0.0:
        return 0.0
    return sat_law(libm_exp(a2 * l), l, a1, a2, a3)[1]


@jit
def sat_inverse(f, a1, a2, a3):
    """Elongation ``l = ln((f - a3)/a1)/a2`` that gives tension ``f`` [m]; 0 for f <= f_a(0)."""
    x = sat_inverse_ratio(f, a1, a3)
    if x <= 1.0:
        return 0.0
    return libm_log(x) / a2


@jit
def hysteresis_rate_at(fb, dl, h, width, ratio, rate):
    """``dh/dt`` [N/s] for a backbone force ``fb`` [N] already computed (the hot loop has it)."""
    if width <= 0.0:
        return 0.0
    hmax = hysteresis_hmax(libm_exp(-2.0 * ratio * fb / width), width)
    return hysteresis_rate_hmax(hmax, dl, h, rate)


@jit
def hysteresis_rate_hmax(hmax, dl, h, rate):
    """``dh/dt`` [N/s] for the saturation ``hmax`` [N] of :func:`hysteresis_hmax` at hand."""
    if dl > 0.0:
        return rate * dl * (hmax - h)
    return rate * (-dl) * (-hmax - h)


@jit
def hysteresis_rate(l, dl, h, a1, a2, a3, width, ratio, rate):
    """``dh/dt`` of the hysteretic force [N/s] (Bouc-Wen-like, see module docstring)."""
    return hysteresis_rate_at(sat_force(l, a1, a2, a3), dl, h, width, ratio, rate)


@jit
def backbone_energy(l, a1, a2, a3):
    """Energy stored in the backbone, ``int_0^l f_b`` [J] (for l > 0 with a3 = -a1)."""
    return sat_force_energy(l, a1, a2, a3)[1]


# the formulas as plain Python, for arrays (a compiled call would compile them for arrays)
_law = getattr(sat_law, "py_func", sat_law)
_inverse_ratio = getattr(sat_inverse_ratio, "py_func", sat_inverse_ratio)
_hmax = getattr(hysteresis_hmax, "py_func", hysteresis_hmax)


class ExponentialSpring:
    """The exponential SAT approximation of M springs (vectorised over tendons).

    Parameters
    ----------
    params : SpringParams
        Constants a1 [N], a2 [1/m], a3 [N], shape (M,) each.

    Examples
    --------
    >>> from tendonarm import SpringParams
    >>> s = ExponentialSpring(SpringParams(a1=(5.0,), a2=(187.0,)))
    >>> float(s.force([0.0])[0])
    0.0
    """

    def __init__(self, params: SpringParams):
        self.params = params
        self.a1 = as_array(params.a1)
        self.a2 = as_array(params.a2)
        self.a3 = as_array(params.a3)

    @property
    def c(self) -> np.ndarray:
        """Stiffness slope ``c = a2`` (4.8), shape (M,) [1/m]."""
        return self.a2.copy()

    @property
    def d(self) -> np.ndarray:
        """Stiffness offset ``d = -a2 a3`` (4.8), shape (M,) [N/m]."""
        return -self.a2 * self.a3

    def _broadcast(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        return np.broadcast_to(x, np.broadcast_shapes(x.shape, self.a1.shape))

    def _law(self, l):
        """``(taut, f, z, E)`` of :func:`sat_law` at ``l`` (slack entries at l = 0)."""
        l = self._broadcast(l)
        taut = l > 0.0
        lt = np.where(taut, l, 0.0)
        return (taut, *_law(np.exp(self.a2 * lt), lt, self.a1, self.a2, self.a3))

    def force(self, l) -> np.ndarray:
        """Tension ``f_a(l)`` [N]; ``l`` shape (..., M) [m]."""
        taut, f, _, _ = self._law(l)
        return np.where(taut, np.maximum(f, 0.0), 0.0)

    def stiffness(self, l) -> np.ndarray:
        """``z(l) = df_a/dl`` [N/m]; zero when slack."""
        taut, _, z, _ = self._law(l)
        return np.where(taut, z, 0.0)

    def stiffness_from_force(self, f) -> np.ndarray:
        """``z = c f + d`` (4.8) [N/m] for a taut spring of tension ``f`` [N]."""
        return self.c * np.asarray(f, dtype=np.float64) + self.d

    def inverse(self, f) -> np.ndarray:
        """Elongation giving tension ``f`` [N] -> [m]; 0 for f <= f_a(0)."""
        f = self._broadcast(f)
        x = _inverse_ratio(f, self.a1, self.a3)
        return np.where(x > 1.0, np.log(np.maximum(x, 1.0)) / self.a2, 0.0)

    def energy(self, l) -> np.ndarray:
        """Stored energy ``int_0^l f_a`` [J]."""
        taut, _, _, e = self._law(l)
        return np.where(taut, e, 0.0)


class HystereticSpring:
    """The plant's spring: exponential backbone plus Bouc-Wen-like hysteresis.

    Parameters
    ----------
    backbone : SpringParams
        The plant's own exponential constants (``mp.SAT`` rows 1-2).
    hysteresis : HysteresisParams
        Width [N], ratio [-] and rate [1/m].
    """

    def __init__(self, backbone: SpringParams, hysteresis: HysteresisParams):
        self.backbone = ExponentialSpring(backbone)
        self.hysteresis = hysteresis
        width = as_array(hysteresis.width)
        self.width = width if hysteresis.enabled else np.zeros_like(width)

    def h_max(self, l) -> np.ndarray:
        """Saturation of the hysteretic force at elongation ``l`` [N]."""
        fb = self.backbone.force(l)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            out = _hmax(np.exp(-2.0 * self.hysteresis.ratio * fb / self.width), self.width)
        return np.where(self.width > 0, out, 0.0)

    def force(self, l, h) -> np.ndarray:
        """``f_r = max(0, f_b(l) + h)`` while taut, else 0 [N]."""
        l = np.asarray(l, dtype=np.float64)
        return np.where(l > 0.0, np.maximum(self.backbone.force(l) + h, 0.0), 0.0)

    def rate(self, l, dl, h) -> np.ndarray:
        """``dh/dt`` [N/s] for elongation ``l`` [m], its rate ``dl`` [m/s] and state ``h`` [N]."""
        hmax = self.h_max(l)
        target = np.where(np.asarray(dl) > 0.0, hmax, -hmax)
        return self.hysteresis.rate * np.abs(dl) * (target - h)


def hysteresis_loop(spring: HystereticSpring, l_max, n: int = 2000, cycles: int = 2):
    """Drive the spring quasi-statically from slack to ``l_max`` and back, ``cycles`` times.

    The hysteresis law is rate-independent, so a fine elongation grid
    integrates it exactly enough (exponential update per step).

    Parameters
    ----------
    spring : HystereticSpring
    l_max : float or array, shape (M,)
        Largest elongation [m].
    n : int
        Points per half cycle.

    Returns
    -------
    l, f : ndarray, shape (2 n cycles, M)
        Elongation [m] and plant tension [N] along the path.
    """
    l_max = np.broadcast_to(np.asarray(l_max, dtype=np.float64), spring.width.shape)
    up = np.linspace(0.0, 1.0, n)[:, None] * l_max
    path = np.concatenate([np.concatenate([up, up[::-1]]) for _ in range(cycles)])
    h = np.zeros_like(l_max)
    f = np.empty_like(path)
    rate = spring.hysteresis.rate
    for k in range(path.shape[0]):
        if k > 0:
            dl = path[k] - path[k - 1]
            hmax = spring.h_max(path[k])
            target = np.where(dl > 0.0, hmax, -hmax)
            # exact solution of dh/d|l| = rate (target - h) over |dl|
            h = target + (h - target) * np.exp(-rate * np.abs(dl))
        f[k] = spring.force(path[k], h)
    return path, f
