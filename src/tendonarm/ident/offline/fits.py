"""Identifying Ke, De (and the contact angle q_c) from a log of q and tau (seed 5.3, 5.4).

Three estimators, each returning an
:class:`~tendonarm.ident.diagnostics.result.IdentificationResult`:

- :func:`fit_output_error`: output-error (simulation-error) fit, what the seed
  did with MATLAB's ``ident`` on the inverse model ``q/tau = 1/(De s + Ke)``;
- :func:`fit_least_squares`: least squares on state-variable-filtered signals,
  ``tau_f = Ke q_f + De (s q)_f (- Ke q_c)`` (:mod:`tendonarm.ident.signals.regressors`);
- :func:`fit_recursive`: recursive least squares run over the log, on the SVF
  regression (``"svf-rls"``) or on the thesis's discrete inverted model with its
  erratum corrected (``"rls"``).

The environment model is ``tau = Ke (q - q_c) + De dq``. With ``offset=False``
the contact angle is taken as ``q_c = 0`` (q measured from the contact); a real
log's zero is arbitrary, so estimate it with ``offset=True``.

Sampling must be uniform. An irregular log raises
:class:`~tendonarm.errors.LogFormatError` naming the spread of its time steps,
unless ``resample=True``: the signals are then interpolated linearly onto a
uniform grid at the median step (noted in ``result.details["notes"]``).
"""

from __future__ import annotations

from typing import Any

from tendonarm.errors import TendonarmError
from tendonarm.ident.diagnostics.result import IdentificationResult
from tendonarm.ident.offline.least_squares import fit_least_squares
from tendonarm.ident.offline.output_error import fit_output_error
from tendonarm.ident.recursive.fit import fit_recursive

__all__ = ["METHODS", "identify"]

METHODS = ("oe", "ls", "svf-rls", "rls")


def identify(t: Any, q: Any, tau: Any, method: str = "ls", **options: Any) -> IdentificationResult:
    """Run one of the estimators by name ("oe", "ls", "svf-rls", "rls").

    Parameters
    ----------
    t, q, tau : array_like, shape (n,)
        Time [s], joint angle [rad] and external torque [Nm].
    method : str
        ``"oe"`` (:func:`fit_output_error`), ``"ls"`` (:func:`fit_least_squares`),
        ``"svf-rls"`` or ``"rls"`` (:func:`fit_recursive`).
    **options
        Passed on (``offset``, ``svf_cut``, ``resample``, and for the recursive
        methods ``Tf``, ``windup``, ...).

    Returns
    -------
    IdentificationResult
    """
    if method == "oe":
        return fit_output_error(t, q, tau, **options)
    if method == "ls":
        return fit_least_squares(t, q, tau, **options)
    if method in ("svf-rls", "rls"):
        return fit_recursive(t, q, tau, method=method, **options)
    raise TendonarmError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
