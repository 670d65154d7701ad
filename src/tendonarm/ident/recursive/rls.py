"""Recursive least squares with forgetting and anti-wind-up (seed 5.4, 6.1.2, 6.2.2).

The estimator minimizes ``J(alpha, t) = 1/2 sum_i beta^(t-i) [y(i) - gamma(i)^T alpha]^2``
(5.5, 6.5) recursively:

    eps(t)   = y(t) - gamma(t)^T alpha(t-1)                          (6.4)
    k(t)     = P(t-1) gamma(t) / (beta + gamma(t)^T P(t-1) gamma(t))  (6.2)
    alpha(t) = alpha(t-1) + k(t) eps(t)                               (6.1)
    P(t)     = [I - k(t) gamma(t)^T] P(t-1) / beta                    (6.3)

Erratum (5.4): the thesis's chapter 5 writes ``k(t-1)`` in the covariance update;
the correct gain is ``k(t)``, as in its own (6.3).

Numerics. In floating point (6.3) loses symmetry and positive definiteness over
long runs (design.md section 5: negative eigenvalues after about 5000 steps at
beta = 0.99). Here the covariance is updated in the Joseph form

    P(t) = {[I - k gamma^T] P(t-1) [I - k gamma^T]^T + beta k k^T} / beta,

which equals (6.3) in exact arithmetic but is a sum of positive semi-definite
terms, and is then symmetrized. After every step the diagonal, the Cholesky
factorization and the finiteness of P and alpha are checked; a failure raises
:class:`~tendonarm.errors.NumericalError` naming the sample, instead of passing
garbage on.

Anti-wind-up (``windup=``). With exponential forgetting and poor excitation,
P grows like beta^-t in the directions that are not excited (6.2.2); when the
excitation returns, the huge gain makes the estimate jump.

- ``"none"``: plain exponential forgetting (for comparison).
- ``"conditional"``: the thesis's conditional updating: alpha and P are updated
  only when ``gamma^T P gamma > 2 (1 - beta)`` (6.12); otherwise both are kept
  and the step is counted as skipped.
- ``"directional"``: directional forgetting (Kulhavy 1987; Bittanti, Bolzern &
  Campi 1990): information is forgotten only along the current regressor,

      r = gamma^T P(t-1) gamma,  e(t) = beta - (1 - beta)/r,
      R(t) = R(t-1) + e(t) gamma gamma^T  (R = P^-1),
      P(t) = P(t-1) - e P(t-1) gamma gamma^T P(t-1) / (beta (1 + r)),
      alpha(t) = alpha(t-1) + P(t-1) gamma eps / (1 + r),

  so P cannot grow in directions the data do not reach (``1 + e r = beta (1 + r)
  > 0`` keeps P positive definite). For beta = 1 it is the ordinary RLS.
- ``"bounded"``: exponential forgetting suspended whenever it would lift
  ``trace(P)`` above ``P_max`` (the step is then taken with beta = 1), so
  ``trace(P) <= max(trace(P0), P_max)`` always.

:meth:`RecursiveLeastSquares.update` is a streaming step for a user's own 1 kHz
loop (plain Python floats for two parameters); :meth:`RecursiveLeastSquares.run`
processes arrays in a compiled kernel (the same source runs uncompiled under
``NUMBA_DISABLE_JIT=1``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import types

from tendonarm._jit import is_compiled
from tendonarm.errors import NumericalError, TendonarmError
from tendonarm.ident.recursive.changes import ChangeDetector, change_test_step_py
from tendonarm.ident.recursive.rls_kernels import (
    STATUS_CHANGED,
    STATUS_NOT_PD,
    STATUS_OK,
    STOP_AT_CHANGE,
    STREAM,
    STREAM_DIVERGED,
    STREAM_NOT_PD,
    is_spd,
    no_detection,
    rls2_kernel,
    rls2_update,
    rls_kernel,
)
from tendonarm.ident.recursive.track import RLSTrack

__all__ = ["WINDUP_SCHEMES", "RecursiveLeastSquares", "forgetting_factor"]

#: Names accepted by ``windup=``, in the order of the kernel's mode codes 0..3.
WINDUP_SCHEMES = ("none", "conditional", "directional", "bounded")


def forgetting_factor(Tf: float, T: float) -> float:
    """Forgetting factor from its time constant: ``beta = exp(-T/Tf)`` (5.6).

    Parameters
    ----------
    Tf : float
        Forgetting time constant [s]: data older than Tf weigh less than 37 %.
        ``math.inf`` gives beta = 1 (no forgetting).
    T : float
        Sample time [s].

    Returns
    -------
    float

    Examples
    --------
    Table 5.1 of the thesis (T = 1 ms):

    >>> [round(forgetting_factor(Tf, 1e-3), 4) for Tf in (0.1, 1.0, 10.0)]
    [0.99, 0.999, 0.9999]
    """
    if not (isinstance(T, int | float) and math.isfinite(T) and T > 0):
        raise TendonarmError(f"sample time T must be > 0 s, got {T!r}")
    if not (isinstance(Tf, int | float) and Tf > 0):
        raise TendonarmError(f"forgetting time Tf must be > 0 s, got {Tf!r}")
    return math.exp(-T / Tf)


_ST = STREAM  # the slots of the streaming state array
_F64 = types.float64


def _stream_entry():
    """:func:`rls2_update`'s compiled entry point (the kernel itself uncompiled).

    Through the entry point a call unboxes one array and three floats: about
    0.1 us, against about 2 us for :func:`rls2_step` as plain Python (its Joseph
    form is some 70 float operations).
    """
    if not is_compiled():

        def update(st, g0, g1, y):  # overflow gives inf silently, as compiled and in floats
            with np.errstate(all="ignore"):
                return rls2_update(st, g0, g1, y)

        return update
    sig = (types.Array(types.float64, 1, "C"), _F64, _F64, _F64)
    rls2_update.compile(sig)
    return rls2_update.overloads[sig].entry_point


class RecursiveLeastSquares:
    """RLS estimator of n parameters with forgetting and anti-wind-up.

    Parameters
    ----------
    n : int
        Number of parameters, >= 1.
    beta : float, optional
        Forgetting factor, 0 < beta <= 1. Give either ``beta`` or ``Tf`` (with
        ``T``); neither means beta = 1.
    Tf : float, optional
        Forgetting time constant [s]: ``beta = exp(-T/Tf)`` (5.6).
    T : float, optional
        Sample time [s], needed with ``Tf``.
    P0 : float or array_like, shape (n, n)
        Initial covariance: a scalar means ``P0 * I`` (the seed: 1e-3); a matrix
        must be symmetric positive definite.
    alpha0 : array_like, shape (n,), optional
        Initial estimate (default zeros; the thesis starts from the off-line result).
    windup : {"conditional", "directional", "bounded", "none"}
        Anti-wind-up scheme (module docstring).
    P_max : float, optional
        Trace bound of ``windup="bounded"`` (default: trace of P0).
    detector : ChangeDetector, optional
        Detect abrupt changes from the prediction error
        (:mod:`tendonarm.ident.recursive.changes`) and reset P to ``detector.reset * P0`` on
        each; needs ``T``. The rows of the alarms are in :attr:`changes`.
    P_reset : array_like, shape (n, n), optional
        The covariance after a change instead (covariance inflation).

    Examples
    --------
    >>> rls = RecursiveLeastSquares(2, Tf=1.0, T=1e-3, P0=1e3)
    >>> for k in range(200):
    ...     g = (math.sin(0.1 * k), math.cos(0.3 * k))
    ...     _ = rls.update(g, 2.0 * g[0] - 0.5 * g[1])
    >>> np.round(rls.alpha, 6).tolist()
    [2.0, -0.5]
    """

    def __init__(
        self,
        n: int,
        *,
        beta: float | None = None,
        Tf: float | None = None,
        T: float | None = None,
        P0: Any = 1e3,
        alpha0: Any = None,
        windup: str = "conditional",
        P_max: float | None = None,
        detector: ChangeDetector | None = None,
        P_reset: Any = None,
    ):
        if not (isinstance(n, int | np.integer) and n >= 1):
            raise TendonarmError(f"number of parameters n must be an integer >= 1, got {n!r}")
        n = int(n)
        if beta is not None and Tf is not None:
            raise TendonarmError("give the forgetting either as beta or as Tf, not both")
        if Tf is not None:
            if T is None:
                raise TendonarmError("Tf needs the sample time T to give beta = exp(-T/Tf)")
            beta = forgetting_factor(Tf, T)
        if beta is None:
            beta = 1.0
        beta = float(beta)
        if not 0.0 < beta <= 1.0:
            raise TendonarmError(f"forgetting factor beta must lie in (0, 1], got {beta}")
        if windup not in WINDUP_SCHEMES:
            raise TendonarmError(
                f"windup must be one of {', '.join(WINDUP_SCHEMES)}, got {windup!r}"
            )
        P = np.asarray(P0, dtype=np.float64)
        if P.ndim == 0:
            if not (math.isfinite(float(P)) and float(P) > 0):
                raise TendonarmError(f"P0 must be > 0, got {P0!r}")
            P = float(P) * np.eye(n)
        elif P.shape != (n, n):
            raise TendonarmError(f"P0 must be a scalar or a ({n}, {n}) matrix, got {P.shape}")
        else:
            P = np.array(P, dtype=np.float64)
            if not np.allclose(P, P.T, rtol=1e-12, atol=0.0):
                raise TendonarmError("P0 must be symmetric")
            if not is_spd(P, np.zeros((n, n))):
                raise TendonarmError("P0 must be positive definite")
        a = np.zeros(n) if alpha0 is None else np.array(alpha0, dtype=np.float64).ravel()
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise TendonarmError(f"alpha0 must be {n} finite numbers, got {alpha0!r}")
        self.n = n
        self._st = np.zeros(len(_ST))  # the streaming state (rls2_update), settings included
        self.beta = beta
        self.windup = windup
        self._mode = WINDUP_SCHEMES.index(windup)
        self.threshold = 2.0 * (1.0 - beta)  # (6.12)
        self.P_max = float(np.trace(P)) if P_max is None else float(P_max)
        if not self.P_max > 0:
            raise TendonarmError(f"P_max must be > 0, got {P_max!r}")
        self._alpha = a
        self._P = P
        self._st[_ST["max_trace"]] = float(np.trace(P))
        self._st[_ST["mode"]] = self._mode
        if detector is not None:
            if not isinstance(detector, ChangeDetector):
                raise TendonarmError(f"detector must be a ChangeDetector, got {detector!r}")
            if T is None:
                raise TendonarmError("a change detector needs the sample time T")
            self._det = np.append(detector.settings(float(T)), 0.0)  # [4]: stop at a change
            if P_reset is None:
                self._P_reset = detector.reset * P.copy()
            else:
                self._P_reset = np.array(P_reset, dtype=np.float64)
                if self._P_reset.shape != (n, n) or not is_spd(self._P_reset, np.zeros((n, n))):
                    raise TendonarmError(f"P_reset must be a ({n}, {n}) positive definite matrix")
        else:
            self._det, _, self._P_reset, _ = no_detection(n)
        self.detector = detector
        self._det_on = detector is not None
        self._dstate = np.zeros(4)
        self.changes: list[int] = []
        self._update2 = _stream_entry() if n == 2 else None
        self._sync_scalars()

    # --- state -----------------------------------------------------------------------

    def _sync_scalars(self) -> None:
        # The two-parameter streaming state: estimate and covariance in _st.
        if self.n == 2:
            a, P = self._alpha, self._P
            self._st[:5] = a[0], a[1], P[0, 0], P[0, 1], P[1, 1]

    def _sync_arrays(self) -> None:
        if self.n == 2:
            a0, a1, p00, p01, p11 = self._st[:5].tolist()
            self._alpha = np.array([a0, a1])
            self._P = np.array([[p00, p01], [p01, p11]])

    @property
    def alpha(self) -> np.ndarray:
        """Current estimate, shape (n,) (a copy)."""
        if self.n == 2:
            return self._st[:2].copy()
        return self._alpha.copy()

    @property
    def P(self) -> np.ndarray:
        """Current covariance matrix, shape (n, n) (a copy)."""
        if self.n == 2:
            _, _, p00, p01, p11 = self._st[:5].tolist()
            return np.array([[p00, p01], [p01, p11]])
        return self._P.copy()

    @property
    def n_samples(self) -> int:
        """Samples processed so far."""
        return self._k

    def _setting(name: str, doc: str):  # a float setting kept in the streaming state
        i = _ST[name]

        def get(self) -> float:
            return float(self._st[i])

        def set_(self, value: float) -> None:
            self._st[i] = value

        get.__doc__ = doc
        return property(get, set_, doc=doc)

    beta = _setting("beta", "Forgetting factor, 0 < beta <= 1.")
    threshold = _setting("threshold", "Excitation threshold of conditional updating (6.12).")
    P_max = _setting("P_max", "Trace bound of ``windup='bounded'``.")
    del _setting

    @property
    def _k(self) -> int:
        return int(self._st[_ST["k"]])

    @property
    def skipped(self) -> int:
        """Steps skipped by the anti-wind-up scheme so far."""
        return int(self._st[_ST["skipped"]])

    @property
    def n_updates(self) -> int:
        """Steps that updated the estimate so far."""
        return int(self._st[_ST["n_updates"]])

    @property
    def max_trace(self) -> float:
        """The largest trace of P so far (the initial one included)."""
        return float(self._st[_ST["max_trace"]])

    # --- streaming -------------------------------------------------------------------

    def update(self, gamma: Any, y: float) -> float:
        """One RLS step with regressor ``gamma`` (n,) and measurement ``y``.

        Parameters
        ----------
        gamma : sequence of float, length n
        y : float

        Returns
        -------
        float
            The a-priori prediction error ``eps(t)`` (6.4). Read the estimate from
            :attr:`alpha`.

        Raises
        ------
        NumericalError
            If P stops being positive definite or a value becomes non-finite; the
            state is then left as it was before the call.
        """
        if self.n != 2:
            G = np.asarray(gamma, dtype=np.float64).reshape(1, self.n)
            e = np.empty(1)
            self._run_arrays(G, np.array([float(y)]), True, None, e)
            return float(e[0])
        st = self._st
        if self._det_on:
            return self._update_detecting(gamma, y)
        e = self._update2(st, gamma[0], gamma[1], y)
        if e != e and st[13] != 0.0:  # NaN: a refused step (or NaN data on a skipped one)
            self._refuse()
        return e

    def _update_detecting(self, gamma, y) -> float:
        """:meth:`update` with the change test first (plain Python, then the same step)."""
        st = self._st
        a0, a1, p00, p01, p11 = st[:5].tolist()
        g0, g1 = float(gamma[0]), float(gamma[1])
        ds = self._dstate
        r = g0 * (p00 * g0 + p01 * g1) + g1 * (p01 * g0 + p11 * g1)
        alarm, ds[0], ds[1], ds[2], ds[3] = change_test_step_py(
            ds[0], ds[1], ds[2], ds[3], float(y) - (g0 * a0 + g1 * a1), r, *self._det[:4]
        )
        if alarm:
            self.changes.append(self._k)
            R = self._P_reset
            st[2:5] = R[0, 0], R[0, 1], R[1, 1]
        e = self._update2(st, g0, g1, y)
        if e != e and st[13] != 0.0:
            st[2:5] = p00, p01, p11  # the state as it was before the call
            self._refuse()
        return e

    def _refuse(self) -> None:
        """Raise the error of the step :func:`rls2_update` refused (its status in the state)."""
        st = self._st
        k = self._k
        status = int(st[_ST["status"]])
        if status == STREAM_DIVERGED:
            raise NumericalError(
                f"RLS diverged at sample {k}: non-finite estimate or covariance "
                "(wind-up without excitation; use windup='conditional', 'directional' "
                "or 'bounded')",
                time=None,
                channel="P",
            )
        if status == STREAM_NOT_PD:
            q00, q01, q11 = st[14:17].tolist()
            raise NumericalError(
                f"RLS covariance lost positive definiteness at sample {k} "
                f"(P = [[{q00:.3g}, {q01:.3g}], [{q01:.3g}, {q11:.3g}]]); "
                "the regressors are not exciting or P wound up",
                channel="P",
            )
        raise NumericalError(f"RLS diverged at sample {k}: non-finite values")

    # --- batch -----------------------------------------------------------------------

    def _run_arrays(self, G, y, record, times, e_single=None, stop_at_change=False):
        self._sync_arrays()
        alpha = self._alpha.copy()
        P = self._P.copy()
        N = G.shape[0]
        n = self.n
        shape = (N, n) if record else (0, n)
        a_out = np.empty(shape)
        pd_out = np.empty(shape)
        tr_out = np.empty(shape[0])
        e_out = np.empty(shape[0]) if e_single is None else e_single
        u_out = np.zeros(shape[0], dtype=np.bool_)
        c_out = np.zeros(N if self.detector is not None else 0, dtype=np.bool_)
        dstate = self._dstate.copy()
        det = self._det.copy()
        det[STOP_AT_CHANGE] = 1.0 if stop_at_change else 0.0
        kernel = rls2_kernel if n == 2 else rls_kernel
        status, row, skipped, max_tr, n_upd = kernel(
            G, y, alpha, P, self.beta, self._mode, self.threshold, self.P_max, record,
            a_out, pd_out, tr_out, e_out, u_out, det, dstate, self._P_reset, c_out,
        )  # fmt: skip
        if status == STATUS_CHANGED:  # stopped after the row of an alarm
            N = row + 1
            a_out, pd_out, tr_out, u_out, c_out = (
                a_out[:N],
                pd_out[:N],
                tr_out[:N],
                u_out[:N],
                c_out[:N],
            )
            e_out = e_out[:N] if record else e_out
        elif status != STATUS_OK:
            when = ""
            t_bad = None
            if times is not None:
                t_bad = float(times[row])
                when = f" (t = {t_bad:.6g} s)"
            what = "lost positive definiteness" if status == STATUS_NOT_PD else "became non-finite"
            raise NumericalError(
                f"RLS covariance {what} at sample {self._k + row}{when}; the regressors do "
                "not excite all parameters and P wound up (use windup='conditional', "
                "'directional' or 'bounded')",
                time=t_bad,
                channel="P",
            )
        self._alpha = alpha
        self._P = P
        self._dstate = dstate
        self._last_changes = np.flatnonzero(c_out)
        self.changes.extend(int(self._k + r) for r in self._last_changes)
        st = self._st
        st[_ST["skipped"]] += int(skipped)
        st[_ST["n_updates"]] += int(n_upd)
        st[_ST["max_trace"]] = max(self.max_trace, float(max_tr))
        st[_ST["k"]] += N
        self._sync_scalars()
        return a_out, pd_out, tr_out, e_out, u_out, int(skipped), float(max_tr), int(n_upd)

    def run(
        self,
        Gamma: Any,
        y: Any,
        *,
        record: bool = True,
        times: Any = None,
        stop_at_change: bool = False,
    ) -> RLSTrack:
        """Process many samples in the compiled kernel, continuing from the current state.

        Parameters
        ----------
        Gamma : array_like, shape (n_samples, n)
            Regressors, one row per sample.
        y : array_like, shape (n_samples,)
            Measurements.
        record : bool
            Keep the per-sample track (False for very long runs: only the final
            state, skip count and largest trace are returned).
        times : array_like, shape (n_samples,), optional
            Time of each row [s], used in error messages.
        stop_at_change : bool
            Stop after the row at which the change detector raises an alarm (the
            track then has fewer rows than Gamma), e.g. to restart the regressors'
            filters on the new environment (:func:`~tendonarm.ident.recursive.fit_recursive`).

        Returns
        -------
        RLSTrack

        Raises
        ------
        NumericalError
            If P loses positive definiteness or a value becomes non-finite; the
            estimator's state is then unchanged.
        """
        G = np.ascontiguousarray(Gamma, dtype=np.float64)
        yy = np.ascontiguousarray(y, dtype=np.float64).ravel()
        if G.ndim != 2 or G.shape[1] != self.n:
            raise TendonarmError(f"Gamma must have shape (n_samples, {self.n}), got {G.shape}")
        if yy.shape[0] != G.shape[0]:
            raise TendonarmError(f"y has {yy.shape[0]} samples but Gamma has {G.shape[0]} rows")
        if not (np.all(np.isfinite(G)) and np.all(np.isfinite(yy))):
            raise TendonarmError("Gamma and y must be finite (NaN or inf found)")
        a_out, pd_out, tr_out, e_out, u_out, skipped, max_tr, n_upd = self._run_arrays(
            G, yy, record, times, stop_at_change=stop_at_change
        )
        return RLSTrack(
            alpha=a_out,
            P_diag=pd_out,
            P_trace=tr_out,
            eps=e_out,
            updated=u_out,
            skipped=skipped,
            max_trace=max_tr,
            alpha_final=self.alpha,
            P_final=self.P,
            n_updates=n_upd,
            changes=self._last_changes,
        )

    def __repr__(self) -> str:
        return (
            f"RecursiveLeastSquares(n={self.n}, beta={self.beta:.6g}, windup={self.windup!r}, "
            f"samples={self._k}, skipped={self.skipped})"
        )
