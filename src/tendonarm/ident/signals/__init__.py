"""Signals of the identification: excitation (thesis 5.2), state-variable filters and
regressors (thesis 5.3), and the whiteness and correlation tests of residuals."""

from tendonarm.ident.signals.correlation import (
    CorrelationResult,
    autocorrelation,
    cross_correlation,
)
from tendonarm.ident.signals.excitation import multisine, prbs, white_noise
from tendonarm.ident.signals.generators import CRandLCG, LaggedFibonacciGenerator
from tendonarm.ident.signals.residuals import ResidualAnalysis, residual_analysis
from tendonarm.ident.signals.svf import StreamingSVF, central_derivative, state_variable_filter
from tendonarm.ident.signals.whiteness import (
    BartlettResult,
    LjungBoxResult,
    bartlett_test,
    ljung_box,
)

__all__ = [
    "BartlettResult",
    "CRandLCG",
    "CorrelationResult",
    "LaggedFibonacciGenerator",
    "LjungBoxResult",
    "ResidualAnalysis",
    "StreamingSVF",
    "autocorrelation",
    "bartlett_test",
    "central_derivative",
    "cross_correlation",
    "ljung_box",
    "multisine",
    "prbs",
    "residual_analysis",
    "state_variable_filter",
    "white_noise",
]
