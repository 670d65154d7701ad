"""tendonarm: simulate, control and identify tendon-driven arms with non-linear springs.

The public API is curated here; subpackages mirror the architecture:
``model`` (parameters and the plant's pure functions), ``control`` (the
layered controller), ``ident`` (identification of the environment), ``sim``
(the compiled fixed-step simulator), ``analysis``, ``experiments``.

Three kinds of thing are loaded, each by its own ``load_*``:
:func:`load_scenario` (a preset name or a TOML file -> ``SystemParams``),
:func:`load_result` (a ``tendonarm simulate`` output folder ->
``SimulationResult``, lazily) and :func:`load_log` (a measured CSV log ->
``Log``, for identification). The older names ``load_system``, ``load`` and
``read_log`` still work and warn (``DeprecationWarning``).
"""

from tendonarm._version import __version__
from tendonarm.errors import LogFormatError, NumericalError, ParameterError, TendonarmError

# Everything else loads on first use: the command line starts fast, and a Ctrl-C in its
# first half second lands inside tendonarm.cli.main (one line, exit 130), not in numpy's
# import (a traceback).
_PARAMS = ("ArmParams", "ControllerParams", "EnvironmentParams", "ForceParams",
           "HysteresisParams", "MotorParams", "ReferenceParams", "SensorParams",
           "SpringParams", "SystemParams")  # fmt: skip
_LAZY = {
    **{name: "tendonarm.model.params" for name in _PARAMS},
    "load_scenario": "tendonarm.config:load_system",
    "list_presets": "tendonarm.presets",
    "make": "tendonarm.presets",
    "register": "tendonarm.presets",
    "simulate": "tendonarm.sim",
    "SimulationResult": "tendonarm.sim",
    "simulate_batch": "tendonarm.sim.batch",
    "Controller": "tendonarm.control.controller",
    "Measurement": "tendonarm.control.controller",
    "Plant": "tendonarm.sim.steppable",
    "design_controller": "tendonarm.control.design",
    "ControllerDesign": "tendonarm.control.design",
    "RecursiveLeastSquares": "tendonarm.ident",
    "IdentificationResult": "tendonarm.ident",
    "fit_output_error": "tendonarm.ident",
    "fit_least_squares": "tendonarm.ident",
    "fit_recursive": "tendonarm.ident",
    "bartlett_test": "tendonarm.ident",
    "synthetic_contact_log": "tendonarm.ident",
    "load_log": "tendonarm.io.logs:read_log",
    "load_result": "tendonarm.sim.logged:load",
    "identify_contact": "tendonarm.ident",
    "ContactIdentification": "tendonarm.ident",
    "fit_hunt_crossley": "tendonarm.ident",
    "segment_contacts": "tendonarm.ident",
    "sweep": "tendonarm.sweeps",
}
# old name -> new name: still served, with a DeprecationWarning
_DEPRECATED = {"load": "load_result", "load_system": "load_scenario", "read_log": "load_log"}


def __getattr__(name: str):
    if name in _DEPRECATED:
        import warnings

        new = _DEPRECATED[name]
        warnings.warn(
            f"tendonarm.{name} is deprecated; use tendonarm.{new} (the same function)",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(__import__(__name__), new)
    if name in _LAZY:
        import importlib

        module, _, attr = _LAZY[name].partition(":")
        value = getattr(importlib.import_module(module), attr or name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'tendonarm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "LogFormatError",
    "NumericalError",
    "ParameterError",
    "TendonarmError",
    "__version__",
    *sorted(_LAZY),
]
