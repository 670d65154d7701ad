"""Identification of the environment: Kelvin-Voigt Ke, De and Hunt-Crossley k, n, lambda.

Off-line from a log (:func:`fit_output_error`, :func:`fit_least_squares`,
:func:`fit_recursive`), on-line while the arm works
(:class:`RecursiveLeastSquares`, with :class:`ChangeDetector`), with the
excitation (:mod:`.excitation`) and residual tests (:mod:`.whiteness`) that make
an estimate trustworthy. Real, intermittent contact: :func:`identify_contact`
(segmentation :func:`segment_contacts`, the models of :mod:`.contact_models`,
:func:`hunt_crossley_online`, and a verdict).
"""

from tendonarm.ident.changes import ChangeDetector
from tendonarm.ident.contact import segment_contacts
from tendonarm.ident.contact_ident import identify_contact
from tendonarm.ident.contact_models import fit_hunt_crossley, fit_kelvin_voigt
from tendonarm.ident.excitation import (
    CRandLCG,
    LaggedFibonacciGenerator,
    multisine,
    prbs,
    white_noise,
)
from tendonarm.ident.hunt_crossley_online import hunt_crossley_online
from tendonarm.ident.offline import fit_least_squares, fit_output_error, fit_recursive, identify
from tendonarm.ident.recursive import RecursiveLeastSquares, forgetting_factor
from tendonarm.ident.result import IdentificationResult
from tendonarm.ident.synthetic import synthetic_contact_log, synthetic_hunt_crossley_log
from tendonarm.ident.whiteness import (
    autocorrelation,
    bartlett_test,
    cross_correlation,
    ljung_box,
    residual_analysis,
)

__all__ = [
    "CRandLCG",
    "ChangeDetector",
    "IdentificationResult",
    "LaggedFibonacciGenerator",
    "RecursiveLeastSquares",
    "autocorrelation",
    "bartlett_test",
    "cross_correlation",
    "fit_hunt_crossley",
    "fit_kelvin_voigt",
    "fit_least_squares",
    "fit_output_error",
    "fit_recursive",
    "forgetting_factor",
    "hunt_crossley_online",
    "identify",
    "identify_contact",
    "ljung_box",
    "multisine",
    "prbs",
    "residual_analysis",
    "segment_contacts",
    "synthetic_contact_log",
    "synthetic_hunt_crossley_log",
    "white_noise",
]
