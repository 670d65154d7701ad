"""Identification of the environment: Kelvin-Voigt Ke, De and Hunt-Crossley k, n, lambda.

Off-line from a log (:func:`fit_output_error`, :func:`fit_least_squares`,
:func:`fit_recursive`), on-line while the arm works
(:class:`RecursiveLeastSquares`, with :class:`ChangeDetector`), with the
excitation (:mod:`.signals.excitation`) and residual tests (:mod:`.signals.whiteness`)
that make an estimate trustworthy. Real, intermittent contact: :func:`identify_contact`
(segmentation :func:`segment_contacts`, the models of :mod:`.contact_models`,
:func:`hunt_crossley_online`, and a verdict).

The subpackages, by concept (docs/develop.md, "Layout"):

- :mod:`.segmentation`: where a log is in contact;
- :mod:`.contact_models`: contact models fitted inside the segments, and their comparison;
- :mod:`.offline`: the thesis's Kelvin-Voigt estimators over a whole log;
- :mod:`.recursive`: recursive least squares, change detection, on-line Hunt-Crossley;
- :mod:`.signals`: excitation, state-variable filters and regressors, whiteness tests;
- :mod:`.diagnostics`: results, verdicts with their codes, figures;
- :mod:`.pipeline`: :func:`identify_contact`, from a log to a verdict.
"""

from tendonarm.ident.contact_models import fit_hunt_crossley, fit_kelvin_voigt
from tendonarm.ident.diagnostics import IdentificationResult, Verdict, VerdictCode
from tendonarm.ident.offline import fit_least_squares, fit_output_error, identify
from tendonarm.ident.pipeline import ContactIdentification, identify_contact
from tendonarm.ident.recursive import (
    ChangeDetector,
    RecursiveLeastSquares,
    fit_recursive,
    forgetting_factor,
    hunt_crossley_online,
)
from tendonarm.ident.segmentation import segment_contacts
from tendonarm.ident.signals import (
    CRandLCG,
    LaggedFibonacciGenerator,
    autocorrelation,
    bartlett_test,
    cross_correlation,
    ljung_box,
    multisine,
    prbs,
    residual_analysis,
    white_noise,
)
from tendonarm.ident.synthetic import synthetic_contact_log, synthetic_hunt_crossley_log

__all__ = [
    "CRandLCG",
    "ChangeDetector",
    "ContactIdentification",
    "IdentificationResult",
    "LaggedFibonacciGenerator",
    "RecursiveLeastSquares",
    "Verdict",
    "VerdictCode",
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
