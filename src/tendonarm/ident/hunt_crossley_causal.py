"""Causal on-line Hunt-Crossley identification: each contact found, and its angle, from the past.

:func:`~tendonarm.ident.hunt_crossley_online.hunt_crossley_online` is given the
contact samples, their contact angles and the sensor offset. An estimator that
runs beside a robot knows none of them in advance: :func:`hunt_crossley_causal`
takes the raw log ``(t, q, tau)`` and, sample by sample, using only the samples
seen so far,

1. **learns the force sensor's no-contact offset and noise** from the free
   motion: during the first ``learn`` seconds it takes the mean of the torque
   (the offset) and half the mean square of its first differences (the noise
   variance: a contact force changes little from one sample to the next, white
   noise by ``sqrt(2) sigma``); afterwards it follows both with a time
   constant of ``5 learn`` while outside contact (the offset from the samples
   within three noise standard deviations of it). A torque below the offset
   by more than the on-threshold cannot come from an environment that only
   pushes: the offset was learned inside a contact, and the learning restarts
   from there. Priors ``torque_offset`` and ``noise_std`` replace the learning.
   The first differences assume white noise: behind a filter in the force
   path (the TU/e lever's 40 Hz) they underestimate the noise tenfold, and a
   ``threshold`` must be given;
2. **detects each contact** by the hysteresis of the segmentation
   (:mod:`tendonarm.ident.contact`) on the offset-corrected torque ``x``:
   contact begins when ``x`` rises above ``threshold_on`` (default six noise
   standard deviations) and ends when it falls below ``threshold_off = 0.15
   threshold_on``;
3. **takes the contact's angle** at the sample where ``x`` last rose above
   ``threshold_off`` before the contact began (linearly interpolated between
   the two samples around the crossing): the angle at which the environment's
   torque left the no-contact band. The torque is ``threshold_off`` there, not
   zero, so once the estimator has a model (after its first contact) the angle
   is moved back by the penetration ``(threshold_off / k)^(1/n)`` at which the
   current estimate gives that torque;
4. **updates the estimator** of
   :mod:`~tendonarm.ident.hunt_crossley_online` (single stage or two stage)
   with each contact sample whose torque exceeds ``force_floor``.

The velocity comes from a causal filter: angle and torque pass through the same
second-order state-variable filter ``w^2 / (s^2 + 2 zeta w s + w^2)`` (``zeta =
1/sqrt(2)``, cut-off ``w = 2 pi svf_hz``), which gives the angle's rate; well
inside the cut-off both come out delayed by the same ``2 zeta / w``, so the
force and the penetration it is regressed on stay aligned despite the model
being non-linear. Contact detection and the contact angle use the unfiltered
samples. Everything runs in one compiled loop (:func:`_causal_kernel`; the same
source runs as plain Python under ``NUMBA_DISABLE_JIT=1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm._jit import jit, jit_inline
from tendonarm.errors import NumericalError, TendonarmError
from tendonarm.ident.hunt_crossley_online import ONLINE_METHODS, _two_stage_step
from tendonarm.ident.recursive import forgetting_factor

__all__ = ["CausalHuntCrossley", "hunt_crossley_causal"]

_ON_SIGMAS = 6.0  # as the segmentation (ident/contact.py)
_OFF_SHARE = 0.15
_PRIOR_STD = (3.0, 1.0, 1.0, 3e-3)  # ln k, n, lambda/k [s/rad], contact angle [rad]
_TRACK_COLUMNS = ("k", "n", "lambda", "q_c", "torque_offset", "state")


@dataclass(frozen=True, eq=False)
class CausalHuntCrossley:
    """Result of :func:`hunt_crossley_causal` (module docstring).

    Attributes
    ----------
    method : str
        "single-stage" or "two-stage".
    k, n, lam : float
        Final estimates [Nm/rad^n], [-], [Nm s/rad^(n+1)].
    time : ndarray, shape (N,)
        Time of every sample of the log [s].
    track : ndarray, shape (N, 6)
        After each sample: k, n, lambda, the current contact angle q_c [rad], the
        offset estimate [Nm] and the state (0 outside contact, 1 in contact, 2 in
        contact and used by the estimator).
    contacts : ndarray, shape (M, 2)
        Time [s] at which each detected contact began, and its contact angle [rad].
    n_used : int
        Samples used by the estimator.
    given : dict
        What the estimator was given besides the log (priors, thresholds, filter).
    """

    method: str
    k: float
    n: float
    lam: float
    time: np.ndarray = field(repr=False)
    track: np.ndarray = field(repr=False)
    contacts: np.ndarray = field(repr=False)
    n_used: int = 0
    given: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the track itself: :meth:`to_csv`)."""
        last = self.track[-1]
        return {
            "method": self.method, "causal": True, "k": self.k, "n": self.n, "lambda": self.lam,
            "n_used": int(self.n_used), "n_contacts": int(self.contacts.shape[0]),
            "torque_offset": float(last[4]),
            "contact_angles": {"first": _f(self.contacts[:1, 1]),
                               "last": _f(self.contacts[-1:, 1]),
                               "min": _f(self.contacts[:, 1], np.min),
                               "max": _f(self.contacts[:, 1], np.max)},
            "given": dict(self.given),
        }  # fmt: skip

    def to_csv(self, path) -> None:
        """Write ``time, k, n, lambda, q_c, torque_offset, state`` per sample (atomically)."""
        from tendonarm.io.atomic import write_text_atomic

        rows = np.column_stack([self.time, self.track])
        head = ",".join(("time", *_TRACK_COLUMNS))
        lines = [head] + [",".join(f"{v:.9g}" for v in r) for r in rows]
        write_text_atomic(path, "\n".join(lines) + "\n")


def _f(x, reduce=None):
    if x.size == 0:
        return None
    return float(reduce(x)) if reduce is not None else float(x[0])


@jit_inline
def _ekf_step(th, P, g, e, beta):
    """One extended-RLS step in place: ``th`` (4,), ``P`` (4, 4) symmetric, ``g`` (4,).

    ``e`` is the (weighted) a-priori error of the measurement, ``g`` the gradient
    of its prediction at the current estimate (weighted alike); forgetting ``beta``.
    """
    v = P @ g  # P gamma
    r = 0.0
    for a in range(4):
        r += g[a] * v[a]
    c = 1.0 / (beta + r)
    for a in range(4):
        th[a] += c * v[a] * e
    for a in range(4):
        for b in range(a, 4):
            p = (P[a, b] - c * v[a] * v[b]) / beta
            P[a, b] = p
            P[b, a] = p


@jit
def _causal_kernel(q, tau, Ad, Bd, lag, two_stage, beta, on_fixed, off_prior, s2_prior, learn,
                   floor, prior_std, out, contacts):  # fmt: skip
    """The causal estimator over the whole log (module docstring).

    ``out`` (N, 6) gets the track, ``contacts`` (N, 2) the sample number and angle
    of each contact's start. ``on_fixed``, ``off_prior``, ``s2_prior``: NaN when
    learned; ``floor`` < 0: a share ``-floor`` of the on-threshold. ``prior_std``
    (4,): prior standard deviations of ln k, n, lambda/k [s/rad] and each
    contact angle [rad]. Returns ``(status, row, n_contacts, n_used)``: status 0
    ok, 2 non-finite estimates at ``row``.
    """
    N = q.shape[0]
    # SVF states of angle and torque (filtered value, its rate)
    zq0 = q[0]
    zq1 = 0.0
    zt0 = tau[0]
    zt1 = 0.0
    # offset and noise
    have_prior = math.isfinite(off_prior)
    o = off_prior if have_prior else tau[0]
    s2 = s2_prior if math.isfinite(s2_prior) else 0.0
    learn_s2 = not math.isfinite(s2_prior)
    count = 0.0
    a_slow = 0.2 / max(learn, 1.0)  # per sample: 5 learning times
    hold = 0.0 if have_prior and not learn_s2 else learn
    # contact state
    inside = False
    x_prev = 0.0
    q_up = math.nan
    n_contacts = 0
    n_used = 0
    # single stage, extended: theta = [ln k, n, lambda/k, q_c of the current contact]
    th = np.zeros(4)
    P = np.zeros((4, 4))
    g = np.zeros(4)
    started = False
    # two stage (k, lambda; n), on the single stage's contact angle
    a0 = 0.0
    a1 = 0.0
    p00 = 0.0
    p01 = 0.0
    p11 = 0.0
    n2 = 1.5
    pn = 0.0
    k_est = math.nan
    n_est = math.nan
    l_est = math.nan
    q_c = math.nan
    for i in range(N):
        # causal filters (zero-order-hold discretization of the SVF)
        u = q[i]
        y0 = Ad[0, 0] * zq0 + Ad[0, 1] * zq1 + Bd[0] * u
        zq1 = Ad[1, 0] * zq0 + Ad[1, 1] * zq1 + Bd[1] * u
        zq0 = y0
        u = tau[i]
        y0 = Ad[0, 0] * zt0 + Ad[0, 1] * zt1 + Bd[0] * u
        zt1 = Ad[1, 0] * zt0 + Ad[1, 1] * zt1 + Bd[1] * u
        zt0 = y0
        x = tau[i] - o
        on = on_fixed if math.isfinite(on_fixed) else _ON_SIGMAS * math.sqrt(s2)
        off = _OFF_SHARE * on
        state = 0.0
        if not inside:
            if i > 0 and learn_s2:  # noise from the first differences (contact-proof)
                d = 0.5 * (tau[i] - tau[i - 1]) ** 2
                if hold > 0.0:
                    s2 += (d - s2) / (count + 1.0)
                elif d < 9.0 * s2:
                    s2 += a_slow * (d - s2)
            if hold > 0.0:  # learning the offset (and noise) from the first samples
                if not have_prior:
                    o += (tau[i] - o) / (count + 1.0)
                count += 1.0
                hold -= 1.0
                q_up = math.nan  # a contact begins with a rise seen after the learning
            else:
                if x < -on and not have_prior:  # the offset was learned in contact
                    o = tau[i]
                    count = 0.0
                    hold = learn
                elif not have_prior and abs(x) < 0.5 * on:
                    o += a_slow * (tau[i] - o)
                if x_prev <= off < x:
                    # the last rise out of the no-contact band: interpolate its angle
                    s = (off - x_prev) / (x - x_prev)
                    q_up = q[i - 1] + s * (q[i] - q[i - 1]) if i > 0 else q[i]
                if x > on and math.isfinite(q_up):
                    inside = True
                    q_c = q_up
                    q_up = math.nan
                    contacts[n_contacts, 0] = i
                    contacts[n_contacts, 1] = q_c
                    n_contacts += 1
                    # the previous contact's angle leaves the estimate (marginalized):
                    # the new one enters with its prior, uncorrelated
                    th[3] = q_c
                    for j in range(4):
                        P[3, j] = 0.0
                        P[j, 3] = 0.0
                    P[3, 3] = prior_std[3] ** 2 / s2
        elif x < off:
            inside = False
        if inside and i > lag + 1.0:
            state = 1.0
            # angle and torque lag as the filtered rate does (interpolated, causal)
            j0 = i - int(lag)
            fr = lag - int(lag)
            q_l = (1.0 - fr) * q[j0] + fr * q[j0 - 1]
            F = (1.0 - fr) * tau[j0] + fr * tau[j0 - 1] - o
            delta = q_l - th[3]
            if F > (floor if floor >= 0.0 else -floor * on) and delta > 0.0:
                state = 2.0
                ln_d = math.log(delta)
                if not started:
                    started = True
                    th[0] = math.log(F) - 1.5 * ln_d  # start: n = 1.5, lambda = 0
                    th[1] = 1.5
                    for j in range(3):
                        P[j, j] = prior_std[j] ** 2 / s2
                    a0 = F / math.exp(1.5 * ln_d)
                    p00 = 1e6 / math.exp(3.0 * ln_d)
                    p11 = p00
                    pn = 1e6 / (ln_d * ln_d)
                # ln F = ln k + n ln(q - q_c) + ln(1 + (lambda/k) dq), each row weighted
                # by F (the noise of ln F is the force noise over F)
                w = 1.0 + th[2] * zq1
                if w > 0.0:
                    e = F * (math.log(F) - (th[0] + th[1] * ln_d + math.log(w)))
                    g[0] = F
                    g[1] = F * ln_d
                    g[2] = F * zq1 / w
                    g[3] = -F * th[1] / delta
                    _ekf_step(th, P, g, e, beta)
                    if th[3] > q_l - 1e-12:  # the angle stays outside the current penetration
                        th[3] = q_l - 1e-12
                if two_stage:
                    ln_d = math.log(max(q_l - th[3], 1e-12))
                    a0, a1, p00, p01, p11, n2, pn = _two_stage_step(
                        a0, a1, p00, p01, p11, n2, pn, ln_d, zq1, F, beta
                    )
                    k_est = a0
                    n_est = n2
                    l_est = a1
                else:
                    k_est = math.exp(th[0]) if th[0] < 700.0 else math.inf
                    n_est = th[1]
                    l_est = th[2] * k_est
                n_used += 1
                if not (math.isfinite(k_est) and math.isfinite(n_est) and math.isfinite(l_est)
                        and math.isfinite(th[3])):  # fmt: skip
                    return 2, i, n_contacts, n_used
        x_prev = x
        out[i, 0] = k_est
        out[i, 1] = n_est
        out[i, 2] = l_est
        out[i, 3] = th[3] if n_contacts > 0 else math.nan
        out[i, 4] = o
        out[i, 5] = state
    return 0, -1, n_contacts, n_used


def _svf_discrete(w: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization of ``w^2 / (s^2 + sqrt(2) w s + w^2)``, states (y, dy)."""
    from scipy.linalg import expm

    A = np.array([[0.0, 1.0], [-w * w, -math.sqrt(2.0) * w]])
    B = np.array([0.0, w * w])
    M = np.zeros((3, 3))
    M[:2, :2] = A * T
    M[:2, 2] = B * T
    E = expm(M)
    return np.ascontiguousarray(E[:2, :2]), np.ascontiguousarray(E[:2, 2])


def hunt_crossley_causal(
    t: Any,
    q: Any,
    tau: Any,
    *,
    method: str = "single-stage",
    Tf: float | None = None,
    threshold: float | None = None,
    torque_offset: float | None = None,
    noise_std: float | None = None,
    learn: float = 0.5,
    svf_hz: float = 20.0,
    floor_share: float = 3.0,
) -> CausalHuntCrossley:
    """Run the causal on-line Hunt-Crossley estimator over a whole log (module docstring).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time [s], uniformly sampled.
    q : array_like, shape (N,)
        Joint angle [rad]; the environment is entered towards +q.
    tau : array_like, shape (N,)
        Measured torque [Nm], compression positive, with the sensor's offset.
    method : {"single-stage", "two-stage"}
    Tf : float, optional
        Forgetting time constant [s]; None: no forgetting.
    threshold : float, optional
        ``threshold_on`` [Nm]; default six noise standard deviations (learned).
    torque_offset, noise_std : float, optional
        Priors for the sensor's no-contact offset [Nm] and noise [Nm]; default
        learned from the free motion.
    learn : float
        Learning time of the offset and noise at the start [s]; no contact is
        declared during it.
    svf_hz : float
        Cut-off of the causal filter that gives the angle rate [Hz].
    floor_share : float
        Contact samples whose filtered torque is below ``floor_share *
        threshold_on`` are not used [-].

    Returns
    -------
    CausalHuntCrossley

    Raises
    ------
    TendonarmError
        For an unknown method, an impossible setting or a log in which fewer
        than 20 samples could be used.
    NumericalError
        When the estimate leaves the finite numbers.
    """
    if method not in ONLINE_METHODS:
        raise TendonarmError(
            f"on-line method must be one of {', '.join(ONLINE_METHODS)}, got {method!r}"
        )
    t = np.asarray(t, float)
    q = np.ascontiguousarray(q, float)
    tau = np.ascontiguousarray(tau, float)
    if not (t.ndim == q.ndim == tau.ndim == 1 and t.size == q.size == tau.size >= 2):
        raise TendonarmError("t, q and tau must be 1-D arrays of the same length (>= 2)")
    T = float((t[-1] - t[0]) / (t.size - 1))
    for name, v in (("threshold", threshold), ("noise_std", noise_std)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise TendonarmError(f"{name} must be a positive torque [Nm], got {v}")
    if torque_offset is not None and not math.isfinite(torque_offset):
        raise TendonarmError(f"torque_offset must be a finite torque [Nm], got {torque_offset}")
    if not (math.isfinite(svf_hz) and 0 < svf_hz < 0.5 / T):
        raise TendonarmError(
            f"svf_hz must be between 0 and the Nyquist frequency {0.5 / T:g} Hz, got {svf_hz}"
        )
    if not (learn >= 0 and floor_share >= 0):
        raise TendonarmError("learn and floor_share must be >= 0")
    if torque_offset is None and learn < 10 * T:
        raise TendonarmError(
            f"learn = {learn:g} s is too short to learn the sensor offset; give at least "
            f"{10 * T:g} s or a torque_offset"
        )
    beta = 1.0 if Tf is None else forgetting_factor(Tf, T)
    Ad, Bd = _svf_discrete(2.0 * math.pi * svf_hz, T)
    nan = math.nan
    on_fixed = nan if threshold is None else float(threshold)
    floor = 0.0
    out = np.empty((t.size, 6))
    contacts = np.empty((t.size, 2))
    # floor: a share of the on-threshold; with a learned threshold the kernel's own
    # value is only known inside, so it is passed as a share through on_fixed's scale
    s2 = nan if noise_std is None else float(noise_std) ** 2
    if threshold is not None:
        floor = floor_share * threshold
    elif noise_std is not None:
        floor = floor_share * _ON_SIGMAS * float(noise_std)
    else:
        floor = -floor_share  # negative: a share of the learned threshold (kernel)
    lag = math.sqrt(2.0) / (2.0 * math.pi * svf_hz) / T  # the filter's delay [samples]
    status, row, m, used = _causal_kernel(
        q, tau, Ad, Bd, lag, method == "two-stage", beta, on_fixed,
        nan if torque_offset is None else float(torque_offset), s2,
        float(math.ceil(learn / T)), floor, np.array(_PRIOR_STD), out, contacts,
    )  # fmt: skip
    if status != 0:
        raise NumericalError(
            f"the causal {method} Hunt-Crossley estimator diverged at t = {t[row]:.6g} s"
        )
    if used < 20:
        raise TendonarmError(
            f"the causal Hunt-Crossley estimator found {m} contact(s) and could use only "
            f"{used} samples; it needs at least 20 (give --contact-threshold, or check that "
            "the contact is entered towards +angle)"
        )
    cont = contacts[:m].copy()
    cont[:, 0] = t[cont[:, 0].astype(np.int64)]
    given = {
        "log": "time, angle and torque only (nothing from an off-line fit)",
        "torque_offset": "learned on-line" if torque_offset is None else float(torque_offset),
        "noise_std": "learned on-line" if noise_std is None else float(noise_std),
        "threshold_on": "6 noise standard deviations" if threshold is None else float(threshold),
        "learn_s": float(learn), "svf_hz": float(svf_hz), "Tf": Tf,
    }  # fmt: skip
    k, n, lam = (float(v) for v in out[-1, :3])
    return CausalHuntCrossley(method, k, n, lam, t, out, cont, int(used), given)
