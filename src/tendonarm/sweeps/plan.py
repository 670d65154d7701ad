"""What a sweep runs: the grid of scenarios, each run's key, and the row it becomes.

A sweep is the Cartesian product of its grid (dotted parameter names, each with
a list of values) times its seeds. Every run is identified by a hash of its
complete parameters, the package version and the kernels' source hash
(:func:`run_id`), so a rerun recognises what is done whatever order or grid
produced it, and never takes a row another version of the code computed.
:func:`row_of_batch` turns the summaries
:func:`~tendonarm.sim.batch.simulate_batch` computes into result rows, and
:func:`row_of_result` computes the same row from a full
:class:`~tendonarm.sim.result.SimulationResult` (the two agree to rounding).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.errors import ParameterError
from tendonarm.model.params import SystemParams

__all__ = [
    "METRICS",
    "Run",
    "code_version",
    "parse_grid",
    "plan_runs",
    "row_of_batch",
    "row_of_result",
    "run_id",
]

#: the measured columns of a result row, with their units
METRICS = {
    "diverged": "-",
    "rms_q_error": "rad",
    "max_abs_tau_m": "Nm",
    "infeasible": "-",
    "Ke_hat_final": "env",
    "De_hat_final": "env",
}


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its key, its grid values and its seed."""

    run_id: str
    values: tuple[tuple[str, Any], ...]
    seed: int

    def params(self, base: SystemParams, duration: float | None = None) -> SystemParams:
        """The run's parameters: ``base`` with the grid values, the seed and the duration."""
        p = base.with_changes(**dict(self.values)).replace(seed=self.seed)
        return p if duration is None else p.replace(duration=float(duration))


def code_version() -> dict[str, str]:
    """What computed a row besides its parameters: the package version and the kernels' hash.

    Returns
    -------
    dict
        ``{"tendonarm_version": tendonarm.__version__, "kernel_hash": ...}``,
        the hash of the compiled kernels' sources that also names their cache
        (:func:`tendonarm._jit.source_hash`).
    """
    import tendonarm
    from tendonarm._jit import source_hash

    return {"tendonarm_version": tendonarm.__version__, "kernel_hash": source_hash()}


def run_id(params: SystemParams) -> str:
    """A key of the run: a hash of every parameter and of :func:`code_version`.

    The seed and the duration are parameters; the version and the kernels'
    hash make a rerun after an upgrade, or after a change of a kernel,
    simulate every run again instead of returning rows the old code computed.

    Parameters
    ----------
    params : SystemParams
        The run's complete parameters.

    Returns
    -------
    str
        20 hex digits.
    """
    text = json.dumps({"params": params.to_dict(), **code_version()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _current(base: SystemParams, key: str) -> Any:
    obj: Any = base
    for part in key.split("."):
        if not hasattr(obj, "__dataclass_fields__") or part not in obj.__dataclass_fields__:
            raise ParameterError(
                f"--grid: {key!r} is not a parameter (use dotted names such as environment.Ke "
                "or controller.env_compensation)"
            )
        obj = getattr(obj, part)
    return obj


def _convert(key: str, old: Any, text: Any) -> Any:
    if not isinstance(text, str):
        value = text
    elif isinstance(old, bool):
        low = text.strip().lower()
        if low not in ("true", "false", "1", "0"):
            raise ParameterError(f"--grid {key}: {text!r} is not true or false")
        value = low in ("true", "1")
    elif isinstance(old, int | float):
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"--grid {key}: {text!r} is not a number") from None
        if isinstance(old, int):
            if not value.is_integer():
                raise ParameterError(f"--grid {key}: {text!r} is not an integer")
            value = int(value)
    elif isinstance(old, str):
        value = text.strip()
    else:
        raise ParameterError(
            f"--grid {key}: only numbers, true/false and names can be swept (it holds "
            f"{type(old).__name__})"
        )
    if isinstance(old, float) and isinstance(value, int | float) and not isinstance(value, bool):
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"--grid {key}: {text!r} is not finite")
    return value


def parse_grid(base: SystemParams, grid: dict[str, Any] | list[str]) -> dict[str, list]:
    """Validate a grid: ``{"environment.Ke": [1, 2]}`` or ``["environment.Ke=1,2", ...]``.

    Values are converted to the type of the parameter they replace.

    Raises
    ------
    ParameterError
        An unknown key, a repeated key, the seed (use ``seeds``), an empty list
        or a value of the wrong kind.
    """
    if isinstance(grid, list | tuple):
        parsed: dict[str, Any] = {}
        for item in grid:
            key, sep, values = str(item).partition("=")
            key = key.strip()
            if not sep or not key or not values.strip():
                raise ParameterError(
                    f"--grid {item!r}: expected KEY=V1,V2,... such as environment.Ke=2,4,8"
                )
            if key in parsed:
                raise ParameterError(f"--grid {key} is given twice; list all its values once")
            parsed[key] = [v for v in values.split(",") if v.strip()]
        grid = parsed
    if not grid:
        raise ParameterError("a sweep needs at least one --grid KEY=V1,V2,...")
    out: dict[str, list] = {}
    for key, values in grid.items():
        if key == "seed":
            raise ParameterError("seed is not a grid key; use --seeds N")
        old = _current(base, key)
        if (
            key.startswith("environment.")
            and key != "environment.kind"
            and base.environment.kind == "none"
            and "environment.kind" not in grid
        ):
            raise ParameterError(
                f"--grid {key} has no effect: the scenario touches no environment "
                "(environment.kind = 'none')"
            )
        values = list(values) if isinstance(values, list | tuple | np.ndarray) else [values]
        if not values:
            raise ParameterError(f"--grid {key} has no values")
        conv = [_convert(key, old, v) for v in values]
        if len(set(map(repr, conv))) != len(conv):
            raise ParameterError(f"--grid {key} repeats a value: {values}")
        out[key] = conv
    return out


def plan_runs(
    base: SystemParams, grid: dict[str, list], seeds: int = 1, duration: float | None = None
) -> list[Run]:
    """Every run of the grid times ``seeds`` seeds (``base.seed``, ``base.seed + 1`` ...).

    Raises
    ------
    ParameterError
        A combination the parameters refuse (the message names the run).
    """
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ParameterError(f"--seeds must be a positive integer, got {seeds!r}")
    keys = list(grid)
    runs = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        values = tuple(zip(keys, combo, strict=True))
        for s in range(seeds):
            seed = base.seed + s
            try:
                p = Run("", values, seed).params(base, duration)
            except (TypeError, ValueError) as exc:
                shown = ", ".join(f"{k}={v}" for k, v in values)
                raise ParameterError(f"sweep run {shown}: {exc}") from None
            runs.append(Run(run_id(p), values, seed))
    return runs


def _row(run: Run, **metrics: Any) -> dict[str, Any]:
    return {
        "run_id": run.run_id,
        **dict(run.values),
        "seed": run.seed,
        **metrics,
        **code_version(),
    }


def row_of_batch(run: Run, res, i: int) -> dict[str, Any]:
    """The result row of run ``i`` of a :class:`~tendonarm.sim.batch.BatchResult`."""
    M = res.params[i].n_tendons
    lo = np.array([res.stat(f"tau_m_{k + 1}", "min")[i] for k in range(M)])
    hi = np.array([res.stat(f"tau_m_{k + 1}", "max")[i] for k in range(M)])
    return _row(
        run,
        diverged=bool(res.failed[i]),
        rms_q_error=float(np.sqrt(np.mean(res.tracking_rms[i] ** 2))),
        max_abs_tau_m=float(np.max(np.maximum(np.abs(lo), np.abs(hi)))),
        infeasible=int(res.n_infeasible[i]),
        Ke_hat_final=float(res.stat("Ke_hat", "final")[i]),
        De_hat_final=float(res.stat("De_hat", "final")[i]),
        error=res.errors[i],
    )


def row_of_result(run: Run, res) -> dict[str, Any]:
    """The result row computed from a full log (:func:`~tendonarm.sim.simulate`'s result)."""
    e = np.atleast_2d(res["q"].T).T - np.atleast_2d(res["q_ref"].T).T
    return _row(
        run,
        diverged=False,
        rms_q_error=float(np.sqrt(np.mean(e**2))),
        max_abs_tau_m=float(np.max(np.abs(res["tau_m"]))),
        infeasible=int(res.meta["n_infeasible"]),
        Ke_hat_final=float(res["Ke_hat"][-1]),
        De_hat_final=float(res["De_hat"][-1]),
        error="",
    )
