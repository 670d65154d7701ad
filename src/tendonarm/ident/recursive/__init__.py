"""Recursive estimators: least squares with forgetting and anti-wind-up (thesis 5.4-5.6),
change detection, and the on-line Hunt-Crossley estimators (sample by sample and causal)."""

from tendonarm.ident.recursive.changes import ChangeDetector
from tendonarm.ident.recursive.fit import fit_recursive
from tendonarm.ident.recursive.hunt_crossley_causal import CausalHuntCrossley, hunt_crossley_causal
from tendonarm.ident.recursive.hunt_crossley_online import (
    ONLINE_METHODS,
    OnlineHuntCrossley,
    hunt_crossley_online,
)
from tendonarm.ident.recursive.rls import WINDUP_SCHEMES, RecursiveLeastSquares, forgetting_factor
from tendonarm.ident.recursive.track import RLSTrack

__all__ = [
    "ONLINE_METHODS",
    "WINDUP_SCHEMES",
    "CausalHuntCrossley",
    "ChangeDetector",
    "OnlineHuntCrossley",
    "RLSTrack",
    "RecursiveLeastSquares",
    "fit_recursive",
    "forgetting_factor",
    "hunt_crossley_causal",
    "hunt_crossley_online",
]
