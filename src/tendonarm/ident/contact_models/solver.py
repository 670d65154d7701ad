"""The bounded Levenberg-Marquardt solver of the contact-model fits.

Shared by every non-linear contact model (:mod:`.hunt_crossley`, and the models of
later issues): :func:`levenberg_marquardt` over a box, :func:`solve_masked` over some
of the parameters with the others held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendonarm.ident.numerics import sum_of_products

__all__ = ["Solution", "expand", "levenberg_marquardt", "solve_masked"]


def expand(theta, free):
    full = free["values"].copy()
    full[free["mask"]] = theta
    return full


@dataclass
class Solution:
    x: np.ndarray
    cost: float
    success: bool
    message: str
    nfev: int


def levenberg_marquardt(residual, jacobian, x0, lower, upper, max_iter=300, tol=1e-12):
    """Bounded Levenberg-Marquardt (Marquardt's diagonal scaling, steps clipped to the box).

    Written out instead of :func:`scipy.optimize.least_squares`: that one takes an SVD
    of the (m, p) Jacobian per step, which wakes the threaded BLAS; with a few
    thousand samples and 20 segments it took 0.16 s per step on a busy machine. Here
    the work is ``J^T J`` (p, p) by einsum's own loop and a (p, p) solve.
    """
    x = np.clip(x0, lower, upper)
    r = residual(x)
    cost = 0.5 * sum_of_products(r, r)
    mu = 1e-3
    nfev = 1
    for _ in range(max_iter):
        J = jacobian(x)
        A = np.einsum("ij,ik->jk", J, J)
        g = np.einsum("ij,i->j", J, r)
        d = np.diag(A).copy()
        d[d <= 0] = 1.0
        # variables at a bound that the gradient pushes outwards stay there
        at_lo = (x <= lower) & (g > 0)
        at_hi = (x >= upper) & (g < 0)
        free = ~(at_lo | at_hi)
        improved = False
        while mu < 1e12:
            step = np.zeros_like(x)
            Af = A[np.ix_(free, free)] + mu * np.diag(d[free])
            try:
                step[free] = np.linalg.solve(Af, -g[free])
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            x_new = np.clip(x + step, lower, upper)
            r_new = residual(x_new)
            nfev += 1
            cost_new = 0.5 * sum_of_products(r_new, r_new)
            if np.isfinite(cost_new) and cost_new < cost:
                improved = True
                done = (cost - cost_new) <= tol * cost or np.all(
                    np.abs(x_new - x) <= 1e-10 * (np.abs(x) + 1e-10)
                )
                x, r, cost = x_new, r_new, cost_new
                mu = max(mu / 3.0, 1e-12)
                break
            mu *= 4.0
        if not improved:
            return Solution(x, cost, True, "no further decrease", nfev)
        if done:
            return Solution(x, cost, True, "converged", nfev)
    return Solution(x, cost, False, f"{max_iter} iterations without converging", nfev)


def solve_masked(residual, jacobian, data, theta0, lower, upper, mask):
    """Bounded LM over the ``mask``-ed entries of ``theta0``; the others stay as given."""
    free = {"mask": mask, "values": theta0.copy()}
    sol = levenberg_marquardt(
        lambda x: residual(x, data, free),
        lambda x: jacobian(x, data, free),
        theta0[mask], lower[mask], upper[mask],
    )  # fmt: skip
    return expand(sol.x, free), sol
