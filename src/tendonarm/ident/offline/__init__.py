"""The thesis's Kelvin-Voigt estimators over a whole log (thesis 5.3): least squares on
SVF signals, output error, and :func:`identify` choosing one by name."""

from tendonarm.ident.offline.context import default_svf_cut, motion_bandwidth
from tendonarm.ident.offline.fits import METHODS, identify
from tendonarm.ident.offline.least_squares import fit_least_squares
from tendonarm.ident.offline.output_error import fit_output_error

__all__ = [
    "METHODS",
    "default_svf_cut",
    "fit_least_squares",
    "fit_output_error",
    "identify",
    "motion_bandwidth",
]
