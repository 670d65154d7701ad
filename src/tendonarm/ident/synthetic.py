"""Synthetic contact logs with a known environment, for testing identification.

:func:`synthetic_contact_log` produces what a joint encoder and a force sensor
would record while a joint presses a Kelvin-Voigt environment (design.md
section 2, "Environment") and moves inside the contact:

    tau(t) = Ke(t) (q(t) - q_c) + De(t) dq(t)

The motion ``q(t)`` is an analytic sum of sinusoids, so ``dq`` is exact and the
torque is computed from the TRUE continuous motion at the sample instants; only
then are the sensor effects added: white Gaussian noise on the torque at a given
signal-to-noise ratio, and quantization of the angle by the encoder step.

The default excitation band is centred on the environment's corner frequency
``Ke / De`` [rad/s], where the spring and the damper contribute equally to the
torque (both parameters are then equally well determined), clipped to what the
log can resolve: at least one period per log and at most a quarter of the
sampling rate.  For ``Ke = 1000, De = 0.1`` the corner (1.6 kHz) lies beyond the
Nyquist frequency, so the band is pushed to its upper limit; for
``Ke = 1, De = 20`` (0.008 Hz) to its lower limit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError

__all__ = [
    "default_band",
    "synthetic_contact_log",
    "synthetic_hunt_crossley_log",
    "synthetic_press_log",
]


def default_band(Ke: float, De: float, duration: float, T: float) -> tuple[float, float]:
    """Excitation band around the corner frequency ``Ke/De`` (see the module docstring).

    Parameters
    ----------
    Ke : float
        Stiffness [Nm/rad], > 0.
    De : float
        Damping [Nm s/rad], >= 0 (0: a pure spring, the band's upper limit is used).
    duration : float
        Length of the log [s].
    T : float
        Sample time [s].

    Returns
    -------
    (f_lo, f_hi) : tuple of float
        Band [Hz]: ``[f_c/2, 2 f_c]`` with ``f_c = Ke/(2 pi De)``, clipped to
        ``[1/duration, 0.25/T]`` while keeping a factor 2 between its edges.
    """
    f_min = 1.0 / duration
    f_max = 0.25 / T
    f_c = Ke / (2.0 * math.pi * De) if De > 0 else math.inf
    lo, hi = f_c / 2.0, 2.0 * f_c
    if hi > f_max:
        hi = f_max
        lo = min(max(lo, f_min), hi / 2.0)
    if lo < f_min:
        lo = f_min
        hi = min(max(hi, 2.0 * f_min), f_max)
    return float(lo), float(hi)


def _sines(kind: str, band: tuple[float, float], duration: float, rng: np.random.Generator):
    """Frequencies [Hz], amplitudes [-] and phases [rad] of the motion's sinusoids."""
    lo, hi = band
    if kind == "multisine":
        # A periodic multisine (Pintelon & Schoukens): lines on the log's own frequency
        # grid k/duration, at most 40 of them spread logarithmically over the band.
        k_lo = max(1, math.ceil(lo * duration - 1e-9))
        k_hi = max(k_lo, math.floor(hi * duration + 1e-9))
        k = np.unique(np.round(np.geomspace(k_lo, k_hi, min(40, k_hi - k_lo + 1))))
        f = k / duration
        amp = np.ones(f.size)
    elif kind == "random":
        # Band-limited Gaussian-like noise: many sinusoids at random frequencies with
        # Rayleigh-distributed amplitudes.
        f = rng.uniform(lo, hi, 200)
        amp = rng.rayleigh(1.0, f.size)
    else:
        raise TendonarmError(f"excitation must be 'multisine' or 'random', got {kind!r}")
    phase = rng.uniform(0.0, 2.0 * math.pi, f.size)
    return f, amp, phase


def _envelope(t: np.ndarray, quiet: Sequence[tuple[float, float]], ramp: float):
    """Smooth 0..1 envelope that fades the motion out during ``quiet`` intervals.

    Returns the envelope and its time derivative [1/s] (raised-cosine ramps of
    ``ramp`` seconds on both sides of every interval).
    """
    w = np.ones_like(t)
    dw = np.zeros_like(t)
    for start, stop in quiet:
        if not stop > start:
            raise TendonarmError(f"quiet interval ({start}, {stop}) must have stop > start")
        down = (t > start - ramp) & (t < start)
        x = (t[down] - (start - ramp)) / ramp
        w[down] *= 0.5 * (1.0 + np.cos(math.pi * x))
        dw[down] = -0.5 * math.pi / ramp * np.sin(math.pi * x)
        w[(t >= start) & (t <= stop)] = 0.0
        up = (t > stop) & (t < stop + ramp)
        x = (t[up] - stop) / ramp
        w[up] *= 0.5 * (1.0 - np.cos(math.pi * x))
        dw[up] = 0.5 * math.pi / ramp * np.sin(math.pi * x)
    return w, dw


def synthetic_contact_log(
    Ke: float,
    De: float,
    q_c: float = 0.0,
    duration: float = 15.0,
    T: float = 1e-3,
    snr_db: float | None = 30.0,
    encoder_step: float = 2.0 * math.pi / 40000.0,
    excitation: str = "multisine",
    *,
    band: tuple[float, float] | None = None,
    amplitude: float = 0.02,
    depth: float | None = None,
    changes: Sequence[tuple[float, float, float]] = (),
    quiet: Sequence[tuple[float, float]] = (),
    rng: Any = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A log (t, q, tau) of a joint moving while it presses a Kelvin-Voigt environment.

    Parameters
    ----------
    Ke : float
        True stiffness [Nm/rad], > 0.
    De : float
        True damping [Nm s/rad], >= 0.
    q_c : float
        Contact angle [rad]: the environment pushes back while ``q > q_c``.
    duration : float
        Length of the log [s].
    T : float
        Sample time [s] (1 ms: the thesis's 1 kHz).
    snr_db : float or None
        Signal-to-noise ratio of the torque [dB]: ``10 log10(var(tau) / var(noise))``
        with ``var(tau)`` the variance of the noise-free torque (its static preload
        is not counted as signal). None: no noise.
    encoder_step : float
        Quantization step of the angle [rad] (2 pi / 40000: the thesis's joint
        encoder); 0 for an ideal encoder. The angle is rounded to the nearest step.
    excitation : {"multisine", "random"}
        ``"multisine"``: periodic multisine with equal-amplitude lines on the grid
        ``k / duration`` [Hz] inside the band, random phases; ``"random"``:
        band-limited random motion, 200 sinusoids at random frequencies with
        Rayleigh amplitudes.
    band : (f_lo, f_hi), optional
        Band of the motion [Hz]; default :func:`default_band` (around ``Ke/De``).
    amplitude : float
        RMS of the motion around its mean [rad].
    depth : float, optional
        Mean penetration ``mean(q) - q_c`` [rad]. Default: 10 % more than the
        largest excursion below the mean, so that the contact never opens.
    changes : sequence of (time, Ke, De)
        Step changes of the environment at the given times [s] (tracking tests).
    quiet : sequence of (start, stop)
        Intervals [s] in which the motion fades out (0.2 s raised-cosine ramps)
        and the joint rests pressed at its mean depth: no excitation (wind-up tests).
    rng : int or numpy.random.Generator, optional
        Seed of the phases, the random lines and the noise.

    Returns
    -------
    t : ndarray, shape (N,)
        Time [s], ``N = round(duration / T)``, uniform from 0.
    q : ndarray, shape (N,)
        Measured (quantized) joint angle [rad].
    tau : ndarray, shape (N,)
        Measured external torque [Nm] with noise.

    Examples
    --------
    >>> t, q, tau = synthetic_contact_log(30.0, 3.8, rng=1)
    >>> t.shape == q.shape == tau.shape == (15000,)
    True
    """
    if not (math.isfinite(Ke) and Ke > 0):
        raise TendonarmError(f"Ke must be a positive number of Nm/rad, got {Ke}")
    if not (math.isfinite(De) and De >= 0):
        raise TendonarmError(f"De must be a non-negative number of Nm s/rad, got {De}")
    if not (T > 0 and duration > 10 * T):
        raise TendonarmError(f"need T > 0 and duration > 10 T, got T={T}, duration={duration}")
    if not amplitude > 0:
        raise TendonarmError(f"amplitude must be > 0 rad, got {amplitude}")
    if encoder_step < 0:
        raise TendonarmError(f"encoder_step must be >= 0 rad, got {encoder_step}")
    gen = np.random.default_rng(rng)
    n = round(duration / T)
    t = np.arange(n) * T
    lo, hi = band if band is not None else default_band(Ke, De, duration, T)
    if not 0 < lo <= hi < 0.5 / T:
        raise TendonarmError(f"band ({lo}, {hi}) Hz must satisfy 0 < f_lo <= f_hi < 1/(2T)")
    f, amp, phase = _sines(excitation, (lo, hi), duration, gen)
    w = 2.0 * math.pi * f
    m = np.zeros(n)
    dm = np.zeros(n)
    for wi, ai, pi in zip(w, amp, phase, strict=True):  # exact analytic derivative
        arg = wi * t + pi
        m += ai * np.sin(arg)
        dm += ai * wi * np.cos(arg)
    if quiet:
        env, denv = _envelope(t, quiet, ramp=0.2)
        dm = dm * env + m * denv
        m = m * env
    scale = amplitude / float(np.sqrt(np.mean(m**2)))
    m *= scale
    dm *= scale
    if depth is None:
        depth = 1.1 * float(max(0.0, -m.min())) + 0.05 * amplitude
    q_true = q_c + depth + m
    Ke_t = np.full(n, float(Ke))
    De_t = np.full(n, float(De))
    for t_change, Ke_new, De_new in sorted(changes):
        Ke_t[t >= t_change] = Ke_new
        De_t[t >= t_change] = De_new
    # Kelvin-Voigt contact from the true continuous motion, only while in contact.
    tau_true = np.where(q_true > q_c, Ke_t * (q_true - q_c) + De_t * dm, 0.0)
    tau = tau_true.copy()
    if snr_db is not None and math.isfinite(snr_db):
        sigma = float(np.std(tau_true)) / 10.0 ** (snr_db / 20.0)
        tau += gen.normal(0.0, sigma, n)
    q = q_true if encoder_step == 0 else encoder_step * np.round(q_true / encoder_step)
    return t, q, tau


def synthetic_hunt_crossley_log(
    k: float,
    n: float,
    lam: float,
    q_c: float = 0.0,
    *,
    contact: str = "intermittent",
    torque_offset: float = 0.0,
    duration: float = 20.0,
    T: float = 1e-3,
    noise_std: float = 0.0,
    encoder_step: float = 2.0 * math.pi / 40000.0,
    amplitude: float = 0.02,
    band: tuple[float, float] = (0.3, 2.0),
    changes: Sequence[tuple[float, float, float, float]] = (),
    rng: Any = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A log (t, q, tau) of a joint touching a Hunt-Crossley environment.

    ``tau = torque_offset + k delta^n + lam delta^n dq`` while ``delta = q - q_c > 0``
    (clipped at zero: the environment only pushes), ``tau = torque_offset``
    outside contact; then white noise of ``noise_std`` on the torque and encoder
    quantization of the angle.

    Parameters
    ----------
    k : float
        Stiffness [Nm/rad^n], > 0.
    n : float
        Exponent [-], > 0.
    lam : float
        Damping [Nm s/rad^(n+1)], >= 0.
    q_c : float
        Contact angle [rad].
    contact : {"intermittent", "held"}
        "intermittent": the motion leaves the contact about half of the time (a
        joint tapping the environment); "held": it stays inside, the penetration
        varying between 0.2 and 1.8 times ``amplitude``.
    torque_offset : float
        Force sensor reading without contact [Nm].
    duration : float
        Length [s].
    T : float
        Sample time [s].
    noise_std : float
        Standard deviation of the torque noise [Nm].
    encoder_step : float
        Angle quantization [rad] (0: none).
    amplitude : float
        Largest penetration of the motion is about twice this [rad].
    band : (f_lo, f_hi)
        Band of the motion's six sinusoids [Hz].
    changes : sequence of (time, k, n, lam)
        Step changes of the environment [s] (change detection tests).
    rng : int or numpy.random.Generator, optional

    Returns
    -------
    t, q, tau : ndarray, shape (N,)
        Time [s], measured angle [rad], measured torque [Nm].
    """
    if not (k > 0 and n > 0 and lam >= 0):
        raise TendonarmError(f"need k > 0, n > 0, lam >= 0, got {k}, {n}, {lam}")
    if contact not in ("intermittent", "held"):
        raise TendonarmError(f"contact must be 'intermittent' or 'held', got {contact!r}")
    gen = np.random.default_rng(rng)
    N = round(duration / T)
    t = np.arange(N) * T
    f = np.geomspace(band[0], band[1], 6)
    phase = gen.uniform(0.0, 2.0 * math.pi, f.size)
    m = np.zeros(N)
    dm = np.zeros(N)
    for fi, pi in zip(f, phase, strict=True):
        w = 2.0 * math.pi * fi
        m += np.sin(w * t + pi)
        dm += w * np.cos(w * t + pi)
    s = 1.0 / float(np.max(np.abs(m)))
    m *= s
    dm *= s
    if contact == "held":
        q_true = q_c + amplitude * (1.0 + 0.8 * m)
        dq = amplitude * 0.8 * dm
    else:
        q_true = q_c + amplitude * (0.15 + 1.2 * m)
        dq = amplitude * 1.2 * dm
    kk = np.full(N, float(k))
    nn = np.full(N, float(n))
    ll = np.full(N, float(lam))
    for t_change, k_new, n_new, l_new in sorted(changes):
        after = t >= t_change
        kk[after], nn[after], ll[after] = k_new, n_new, l_new
    d = np.maximum(q_true - q_c, 0.0)
    force = np.maximum(d**nn * (kk + ll * dq), 0.0)
    tau = torque_offset + force + (gen.normal(0.0, noise_std, N) if noise_std > 0 else 0.0)
    q = q_true if encoder_step == 0 else encoder_step * np.round(q_true / encoder_step)
    return t, q, tau


def synthetic_press_log(
    law: Any,
    q_c: float = 0.2,
    *,
    noise_std: float = 0.0049,
    encoder_step: float = 2.0 * math.pi / 40000.0,
    duration: float = 5.0,
    T: float = 1e-3,
    rng: Any = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A log of arm1x2's default run, written out: a joint that enters a contact at speed
    and creeps into it under a steady force.

    The joint approaches at 0.43 rad/s, enters at ``q_c`` after 1.20-1.25 s (uniform,
    from ``rng``) and then penetrates by ``a1 (1 - exp(-s / 10 ms)) + 0.047 rad
    (1 - exp(-s / 1.2 s))`` (``a1`` such that the rate is continuous at entry), as the
    simulated arm1x2 does under its force controller (0.047 rad after 5 s). The torque
    is ``law(delta, ddelta)`` in contact, zero outside, plus white noise of
    ``noise_std``; the angle is quantized by ``encoder_step``.

    Parameters
    ----------
    law : callable
        ``law(delta, ddelta) -> tau`` on arrays of shape (M,) [rad, rad/s -> Nm].
    q_c : float
        Contact angle [rad].
    noise_std : float
        Torque noise [Nm] (arm1x2's force sensor through its lever: 0.0049 Nm).
    encoder_step : float
        Angle quantum [rad] (0: not quantized).
    duration : float
        Length [s].
    T : float
        Sample time [s].
    rng : int or numpy.random.Generator, optional

    Returns
    -------
    t, q, tau, dq : ndarray, shape (N,)
        Time [s], the read angle [rad], the torque [Nm], and the true rate [rad/s].
    """
    gen = np.random.default_rng(rng)
    t = np.arange(round(duration / T)) * T
    s = t - (1.2 + 0.05 * gen.uniform())
    a2, tau2, tau1 = 0.047, 1.2, 0.01
    a1 = (0.43 - a2 / tau2) * tau1
    sp = np.maximum(s, 0.0)
    entered = a1 * (1.0 - np.exp(-sp / tau1)) + a2 * (1.0 - np.exp(-sp / tau2))
    d = np.where(s < 0, 0.43 * s, entered)
    dd = np.where(s < 0, 0.43, a1 / tau1 * np.exp(-sp / tau1) + a2 / tau2 * np.exp(-sp / tau2))
    inside = d > 0
    tau = np.zeros(t.size)
    tau[inside] = law(d[inside], dd[inside])
    tau += noise_std * gen.standard_normal(t.size)
    q = q_c + d
    if encoder_step > 0:
        q = np.round(q / encoder_step) * encoder_step
    return t, q, tau, dd
