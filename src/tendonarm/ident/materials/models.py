"""Hysteretic contact laws: a standard linear solid, Hunt-Crossley with its own unloading, and
a Zener solid with a Hunt-Crossley spring read through the sensor's inertia.

Both act on the penetration ``delta = q - q_c_i`` of a contact segment ``i``
(``q_c_i`` its surface angle, as in :mod:`tendonarm.ident.contact_models`) and
push only: the force is clipped at zero (the lever leaves a foam that recovers
more slowly than it retracts).

**Standard linear solid** (Zener 1948; the "SLS" of Fung, *Biomechanics*, 1993,
section 2.11): a spring ``k`` in parallel with a Maxwell arm, a spring ``k_m`` in
series with a dashpot, relaxing with the time constant ``tau_r``::

    F = k delta + k_m x,      dx/dt = d(delta)/dt - x / tau_r,   x = 0 at touch-down

``x`` is the Maxwell spring's extension. Under a held penetration the force
relaxes from ``(k + k_m) delta`` to ``k delta``; on unloading the Maxwell arm
pulls, so the force falls on a lower branch than it rose. For ``tau_r`` much
shorter than the motion it is Kelvin-Voigt with ``De = k_m tau_r``; for
``tau_r`` much longer, one spring ``k + k_m``. ``x`` is propagated exactly for a
penetration linear over each sample, from its increments (no smoothed rate),
by :func:`scipy.signal.lfilter`.

**Hunt-Crossley with an unloading law** (loading: Hunt & Crossley 1975;
unloading with a permanent set: Lankarani & Nikravesh 1994, *Nonlinear
Dynamics* 5, 193-207, their eq. for elastoplastic restitution)::

    loading (delta at its running maximum delta_max):  F_e = k delta^n
    below it (unloading, reloading):
        F_e = k delta_max^n ((delta - delta_r) / (delta_max - delta_r))^m
    delta_r = rho delta_max,     F = F_e + lambda delta^n d(delta)/dt

``rho`` is the share of the deepest penetration that stays when the force has
gone (the foam's permanent set within a touch), ``m`` the unloading exponent,
``lambda`` Hunt-Crossley's damping. The running maximum restarts at each touch.
Reloading below ``delta_max`` retraces the unloading branch (the memory rule of
the elastoplastic models).

**Zener with a Hunt-Crossley spring, read through the sensor's inertia**
(``zhc``): the standard linear solid with its equilibrium spring made the
power law of Hunt & Crossley 1975 (a one-term Prony series over a non-linear
elastic element, the "non-linear Zener" of foam models: Mills, *Polymer Foams
Handbook*, 2007, ch. 12), plus what a strain gauge reads of the mass beyond it::

    F_c = k delta^n + k_m x,      dx/dt = d(delta)/dt - x / tau_r   (as sls)
    F   = max(F_c, 0) + J_s d^2q/dt^2

``J_s`` [Nm s^2/rad] is the inertia of the part of the lever beyond the gauge
(a measurement term, not the material's): that mass is accelerated by the gauge,
so the reading is the contact torque plus ``J_s`` times the acceleration, in
contact or not. On the TU/e lever's free-motion run the force channel follows the
acceleration with 2.6e-4 Nm s^2/rad (the lever's whole inertia is 1.58e-3); on the
foam runs it is what the Hunt-Crossley laws miss most (scripts/materials_foam.py).
The acceleration is the derivative of the rate within each segment.

:data:`MATERIAL_MODELS` holds each law with its parameter names, units, physical
bounds and starting points; :func:`stiffness_at` gives the combination that the
data determine best, the secant stiffness of the loading branch at a stated
penetration.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "LAWS",
    "MATERIAL_MODELS",
    "MaterialModel",
    "law_torque",
    "material_force",
    "segment_acceleration",
    "segment_slices",
    "stiffness_at",
]


@dataclass(frozen=True)
class MaterialModel:
    """A hysteretic contact law and what its fit needs.

    Parameters
    ----------
    name : str
        Key of :data:`MATERIAL_MODELS` ("sls", "hcu", "zhc").
    title : str
        Human-readable name.
    names : tuple of str
        Parameter names, in the order of the parameter vector.
    units : tuple of str
        Their units.
    lower, upper : tuple of float
        Physical bounds.
    starts : tuple of tuple of float
        Starting points of the bounded fit (the best is kept).
    force : callable
        ``force(theta, delta, rate, segments, T) -> F`` [Nm], unclipped.
    reference : str
        Where the law comes from.
    inertia : bool
        The last parameter is the sensor's inertia ``J_s``, its term added after the
        contact force is clipped at zero (:func:`law_torque`).
    clip : bool
        The contact force is clipped at zero (the law pushes only); False: it may pull
        while in contact (a simulated Kelvin-Voigt contact, design.md section 2).
    """

    name: str
    title: str
    names: tuple
    units: tuple
    lower: tuple
    upper: tuple
    starts: tuple
    force: Callable = None
    reference: str = ""
    inertia: bool = False
    clip: bool = True

    @property
    def n_params(self) -> int:
        """Number of material parameters."""
        return len(self.names)


def segment_slices(sid: np.ndarray) -> list[slice]:
    """Contiguous runs of equal segment number, as slices."""
    cut = np.flatnonzero(np.diff(sid)) + 1
    edges = np.concatenate(([0], cut, [sid.size]))
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def _maxwell(delta: np.ndarray, segments: list[slice], tau_r: float, T: float) -> np.ndarray:
    """Extension of the Maxwell spring [rad] for a penetration [rad], per segment.

    Driven by the penetration's own increments (exact for a penetration linear
    over each sample), not by a smoothed rate: a low-pass on the rate would
    shrink the Maxwell force of a fast press. A segment that begins inside the
    material (its first penetration ``d0 > 0``, reached at the rate ``v0`` of its
    first step) starts at ``x0 = v0 tau_r (1 - exp(-d0 / (v0 tau_r)))``, the
    extension after a press at constant rate from the surface.
    """
    from scipy.signal import lfilter

    a = math.exp(-T / tau_r)
    b = tau_r * (1.0 - a) / T
    x = np.zeros_like(delta)
    for s in segments:
        d = delta[s]
        if d.size < 2:
            continue
        inc = np.diff(np.maximum(d, 0.0))
        v0, d0 = inc[0] / T, max(d[0], 0.0)
        x0 = v0 * tau_r * (1.0 - math.exp(-d0 / (v0 * tau_r))) if v0 > 0 and d0 > 0 else 0.0
        # x[j] holds the extension at sample j: the increment into sample j moved it there
        x[s] = np.concatenate(([x0], lfilter([b], [1.0, -a], inc, zi=[a * x0])[0]))
    return x


def _sls_force(theta, delta, rate, segments, T):
    k, k_m, tau_r = theta
    x = _maxwell(delta, segments, tau_r, T)
    return np.where(delta > 0.0, k * delta + k_m * x, 0.0)


def _hcu_force(theta, delta, rate, segments, T):
    k, n, lam, rho, m = theta
    d = np.maximum(delta, 0.0)
    dmax = np.empty_like(d)
    for s in segments:
        dmax[s] = np.maximum.accumulate(d[s])
    dn = d**n
    load = k * dn
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.clip((d - rho * dmax) / ((1.0 - rho) * dmax), 0.0, 1.0)
    below = k * dmax**n * share**m
    elastic = np.where(d >= dmax, load, np.where(dmax > 0, below, 0.0))
    return np.where(delta > 0.0, elastic + lam * dn * rate, 0.0)


#: The hysteretic contact laws, by name.
MATERIAL_MODELS: dict[str, MaterialModel] = {
    "sls": MaterialModel(
        "sls", "standard linear solid (Zener)", ("k", "k_m", "tau_r"),
        ("Nm/rad", "Nm/rad", "s"), (0.0, 0.0, 1e-3), (math.inf, math.inf, 10.0),
        ((1.0, 5.0, 0.05), (3.0, 3.0, 0.3), (0.5, 5.0, 2.0)), _sls_force,
        "Zener 1948; Fung 1993, section 2.11",
    ),
    "hcu": MaterialModel(
        "hcu", "Hunt-Crossley loading, Lankarani-Nikravesh unloading",
        ("k", "n", "lambda", "rho", "m"),
        ("Nm/rad^n", "", "Nm s/rad^(n+1)", "", ""),
        (0.0, 0.5, 0.0, 0.0, 0.5), (math.inf, 3.0, math.inf, 0.95, 10.0),
        ((10.0, 1.5, 0.5, 0.3, 2.0), (5.0, 1.0, 0.1, 0.5, 1.0), (50.0, 2.2, 1.0, 0.5, 1.0)),
        _hcu_force, "Hunt & Crossley 1975; Lankarani & Nikravesh 1994",
    ),
}  # fmt: skip


def _zhc_force(theta, delta, rate, segments, T):
    k, n, k_m, tau_r = theta[:4]
    x = _maxwell(delta, segments, tau_r, T)
    return np.where(delta > 0.0, k * np.maximum(delta, 0.0) ** n + k_m * x, 0.0)


MATERIAL_MODELS["zhc"] = MaterialModel(
    "zhc", "Zener with a Hunt-Crossley spring, and the sensor's inertia",
    ("k", "n", "k_m", "tau_r", "J_s"), ("Nm/rad^n", "", "Nm/rad", "s", "Nm s^2/rad"),
    (0.0, 0.5, 0.0, 1e-3, 0.0), (math.inf, 3.0, math.inf, 10.0, math.inf),
    ((10.0, 1.5, 3.0, 0.05, 3e-4), (5.0, 1.0, 3.0, 0.3, 3e-4), (50.0, 2.0, 5.0, 2.0, 3e-4)),
    _zhc_force, "Zener 1948; Hunt & Crossley 1975; Mills 2007, ch. 12", inertia=True,
)  # fmt: skip


def segment_acceleration(rate: np.ndarray, segments: list[slice], T: float) -> np.ndarray:
    """Derivative of the rate within each segment [rad/s^2], shape of ``rate``.

    Parameters
    ----------
    rate : ndarray, shape (M,)
        Rate [rad/s].
    segments : list of slice
        The segments' sample ranges (:func:`segment_slices`).
    T : float
        Sample time [s].

    Returns
    -------
    ndarray, shape (M,)
        0 in a segment of fewer than 3 samples.
    """
    acc = np.zeros_like(rate)
    for s in segments:
        if s.stop - s.start > 2:
            acc[s] = np.gradient(rate[s], T)
    return acc


def law_torque(spec: MaterialModel, theta: Any, delta: np.ndarray, rate: np.ndarray,
               segments: list[slice], T: float) -> np.ndarray:  # fmt: skip
    """What the sensor reads of a law: the contact force clipped at zero (unless the law pulls,
    ``spec.clip`` False), and the inertia term.

    Parameters
    ----------
    spec : MaterialModel
    theta : sequence of float, shape (P,)
        The law's parameters.
    delta, rate : ndarray, shape (M,)
        Penetration [rad] and its rate [rad/s].
    segments : list of slice
    T : float
        Sample time [s].

    Returns
    -------
    ndarray, shape (M,)
        Torque [Nm] (below zero only through the inertia term).
    """
    theta = tuple(theta)
    F = spec.force(theta, delta, rate, segments, T)
    if spec.clip:
        F = np.maximum(F, 0.0)
    if spec.inertia:
        F = F + theta[-1] * segment_acceleration(rate, segments, T)
    return F


def _kv_force(theta, delta, rate, segments, T):
    Ke, De = theta
    return np.where(delta > 0.0, Ke * delta + De * rate, 0.0)


#: Every law :func:`~tendonarm.ident.materials.fit.fit_material` fits: the hysteretic ones
#: and Kelvin-Voigt pushing only (``Ke delta + De d(delta)/dt``, clipped at zero), so that
#: several runs of a spring are fitted together as a foam's are.
LAWS: dict[str, MaterialModel] = {
    **MATERIAL_MODELS,
    "kv": MaterialModel(
        "kv", "Kelvin-Voigt (pushing only)", ("Ke", "De"), ("Nm/rad", "Nm s/rad"),
        (0.0, 0.0), (math.inf, math.inf), ((1.0, 0.1), (10.0, 0.5)), _kv_force,
        "design.md section 2",
    ),
}  # fmt: skip


def material_force(
    model: str, params: dict, q: Any, rate: Any, q_c: Any, sid: Any = None, T: float = 5e-4
) -> np.ndarray:
    """The contact torque of a hysteretic law for a motion (module docstring) [Nm].

    Parameters
    ----------
    model : {"sls", "hcu", "zhc", "kv"}
    params : dict
        The law's parameters by name (:data:`LAWS`).
    q, rate : array_like, shape (M,)
        Angle [rad] and its rate [rad/s], in time order.
    q_c : float or array_like, shape (S,)
        Surface angle [rad], one, or one per segment.
    sid : array_like of int, shape (M,), optional
        Segment number of each sample (default: one segment).
    T : float
        Sample time [s].

    Returns
    -------
    ndarray, shape (M,)
        Torque [Nm], >= 0 (but for a law's inertia term).
    """
    spec = LAWS[model]
    q = np.asarray(q, float)
    rate = np.asarray(rate, float)
    sid = np.zeros(q.size, np.int64) if sid is None else np.asarray(sid, np.int64)
    qc = np.atleast_1d(np.asarray(q_c, float))
    delta = q - (qc[sid] if qc.size > 1 else qc[0])
    theta = tuple(float(params[n]) for n in spec.names)
    return law_torque(spec, theta, delta, rate, segment_slices(sid), T)


def stiffness_at(model: str, params: dict, delta: float) -> float:
    """Secant stiffness ``F/delta`` of the loading branch at a penetration [Nm/rad].

    For the standard linear solid, its relaxed (equilibrium) stiffness ``k``;
    for Hunt-Crossley with unloading and for ``zhc`` (its relaxed spring),
    ``k delta^(n-1)`` (k and n trade off, this combination does not).

    Parameters
    ----------
    model : {"sls", "hcu", "zhc", "kv", "hc"}
    params : dict
    delta : float
        Penetration [rad], > 0.

    Returns
    -------
    float
    """
    if model in ("sls",):
        return float(params["k"])
    if model == "kv":
        return float(params["Ke"])
    return float(params["k"] * delta ** (params["n"] - 1.0))
