"""tendonarm: simulate, control and identify tendon-driven arms with non-linear springs.

The public API is curated here; subpackages mirror the architecture:
``model`` (parameters and the plant's pure functions), ``control`` (the
layered controller), ``ident`` (identification of the environment), ``sim``
(the compiled fixed-step simulator), ``analysis``, ``experiments``.
"""

from tendonarm._version import __version__
from tendonarm.config import load_system
from tendonarm.errors import LogFormatError, NumericalError, ParameterError, TendonarmError
from tendonarm.model.params import (
    ArmParams,
    ControllerParams,
    EnvironmentParams,
    HysteresisParams,
    MotorParams,
    ReferenceParams,
    SensorParams,
    SpringParams,
    SystemParams,
)
from tendonarm.presets import list_presets, make, register

# heavier parts (numba kernels, scipy) load on first use, so that the command line starts fast
_LAZY = {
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
    "identify_contact": "tendonarm.ident",
    "ContactIdentification": "tendonarm.ident",
    "fit_hunt_crossley": "tendonarm.ident",
    "segment_contacts": "tendonarm.ident",
    "read_log": "tendonarm.io.logs",
    "load": "tendonarm.sim.logged",
    "sweep": "tendonarm.sweeps",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'tendonarm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "ArmParams",
    "ControllerParams",
    "EnvironmentParams",
    "HysteresisParams",
    "LogFormatError",
    "MotorParams",
    "NumericalError",
    "ParameterError",
    "ReferenceParams",
    "SensorParams",
    "SpringParams",
    "SystemParams",
    "TendonarmError",
    "__version__",
    "list_presets",
    "load_system",
    "make",
    "register",
    *sorted(_LAZY),
]
