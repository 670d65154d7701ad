"""Recursive least squares run over a log: :func:`fit_recursive`.

On the SVF regression (``"svf-rls"``) or on the thesis's discrete inverted model with
its erratum corrected (``"rls"``), with forgetting (thesis 5.6), anti-wind-up and
change detection (:class:`~tendonarm.ident.recursive.changes.ChangeDetector`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm.errors import LogFormatError, TendonarmError
from tendonarm.ident.diagnostics.result import IdentificationResult, IdentificationTrack
from tendonarm.ident.numerics import sum_of_products
from tendonarm.ident.offline.context import LogContext, default_svf_cut, log_context, make_result
from tendonarm.ident.offline.least_squares import gram, physical_stds, weighted_covariance
from tendonarm.ident.recursive.changes import ChangeDetector
from tendonarm.ident.recursive.rls import RecursiveLeastSquares, forgetting_factor
from tendonarm.ident.recursive.track import RLSTrack
from tendonarm.ident.signals import regressors as rg

__all__ = ["RESET_WINDOW", "fit_recursive"]


def _update_weights(updated: np.ndarray, beta: float) -> np.ndarray:
    """Weight of each row in the final estimate: beta^(updates after it), 0 if skipped."""
    u = updated.astype(float)
    after = np.cumsum(u[::-1])[::-1] - u  # updates strictly after each row
    with np.errstate(under="ignore"):
        return np.where(updated, beta**after, 0.0)


def fit_recursive(
    t: Any,
    q: Any,
    tau: Any,
    method: str = "svf-rls",
    Tf: float | None = None,
    *,
    offset: bool = False,
    windup: str = "bounded",
    P0: Any = None,
    alpha0: Any = None,
    svf_cut: float | None = None,
    derivative: str = "central",
    P_max: float | None = None,
    resample: bool = False,
    detect_changes: bool | ChangeDetector = False,
) -> IdentificationResult:
    """Recursive least squares over the log; the result is the estimate at its end.

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (uniform), angle [rad], torque [Nm].
    method : {"svf-rls", "rls"}
        ``"svf-rls"``: the continuous-time SVF regression (alpha = Ke, De directly).
        ``"rls"``: the thesis's discrete inverted model, erratum corrected,
        ``q(t) = a0 q(t-1) + b0 tau(t-1)``; Ke and De follow from
        :func:`~tendonarm.ident.signals.regressors.discrete_to_physical` and are badly
        conditioned at 1 kHz (``details["sensitivity"]``).
    Tf : float, optional
        Forgetting time constant [s] (``beta = exp(-T/Tf)``); None: no forgetting.
    offset : bool
        Estimate the contact angle q_c.
    windup : {"bounded", "conditional", "directional", "none"}
        Anti-wind-up scheme of :class:`~tendonarm.ident.recursive.RecursiveLeastSquares`.
        The default ``"bounded"`` keeps exponential forgetting (so a change of the
        environment within the log is tracked at the pace Tf sets) and caps
        ``trace(P)``; the thesis's ``"conditional"`` updating skips about half of the
        steps for two parameters in steady state (``gamma^T P gamma`` averages
        ``n (1 - beta)``, its threshold is ``2 (1 - beta)``) and, since skipped steps
        forget nothing, tracks 2-3 times slower; ``"directional"`` forgets only
        along the regressor, about n times slower than exponential forgetting.
    P0 : float or array_like, optional
        Initial covariance; default ``diag(1e6 / mean(gamma_i^2))``, a negligible prior.
    alpha0 : array_like, optional
        Initial regression parameters (default zeros).
    svf_cut : float, optional
        SVF bandwidth [rad/s] (svf-rls).
    derivative : {"central", "svf"}
        Derivative of the SVF regression (svf-rls).
    P_max : float, optional
        Trace bound for ``windup="bounded"``; default 100 times the trace of the
        steady-state covariance ``(1 - beta) (mean gamma gamma^T)^-1``.
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.
    detect_changes : bool or ChangeDetector
        Detect abrupt changes of the environment (:mod:`tendonarm.ident.recursive.changes`,
        default settings for True) and reset P on each; the detection times [s]
        are in ``details["changes"]``. The final estimate's standard deviations
        then cover the rows since the last change.

    Returns
    -------
    IdentificationResult
        With ``track`` (time, Ke, De, diag P per row); standard deviations from
        the exponentially weighted LS sandwich covariance that the final RLS
        estimate equals (skipped rows weigh zero).

    See Also
    --------
    RecursiveLeastSquares : the estimator it runs.
    ChangeDetector : the change detection of ``detect_changes``.
    fit_least_squares : the batch estimate on the same regression.

    References
    ----------
    .. [1] The thesis (docs/design.md), 5.4-5.6 (RLS, forgetting, anti-wind-up (6.12)).
    .. [2] Ljung, System Identification, 2nd ed., 1999, 11.2.
    .. [3] Young, Automatica 17(1), 23-39, 1981 (the SVF).
    """
    if method not in ("svf-rls", "rls"):
        raise TendonarmError(f"recursive method must be 'svf-rls' or 'rls', got {method!r}")
    ctx = log_context(t, q, tau, resample)
    reg, G, y, times = _recursive_regression(ctx, method, offset, svf_cut, derivative)
    beta = 1.0 if Tf is None else forgetting_factor(Tf, ctx.T)
    rls, detector = _make_rls(ctx, G, beta, windup, P0, alpha0, P_max, detect_changes)
    if detector is not None and method == "svf-rls":
        G, y, times, track = _run_restarting(rls, ctx, reg, G, y, times)
    else:
        track = rls.run(G, y, times=times)
    alpha = track.alpha_final
    w = _update_weights(track.updated, beta)
    if track.changes.size:  # the final estimate knows nothing before the last reset
        w[: int(track.changes[-1])] = 0.0
    details: dict[str, Any] = {
        "beta": beta,
        "Tf": Tf,
        "windup": windup,
        "skipped_updates": int(track.skipped),
        "max_trace_P": float(track.max_trace),
        "condition_number": rg.regression_condition(G),
        "parameters": dict(zip(reg.names, (float(a) for a in alpha), strict=True)),
    }
    if detector is not None:
        details["changes"] = [float(times[k]) for k in track.changes]
    Ke, De, q_c, stds = _recursive_final_estimate(
        ctx, method, reg, G, y, alpha, w, offset, derivative, details
    )
    res_track = _identification_track(reg, track, times)
    return make_result(ctx, method, Ke, De, q_c, stds, details, track=res_track)


def _recursive_regression(ctx: LogContext, method: str, offset: bool, svf_cut, derivative: str):
    """The regression of ``method`` over the log: (reg, G, y, times), enough rows checked.

    G has shape (n_rows, n_par), y shape (n_rows,), times [s] those of the rows.
    """
    if method == "svf-rls":
        wf = default_svf_cut(ctx.q, ctx.T) if svf_cut is None else float(svf_cut)
        reg = rg.svf_regression(ctx.q, ctx.tau, ctx.T, wf, offset, derivative=derivative)
        times = ctx.t[reg.start : reg.stop]
    else:
        reg = rg.discrete_regression(ctx.q, ctx.tau, ctx.T, offset)
        times = ctx.t[1:]
    G, y = reg.valid()
    if G.shape[0] < 2 * G.shape[1]:
        raise LogFormatError(f"too few regression rows ({G.shape[0]}) for the recursive fit")
    return reg, G, y, times


def _make_rls(ctx: LogContext, G, beta, windup, P0, alpha0, P_max, detect_changes):
    """The RecursiveLeastSquares that :func:`fit_recursive` runs, and its change detector.

    Fills in the defaults that depend on the log (P0, P_max, the covariance
    reset after a change) and checks ``detect_changes``.
    """
    if P0 is None:
        ms = np.mean(G**2, axis=0)
        ms[ms == 0] = 1.0
        P0 = np.diag(1e6 / ms)
    if windup == "bounded" and P_max is None and beta < 1.0:
        # 100 times the trace of the covariance that forgetting settles at with the
        # log's mean information, P_ss = (1 - beta) (mean gamma gamma^T)^-1.
        info = gram(G) / G.shape[0]
        try:
            P_max = 100.0 * (1.0 - beta) * float(np.trace(np.linalg.inv(info)))
        except np.linalg.LinAlgError:
            P_max = None
    detector = None
    if detect_changes is True:
        detector = ChangeDetector()
    elif isinstance(detect_changes, ChangeDetector):
        detector = detect_changes
    elif detect_changes is not False:
        raise TendonarmError(
            f"detect_changes must be a bool or a ChangeDetector, got {detect_changes!r}"
        )
    P_reset = None
    if detector is not None:
        # the old estimate is kept as a prior that weighs as RESET_WINDOW / reset seconds
        # of the log's mean information: a slow motion excites one direction of
        # (Ke, De) at a time, and the others must not start from nothing
        try:
            P_reset = detector.reset * np.linalg.inv(gram(G) / G.shape[0]) * ctx.T / RESET_WINDOW
        except np.linalg.LinAlgError:
            P_reset = None
    rls = RecursiveLeastSquares(
        G.shape[1], beta=beta, P0=P0, alpha0=alpha0, windup=windup, P_max=P_max,
        T=ctx.T, detector=detector, P_reset=P_reset,
    )  # fmt: skip
    return rls, detector


def _recursive_final_estimate(ctx, method, reg, G, y, alpha, w, offset, derivative, details):
    """(Ke, De, q_c) from the final regression parameters, and their standard deviations.

    ``w`` is each row's weight in the final estimate (:func:`_update_weights`).
    Adds the method's entries to ``details`` (in place).
    """
    if method == "svf-rls":
        Ke, De, q_c = rg.svf_to_physical(alpha, offset)
        Ke, De = float(Ke), float(De)
        q_c = None if q_c is None else float(q_c)
        sigma2 = ctx.sigma2(Ke, De, q_c, G.shape[1])
        cov = weighted_covariance(G, w, sigma2, reg)
        stds = physical_stds(alpha, cov, offset)
        details["svf_cut"] = reg.svf_cut
        details["derivative"] = derivative
        return Ke, De, q_c, stds
    Ke, De, q_c = rg.discrete_to_physical(alpha[0], alpha[1], ctx.T, alpha[2] if offset else None)
    Ke, De = float(Ke), float(De)
    q_c = None if q_c is None else float(q_c)
    e = y - G @ alpha
    sigma2 = sum_of_products(e, e) / max(e.size - G.shape[1], 1)
    cov = weighted_covariance(G, w, sigma2, None)
    stds = _discrete_stds(alpha, cov, ctx.T, offset)
    if math.isfinite(Ke) and math.isfinite(De) and De > 0:
        details["sensitivity"] = rg.discrete_sensitivity(Ke, De, ctx.T).to_dict()
    else:
        details.setdefault("notes", []).append(
            "the discrete parameters have no physical (Ke, De): need 0 < a0 < 1, b0 > 0"
        )
    return Ke, De, q_c, stds


def _identification_track(reg: rg.Regression, track: RLSTrack, times: np.ndarray):
    """The result's IdentificationTrack: (Ke, De[, q_c]) per row from the RLS track."""
    Ke_t, De_t, qc_t = reg.to_physical(track.alpha)
    return IdentificationTrack(
        time=times.copy(),
        Ke=np.asarray(Ke_t, dtype=float),
        De=np.asarray(De_t, dtype=float),
        P_diag=track.P_diag,
        q_c=None if qc_t is None else np.asarray(qc_t, dtype=float),
        updated=track.updated,
        parameter_names=reg.names,
    )


def _svf_rows_from(ctx: LogContext, reg: rg.Regression, k: int):
    """SVF regression rows of the samples from k on, the filters started afresh at k.

    Each filter starts in its steady state at the mean of its signal over the
    first 50 ms from k (that mean also replaces sample k). The same linear
    operation on every signal keeps a relation ``tau = Ke q + De dq + c`` that
    holds from k on exact for the filtered signals from the first row: no
    settling time, no memory of the samples before k (the environment before a
    change), and not one sample's noise (the noisy derivative of a quantized
    angle) held in the filters for their whole memory.
    """
    Phi, g0, g1 = reg.filter
    n = ctx.q.size
    p = reg.delay
    w = max(1, min(n - k, math.ceil(0.05 / ctx.T)))

    def start_filter(u):
        x = np.array(u[k:], dtype=np.float64)
        x[0] = x[:w].mean()
        out = np.empty((x.size, 2))
        rg.svf_kernel(x, Phi, g0, g1, True, out)
        return out

    Qf = start_filter(ctx.q)
    cols = [Qf[:, 0]]
    if reg.derivative == "central":
        cols.append(start_filter(rg.central_derivative(ctx.q, ctx.T))[:, 0])  # valid at k
    else:
        cols.append(Qf[:, 1])
    if reg.offset:
        cols.append(np.ones(n - k))
    Tf = start_filter(ctx.tau)
    stop = max(n - k - p, 0)
    return np.column_stack(cols)[:stop], Tf[:stop, 0].copy(), ctx.t[k : k + stop]


def _run_restarting(rls, ctx, reg, G, y, times):
    """RLS with change detection that restarts the SVF after each detected change.

    Without the restart the filtered regressors keep the old environment for a
    few filter time constants (0.8 s at the lowest SVF bandwidth, 2 pi rad/s),
    and a covariance reset on those rows gives wild estimates. Returns the rows
    actually used, their times and the joined track.
    """
    parts = []
    first = reg.start
    while True:
        tr = rls.run(G, y, times=times, stop_at_change=True)
        m = tr.P_trace.shape[0]
        parts.append((G[:m], y[:m], times[:m], tr))
        if m == G.shape[0] or not tr.changes.size:
            break
        k = first + m  # the next sample after the alarm
        if k >= ctx.q.size - reg.delay - 2:
            break
        G, y, times = _svf_rows_from(ctx, reg, k)
        first = k
        if G.shape[0] == 0:
            break
    offsets = np.cumsum([0] + [p[0].shape[0] for p in parts[:-1]])
    last = parts[-1][3]
    track = RLSTrack(
        alpha=np.concatenate([p[3].alpha for p in parts]),
        P_diag=np.concatenate([p[3].P_diag for p in parts]),
        P_trace=np.concatenate([p[3].P_trace for p in parts]),
        eps=np.concatenate([p[3].eps for p in parts]),
        updated=np.concatenate([p[3].updated for p in parts]),
        skipped=sum(p[3].skipped for p in parts),
        max_trace=max(p[3].max_trace for p in parts),
        alpha_final=last.alpha_final,
        P_final=last.P_final,
        n_updates=sum(p[3].n_updates for p in parts),
        changes=np.concatenate([o + p[3].changes for o, p in zip(offsets, parts, strict=True)]),
    )
    G = np.concatenate([p[0] for p in parts])
    y = np.concatenate([p[1] for p in parts])
    times = np.concatenate([p[2] for p in parts])
    return G, y, times, track


def _discrete_stds(alpha, cov, T, offset):
    """Delta method from (a0, b0[, c]) to (Ke, De[, q_c])."""
    a0, b0 = float(alpha[0]), float(alpha[1])
    if not (0.0 < a0 < 1.0 and b0 > 0.0):
        return math.nan, math.nan, (math.nan if offset else None)
    la = math.log(a0)
    om = 1.0 - a0
    n = alpha.size
    JK = np.zeros(n)
    JD = np.zeros(n)
    JK[0], JK[1] = -1.0 / b0, -om / b0**2
    JD[0] = (T / b0) * (1.0 / la + om / (a0 * la * la))
    JD[1] = om * T / (b0 * b0 * la)
    out = [math.sqrt(max(float(J @ cov @ J), 0.0)) for J in (JK, JD)]
    qc_std = None
    if offset:
        c = float(alpha[2])
        JQ = np.zeros(n)
        JQ[0], JQ[2] = c / om**2, 1.0 / om
        qc_std = math.sqrt(max(float(JQ @ cov @ JQ), 0.0))
    return out[0], out[1], qc_std


#: After a detected change the covariance is that of this much data [s] (fit_recursive).
RESET_WINDOW = 0.0005
