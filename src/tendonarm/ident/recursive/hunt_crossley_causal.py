"""Causal on-line Hunt-Crossley identification: each contact found, and its angle, from the past.

:func:`~tendonarm.ident.recursive.hunt_crossley_online.hunt_crossley_online` is given the
contact samples, their contact angles and the sensor offset. An estimator that
runs beside a robot knows none of them in advance: :func:`hunt_crossley_causal`
takes the raw log ``(t, q, tau)`` and, sample by sample, using only the samples
seen so far,

1. **learns the force sensor's no-contact offset and noise.** After the first
   ``learn`` seconds it takes the torque at the lowest fifth of the angles seen
   (the environment is entered towards +q, so these are the likeliest free
   motion): its median is the offset, its MAD the noise (a spread, not first
   differences: the noise behind the TU/e lever's 40 Hz filter is coloured).
   After the first contact the free samples (angles below the last contacts'
   angles) replace that estimate and then follow it with a time constant of
   ``5 learn``. A torque held below the offset for 20 ms by more than the
   larger of the noise and six times the level of its first differences (which
   a contact's slowly varying torque does not inflate) cannot come from an
   environment that only pushes: the window was inside a contact, and the
   learning restarts there. Priors ``torque_offset``, ``noise_std`` replace it;
2. **detects each contact** by the hysteresis of the segmentation
   (:mod:`tendonarm.ident.segmentation`) on the offset-corrected torque ``x``:
   contact begins when ``x`` rises above ``threshold_on`` (default six noise
   standard deviations) and ends when it falls below ``threshold_off = 0.15
   threshold_on``;
3. **takes a first contact angle** where ``x`` last rose above
   ``threshold_off`` before the contact began (interpolated between the two
   samples around the crossing). It is 1-2 mrad too deep on the seeded logs of
   the tests (the torque is above the noise there, not zero), and the
   single-stage estimate is very sensitive to it (0.2 mrad moves k by 10 % on
   the log-linear form), so it is only the prior, standard deviation 3 mrad, of
   an angle that the estimator identifies per contact;
4. **estimates, sample by sample in contact** (the "single stage"), ``theta =
   [ln k, n, lambda/k, q_c]`` by an extended RLS on ``F = k delta^n (1 +
   (lambda/k) dq)``, ``delta = q - q_c``, with the contact's own angle ``q_c``
   as the fourth state: at each new contact the previous angle is
   marginalized out (its row and column of P dropped) and the new one enters
   with its prior. The force domain, not Haddadi and Hashtrudi-Zaad's
   log-linear form: with the angle estimated, the log form's weighting and its
   first-order damping term biased k by 5-10 % on the test logs;
5. **refines at each contact's end**: Levenberg-Marquardt over all contact
   samples so far, the shared (k, n, lambda) and every contact's angle (each
   angle couples only to the shared parameters, so it is eliminated and a 3 x 3
   system remains; its angles' priors as in 4), from two starts (the previous
   solution, and log-linear least squares at the crossing angles), the lower
   cost kept. This is what lets the early contacts' angles, estimated while k
   and n were still poor, be revised; without it the sequential estimate
   stayed 5-40 % off. The live estimate continues from the refinement (its
   covariance the refinement's). The cost grows with the contact samples kept
   (all of them, with forgetting ``beta^age`` when ``Tf`` is given).

The two-stage estimator (Diolaiti et al., :mod:`~tendonarm.ident.recursive.hunt_crossley_online`)
runs beside it on the single stage's live contact angle, and at each contact's end
passes again over the stored samples with the refined angles.

The velocity comes from a causal filter: the angle passes through a
second-order state-variable filter ``w^2 / (s^2 + 2 zeta w s + w^2)`` (``zeta
= 1/sqrt(2)``, cut-off ``w = 2 pi svf_hz``), which gives its rate, delayed by
``2 zeta / w`` well inside the cut-off; the angle and torque the model sees are
delayed as much (interpolated between samples), so the three stay aligned.
Contact detection and the crossing angle use the undelayed samples.
Everything runs in one compiled loop (:func:`causal_kernel`; the same source
runs as plain Python under ``NUMBA_DISABLE_JIT=1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.errors import NumericalError, TendonarmError
from tendonarm.ident.options import OptionError
from tendonarm.ident.recursive.causal_kernel import causal_kernel
from tendonarm.ident.recursive.hunt_crossley_online import ONLINE_METHODS
from tendonarm.ident.recursive.rls import forgetting_factor

__all__ = ["CausalHuntCrossley", "hunt_crossley_causal"]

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
    floor_share: float = 0.0,
    refine: int = 30,
) -> CausalHuntCrossley:
    """Run the causal on-line Hunt-Crossley estimator over a whole log (module docstring).

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (uniform), joint angle [rad] (the environment entered towards +q),
        measured torque [Nm] (compression positive, with the sensor's offset).
    method : {"single-stage", "two-stage"}
    Tf : float, optional
        Forgetting time constant [s]; None: no forgetting.
    threshold : float, optional
        ``threshold_on`` [Nm]; default six noise standard deviations (learned).
    torque_offset, noise_std : float, optional
        Priors of the sensor's no-contact offset and noise [Nm]; default learned.
    learn : float
        Learning time of the offset and noise at the start [s] (no contact then).
    svf_hz : float
        Cut-off of the causal filter that gives the angle rate [Hz].
    floor_share : float
        Contact samples below ``floor_share * threshold_on`` are not used [-] (0: all;
        the force-domain model needs no floor, the small forces carry the contact angle).
    refine : int
        Iterations of each contact's end refinement (module docstring, step 5; 0: none).

    Returns
    -------
    CausalHuntCrossley

    Raises
    ------
    TendonarmError
        For an unknown method, an impossible setting or fewer than 20 usable samples.
    NumericalError
        When the estimate leaves the finite numbers.

    References
    ----------
    .. [1] Haddadi & Hashtrudi-Zaad, IEEE Trans. Robotics 28(3), 2012; Diolaiti, Melchiorri
       & Stramigioli, IEEE Trans. Robotics 21(5), 2005; Hunt & Crossley, ASME J. Appl.
       Mech. 42(2), 1975.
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
    if not (learn >= 0 and floor_share >= 0 and refine >= 0):
        raise TendonarmError("learn, floor_share and refine must be >= 0")
    if torque_offset is None and learn < 10 * T:
        raise TendonarmError(
            f"learn = {learn:g} s is too short to learn the sensor offset; give at least "
            f"{10 * T:g} s or a torque_offset"
        )
    beta = 1.0 if Tf is None else forgetting_factor(Tf, T)
    Ad, Bd = _svf_discrete(2.0 * math.pi * svf_hz, T)
    nan = math.nan
    on_fixed = nan if threshold is None else float(threshold)
    out = np.empty((t.size, 6))
    contacts = np.empty((t.size, 2))
    s2 = nan if noise_std is None else float(noise_std) ** 2
    floor = float(floor_share)  # a share of threshold_on (0: every contact sample)
    lag = math.sqrt(2.0) / (2.0 * math.pi * svf_hz) / T  # the filter's delay [samples]
    status, row, m, used = causal_kernel(
        q, tau, Ad, Bd, lag, method == "two-stage", beta, on_fixed,
        nan if torque_offset is None else float(torque_offset), s2,
        float(math.ceil(learn / T)), float(math.ceil(0.02 / T)), int(refine), floor,
        np.array(_PRIOR_STD), out, contacts,
    )  # fmt: skip
    if status != 0:
        raise NumericalError(
            f"the causal {method} Hunt-Crossley estimator diverged at t = {t[row]:.6g} s"
        )
    if used < 20:
        raise OptionError(
            f"the causal Hunt-Crossley estimator found {m} contact(s) and could use only "
            f"{used} samples; it needs at least 20 (give {{contact_threshold}}, or check that "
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


def _f(x, reduce=None):
    if x.size == 0:
        return None
    return float(reduce(x)) if reduce is not None else float(x[0])
