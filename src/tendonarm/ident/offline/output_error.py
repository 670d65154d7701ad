"""The output-error (simulation-error) fit: :func:`fit_output_error`.

What the thesis did with MATLAB's ``ident`` on the inverse model
``q/tau = 1/(De s + Ke)`` (thesis 5.3), started from the least-squares estimate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm._jit import jit
from tendonarm.errors import TendonarmError
from tendonarm.ident.diagnostics.result import IdentificationResult
from tendonarm.ident.numerics import nrmse_fit, sum_of_products
from tendonarm.ident.offline.context import LogContext, log_context, make_result
from tendonarm.ident.offline.least_squares import (
    gram,
    physical_stds,
    svf_least_squares,
    weighted_covariance,
)
from tendonarm.ident.signals import regressors as rg

__all__ = ["fit_output_error"]


def _hermite_coefficients(Ke: float, De: float, T: float):
    """One step of ``De x' + Ke x = tau(t)`` with tau a cubic Hermite interpolant.

    ``x(k+1) = a x(k) + c0 tau(k) + c1 tau(k+1) + c2 m(k) + c3 m(k+1)``, m the slopes
    [Nm/s]. Exact for such an input. With ``mu = Ke T / De`` the integrals
    ``I_j = int_0^1 exp(-mu (1 - u)) u^j du`` come from a series for mu < 1 and
    from the stable upward recurrence ``J_j = 1 - j J_(j-1) / mu`` (``J_j = mu I_j``)
    otherwise, so both a slow (De/Ke = 20 s) and a stiff (1e-4 s << T) environment
    are accurate; De = 0 is the static limit ``x = tau/Ke``.
    """
    if De <= 0.0:
        g = np.full(4, 1.0 / Ke)
        a = 0.0
    else:
        mu = Ke * T / De
        a = math.exp(-mu)
        if mu < 1.0:
            I = np.zeros(4)
            for j in range(4):
                term = math.factorial(j) / math.factorial(j + 1)
                s = 0.0
                for n in range(40):
                    s += term
                    term *= -mu / (j + n + 2)
                I[j] = s
            g = T * I / De
        else:
            J = np.zeros(4)
            J[0] = -math.expm1(-mu)
            for j in range(1, 4):
                J[j] = 1.0 - j * J[j - 1] / mu
            g = J / Ke
    # Hermite basis on u = s/T: h00 = 1-3u^2+2u^3, h10 = u-2u^2+u^3, h01 = 3u^2-2u^3,
    # h11 = -u^2+u^3 (the slope terms carry a factor T).
    c0 = g[0] - 3.0 * g[2] + 2.0 * g[3]
    c1 = 3.0 * g[2] - 2.0 * g[3]
    c2 = T * (g[1] - 2.0 * g[2] + g[3])
    c3 = T * (-g[2] + g[3])
    return a, c0, c1, c2, c3


@jit
def _oe_simulate(tau, m, a, c0, c1, c2, c3, x0, out):
    """Simulate the inverse model over the samples (x = q - q_c)."""
    out[0] = x0
    x = x0
    for k in range(tau.shape[0] - 1):
        x = a * x + c0 * tau[k] + c1 * tau[k + 1] + c2 * m[k] + c3 * m[k + 1]
        out[k + 1] = x


def fit_output_error(
    t: Any,
    q: Any,
    tau: Any,
    offset: bool = False,
    *,
    domain: str = "auto",
    svf_cut: float | None = None,
    resample: bool = False,
) -> IdentificationResult:
    """Output-error fit of the environment, started from the least-squares estimate.

    ``domain="angle"`` is the thesis's method (MATLAB ``ident`` on the inverse
    model): the angle is simulated from the measured torque through
    ``q = q_c + 1/(De s + Ke) tau`` and ``sum (q - q_sim)^2`` is minimized with
    :func:`scipy.optimize.least_squares` over (Ke, De[, q_c]). The simulation
    is the exact solution for a torque interpolated by cubic Hermite polynomials
    between samples (slopes from a central difference of order 16), not the
    usual piecewise-constant or piecewise-linear hold: for a stiff environment
    (Ke = 1000, De = 0.1: time constant 1e-4 s, ten times faster than T = 1 ms)
    ``q ~ tau/Ke - De/Ke^2 dtau`` depends on the torque's slope at the sample
    itself, which a linear hold replaces by a backward difference (biasing Ke by
    ``De w^2 T / (2 Ke)``, 2 % at 100 Hz). The simulation starts from the
    measured first angle.

    ``domain="torque"``: the torque is simulated from the measured angle,
    ``tau_sim = Ke (q - q_c) + De dq``, and the error ``tau - tau_sim`` minimized
    after both went through the state-variable filter of
    :func:`fit_least_squares` (the derivative of a quantized angle must be
    filtered). The model is linear in (Ke, De, Ke q_c), so this converges to the
    least-squares estimate; its standard deviations are the same sandwich
    covariance.

    ``domain="auto"`` (default) uses the angle domain when the environment's time
    constant ``De/Ke`` (from the least-squares start) lies between one sample and
    a fifth of the log: then the inverse model has dynamics that the sampling
    resolves and the log covers. Otherwise the torque domain is used:

    - ``De/Ke < T`` (stiff, e.g. 1000 and 0.1): the inverse model is practically
      static and the noisy torque is its input, an errors-in-variables problem;
    - ``De/Ke > duration/5`` (e.g. Ke = 1, De = 20: 20 s in a 15 s log): the
      inverse model is an integrator over the log, the simulated angle integrates
      the torque noise into a random walk, and Ke only shows in a leak the log
      hardly sees (measured: errors up to 1.4 % in the angle domain, 0.3 % in the
      torque domain, over 8 seeds).

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (uniform), angle [rad], torque [Nm].
    offset : bool
        Estimate the contact angle q_c.
    domain : {"auto", "angle", "torque"}
    svf_cut : float, optional
        SVF bandwidth of the least-squares start [rad/s].
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.

    Returns
    -------
    IdentificationResult
        Standard deviations ``sigma^2 (J^T J)^-1`` from the Jacobian J of the
        residuals at the optimum (``sigma^2`` their variance). In the angle domain
        the simulation error is strongly correlated (it integrates the torque
        noise), so these are optimistic.

    See Also
    --------
    fit_least_squares : its start.
    fit_recursive : the recursive estimator.

    References
    ----------
    .. [1] The thesis (docs/design.md), 5.3 (MATLAB's ident on the inverse model).
    .. [2] Ljung, System Identification, 2nd ed., 1999, 4.2, 7.3.
    """
    if domain not in ("auto", "angle", "torque"):
        raise TendonarmError(f"domain must be 'auto', 'angle' or 'torque', got {domain!r}")
    ctx = log_context(t, q, tau, resample)
    reg, alpha = svf_least_squares(ctx, offset, svf_cut, "central")
    domain, start, theta0, lower, x_scale = _oe_start(ctx, alpha, offset, domain)
    residual, q_s = _oe_residual(ctx, reg, offset, domain)
    sol = _oe_minimize(residual, theta0, lower, x_scale)
    Ke, De, q_c, stds = _oe_estimate(ctx, reg, sol, offset, domain)
    details: dict[str, Any] = {
        "domain": domain,
        "start": start,
        "svf_cut": reg.svf_cut,
        "nfev": int(sol.nfev),
        "optimizer_status": int(sol.status),
        "time_constant": De / Ke if Ke > 0 else math.nan,
    }
    if domain == "angle":
        details["fit_percent_angle"] = nrmse_fit(q_s, q_s - sol.fun)  # q_sim = q - r
    return make_result(ctx, "oe", Ke, De, q_c, stds, details)


def _oe_start(ctx: LogContext, alpha: np.ndarray, offset: bool, domain: str):
    """The domain ``"auto"`` resolves to, and the optimizer's start from the LS estimate.

    Returns ``(domain, start, theta0, lower, x_scale)``: ``start`` the (Ke, De,
    q_c) reported in ``details["start"]``, the rest for :func:`_oe_minimize`.
    """
    Ke0, De0, qc0 = rg.svf_to_physical(alpha, offset)
    Ke0 = float(Ke0)
    De0 = float(De0)
    tau_c = De0 / Ke0 if Ke0 > 0 else -1.0
    duration = ctx.t[-1] - ctx.t[0]
    if domain == "auto":
        domain = "angle" if ctx.T <= tau_c <= duration / 5.0 else "torque"
    # a physically admissible start strictly inside the bounds
    Ke0 = abs(Ke0) if Ke0 != 0 else 1.0
    De_floor = 1e-3 * Ke0 * ctx.T
    De0 = max(De0, De_floor)
    theta0 = [Ke0, De0] + ([float(qc0)] if offset else [])
    lower = [1e-9 * Ke0, 0.0] + ([-np.inf] if offset else [])
    x_scale = np.array(
        [Ke0, max(De0, Ke0 * ctx.T)] + ([max(np.std(ctx.q), 1e-6)] if offset else [])
    )
    start = {"Ke": Ke0, "De": De0, "q_c": None if not offset else float(qc0)}
    return domain, start, theta0, lower, x_scale


def _oe_residual(ctx: LogContext, reg: rg.Regression, offset: bool, domain: str):
    """The residual of (Ke, De[, q_c]) in ``domain``, and the compared angle (angle domain).

    Angle domain: measured minus simulated angle on the compared range, shape
    (n,) [rad]. Torque domain: the SVF-filtered torque minus its model, on the
    SVF's valid rows [Nm]; the angle returned is then None.
    """
    sl = ctx.sl
    if domain == "angle":
        m = rg.central_derivative(ctx.tau, ctx.T)
        tau_s = np.ascontiguousarray(ctx.tau[sl])
        m_s = np.ascontiguousarray(m[sl])
        q_s = ctx.q[sl]
        buf = np.empty(q_s.size)

        def residual(th):
            qc = th[2] if offset else 0.0
            a, c0, c1, c2, c3 = _hermite_coefficients(th[0], th[1], ctx.T)
            _oe_simulate(tau_s, m_s, a, c0, c1, c2, c3, q_s[0] - qc, buf)
            return q_s - qc - buf

        return residual, q_s
    G, y_f = reg.valid()

    def residual(th):
        r = y_f - th[0] * G[:, 0] - th[1] * G[:, 1]
        if offset:
            r += th[0] * th[2] * G[:, 2]  # alpha_2 = -Ke q_c
        return r

    return residual, None


def _oe_minimize(residual, theta0: list, lower: list, x_scale: np.ndarray):
    """:func:`scipy.optimize.least_squares` (trf, 3-point Jacobian) from theta0, bounded below."""
    import scipy.optimize  # here, not at the top: 0.25 s of every import

    return scipy.optimize.least_squares(
        residual,
        np.array(theta0),
        jac="3-point",
        bounds=(np.array(lower), np.full(len(theta0), np.inf)),
        x_scale=x_scale,
        method="trf",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )


def _oe_estimate(ctx: LogContext, reg: rg.Regression, sol, offset: bool, domain: str):
    """(Ke, De, q_c) at the optimum and their standard deviations (Ke, De, q_c or None)."""
    th = sol.x
    r = sol.fun
    n_par = th.size
    sigma2 = sum_of_products(r, r) / max(r.size - n_par, 1)
    Ke, De = float(th[0]), float(th[1])
    q_c = float(th[2]) if offset else None
    if domain == "angle":
        J = sol.jac
        try:
            cov = sigma2 * np.linalg.inv(gram(J))
            stds = [math.sqrt(max(v, 0.0)) for v in np.diag(cov)]
        except np.linalg.LinAlgError:
            stds = [math.nan] * n_par
    else:  # white sensor noise coloured by the SVF: the sandwich covariance
        G, _ = reg.valid()
        alpha_hat = rg.physical_to_svf(Ke, De, q_c)
        cov = weighted_covariance(G, None, ctx.sigma2(Ke, De, q_c, n_par), reg)
        stds = [v if v is not None else math.nan for v in physical_stds(alpha_hat, cov, offset)]
    return Ke, De, q_c, (stds[0], stds[1], stds[2] if offset else None)
