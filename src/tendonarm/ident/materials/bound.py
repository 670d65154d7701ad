"""What the data allow a rate-independent hysteretic law: the two-branch bound.

:func:`two_branch_bound` fits, on a fit's own surface angles, a flexible law with separate
loading and unloading branches shared by every segment: one cubic B-spline of the
penetration for the samples whose angle rises and one for those whose angle falls
(10 knots each), plus a linear damping ``D dq``, by linear least squares. Its fit % is an
estimate of the most that a law whose force is a function of the penetration on each branch
(Kelvin-Voigt, Hunt-Crossley with an unloading branch, up to the form of their damping) can
explain of these samples. On the TU/e foam it is below 90 % on 4 of the 6 runs
(scripts/materials_foam.py): there no such law reaches the issue's 90 %, the limit is in
the data (the force sensor reads the lever's acceleration, a held press relaxes), not in the
choice among these laws. ``zhc`` can exceed it through its inertia and relaxation terms.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonarm.ident.contact_models import ContactData
from tendonarm.ident.numerics import nrmse_fit

__all__ = ["BOUND_KNOTS", "two_branch_bound"]

#: Knots of each branch's cubic B-spline over the penetration's range.
BOUND_KNOTS = 10


def two_branch_bound(data: ContactData, q_c_segments: Any) -> float:
    """NRMSE fit % of the best loading/unloading spline pair with a damping (module docstring).

    Parameters
    ----------
    data : ContactData
        The contact samples (angle [rad], rate [rad/s], torque [Nm]).
    q_c_segments : array_like, shape (S,)
        Each segment's surface angle [rad] (a fit's).

    Returns
    -------
    float
        Fit [%], NaN where the penetration has no range or a surface angle is not finite.
    """
    from scipy.interpolate import BSpline

    qc = np.asarray(q_c_segments, float)
    if qc.shape != (data.n_seg,) or not np.all(np.isfinite(qc)):
        return float("nan")
    pen = data.q - qc[data.sid]
    lo, hi = float(pen.min()), float(pen.max())
    if not hi > lo:
        return float("nan")
    knots = np.r_[[lo] * 3, np.linspace(lo, hi, BOUND_KNOTS), [hi] * 3]
    B = BSpline.design_matrix(np.clip(pen, lo, hi), knots, 3).toarray()
    load = (data.dq > 0)[:, None]
    A = np.c_[B * load, B * ~load, data.dq]
    theta = np.linalg.lstsq(A, data.y, rcond=None)[0]
    return nrmse_fit(data.y, A @ theta)
