"""The tuning constants of the contact segmentation (:func:`~.segments.segment_contacts`).

Public because the causal on-line Hunt-Crossley estimator
(:mod:`tendonarm.ident.recursive.hunt_crossley_causal`) finds its contacts with the same
thresholds as the off-line segmentation.
"""

from __future__ import annotations

__all__ = [
    "CONSISTENT_SHARE",
    "FREE_ANGLE_SHARE",
    "FREE_QUANTILES",
    "FREE_SLOPE_RATIO",
    "OFF_SHARE",
    "ONE_WAY_SHARE",
    "ON_MIN_SHARE",
    "ON_SIGMAS",
]

#: Shares of the lowest torques tried, in turn, as the candidate free-motion set.
FREE_QUANTILES = (0.10, 0.05, 0.025)
#: Free motion: the torque's slope against the angle below this share of contact's.
FREE_SLOPE_RATIO = 0.3
#: Free motion: the set spans at least this share of the angle range.
FREE_ANGLE_SHARE = 0.10
#: Default ``threshold_on``, in noise standard deviations.
ON_SIGMAS = 6.0
#: ... and at least this share of the 99th percentile of the torque.
ON_MIN_SHARE = 0.03
#: ``threshold_off`` = this share of ``threshold_on``.
OFF_SHARE = 0.15
#: Free samples below the median angle in contact, at least this share.
CONSISTENT_SHARE = 0.7
#: Free motion: the mean direction of motion below this in magnitude.
ONE_WAY_SHARE = 0.75
