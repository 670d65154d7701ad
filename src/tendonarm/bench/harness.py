"""The benchmark harness: figures with their baselines, repeats, subprocess probes, the report.

Every measured number is a :class:`Figure`: a value with its unit, the
statistic it is (``"min of 5"``, ``"median of 3"``), whether higher or lower
is better, the issue's target, and the :class:`Baseline` figures it is
compared with in the same run. The ratio printed beside a baseline is always
a *speed-up*: how many times faster tendonarm is (``value / baseline`` for
rates, ``baseline / value`` for times), so above 1 means faster.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Baseline",
    "BenchReport",
    "Figure",
    "format_value",
    "package_snapshot",
    "repeat",
    "run_probe",
    "summarize",
]


@dataclass(frozen=True)
class Baseline:
    """A figure of another implementation of the same work, measured in the same run.

    Attributes
    ----------
    name : str
        Key in the JSON ``baselines`` object, unique over the report.
    value : float or None
        In the unit of the figure it belongs to; None when unavailable.
    label : str
        What it is, for the text report.
    note : str
        How it was measured (scaled from a shorter run, which integrator ...),
        or why it is unavailable ("not installed").
    """

    name: str
    value: float | None
    label: str
    note: str = ""

    @property
    def available(self) -> bool:
        """Whether the baseline was measured."""
        return self.value is not None and math.isfinite(self.value) and self.value > 0


@dataclass(frozen=True)
class Figure:
    """One measured number of tendonarm.

    Attributes
    ----------
    name : str
        Key in the JSON object (``closed_loop_realtime_factor`` ...).
    value : float
    unit : str
    label : str
        What was measured, for the text report.
    statistic : str
        Which statistic of how many repeats (``"min of 5"``).
    higher_is_better : bool
        True for rates (real-time factor), False for times.
    target : float or None
        The issue's target in the same unit.
    baselines : tuple of Baseline
    note : str
    """

    name: str
    value: float
    unit: str
    label: str
    statistic: str
    higher_is_better: bool = False
    target: float | None = None
    baselines: tuple[Baseline, ...] = ()
    note: str = ""

    def speedup(self, baseline: Baseline) -> float | None:
        """How many times faster than ``baseline`` (None if it is unavailable)."""
        if not baseline.available or not self.value > 0:
            return None
        return (
            self.value / baseline.value if self.higher_is_better else baseline.value / self.value
        )

    @property
    def meets_target(self) -> bool | None:
        """Whether the target is met (None without a target)."""
        if self.target is None:
            return None
        return self.value >= self.target if self.higher_is_better else self.value <= self.target

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Figure:
        """Inverse of :meth:`to_dict` (derived entries are ignored)."""
        return cls(
            name=d["name"],
            value=d["value"],
            unit=d["unit"],
            label=d["label"],
            statistic=d["statistic"],
            higher_is_better=d["higher_is_better"],
            target=d["target"],
            baselines=tuple(
                Baseline(b["name"], b["value"], b["label"], b["note"]) for b in d["baselines"]
            ),
            note=d["note"],
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the figure and its baselines."""
        return {
            "name": self.name,
            "value": self.value,
            "unit": self.unit,
            "label": self.label,
            "statistic": self.statistic,
            "higher_is_better": self.higher_is_better,
            "target": self.target,
            "meets_target": self.meets_target,
            "note": self.note,
            "baselines": [
                {
                    "name": b.name,
                    "value": b.value,
                    "label": b.label,
                    "note": b.note,
                    "speedup": self.speedup(b),
                }
                for b in self.baselines
            ],
        }


def repeat(fn: Callable[[], Any], repeats: int, *, warmup: int = 1) -> list[float]:
    """Wall times [s] of ``repeats`` calls of ``fn`` after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def interleaved(fns: list[Callable[[], Any]], repeats: int) -> list[list[float]]:
    """Wall times [s] of each of ``fns``, called in turn ``repeats`` times after one warm-up each.

    Alternating the calls exposes all of them to the same load, so that the
    minimum of each compares with the others' (a neighbour's burst slows one
    repeat of each, not all the repeats of one).
    """
    for fn in fns:
        fn()
    out: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, times in zip(fns, out, strict=True):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return out


def summarize(times: list[float], how: str = "min") -> tuple[float, str]:
    """``(value, "min of n")`` or the median; the minimum is the least disturbed by other load."""
    if how == "min":
        return min(times), f"min of {len(times)}"
    return statistics.median(times), f"median of {len(times)}"


@contextlib.contextmanager
def package_snapshot() -> Iterator[dict[str, str]]:
    """A frozen copy of the tendonarm sources and an empty kernel cache for subprocesses.

    Yields the environment variables (``PYTHONPATH`` first on the path,
    ``NUMBA_CACHE_DIR``) under which a subprocess imports the copy. The
    kernel cache is keyed by a hash of the package's sources
    (:func:`tendonarm._jit.cache_dir`), so measuring "cold" and then "cached"
    on the live tree is wrong whenever a file changes in between (an editor,
    another process); on the copy both runs see the same sources. The copy is
    byte-compiled, as an installed package is. Both folders are removed
    afterwards.
    """
    import tendonarm

    src = os.path.dirname(os.path.abspath(tendonarm.__file__))
    with tempfile.TemporaryDirectory(prefix="tendonarm-bench-snapshot-") as tmp:
        shutil.copytree(
            src,
            os.path.join(tmp, "src", "tendonarm"),
            ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.pyc"),
        )
        path = os.path.join(tmp, "src")
        # byte-compile the copy as an install does (pip writes .pyc files), so that start-up
        # is measured as users see it even where PYTHONDONTWRITEBYTECODE is set
        import compileall

        compileall.compile_dir(os.path.join(path, "tendonarm"), quiet=1)
        old = os.environ.get("PYTHONPATH")
        yield {
            "PYTHONPATH": path + (os.pathsep + old if old else ""),
            "NUMBA_CACHE_DIR": os.path.join(tmp, "numba-cache"),
        }


def run_probe(
    task: str,
    *args: str,
    env: dict[str, str] | None = None,
    timeout: float = 3600.0,
    stream_stderr: bool = False,
) -> dict[str, Any]:
    """Run ``python -m tendonarm.bench.probe TASK ARGS`` in a fresh interpreter; its JSON output.

    Parameters
    ----------
    task : str
        A task of :mod:`tendonarm.bench.probe`.
    env : dict, optional
        Extra environment variables (``NUMBA_CACHE_DIR``, ``NUMBA_DISABLE_JIT``).
    timeout : float
        [s]
    stream_stderr : bool
        Pass the probe's stderr (its progress) through instead of capturing it.

    Returns
    -------
    dict
        The probe's JSON, plus ``"process_wall_s"``: the wall time of the
        whole subprocess, interpreter start-up included.
    """
    full_env = dict(os.environ)
    full_env.update(env or {})
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "tendonarm.bench.probe", task, *args],
        stdout=subprocess.PIPE,
        stderr=None if stream_stderr else subprocess.PIPE,
        text=True,
        env=full_env,
        timeout=timeout,
        check=False,
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout or "see its output above").strip().splitlines()[-3:]
        raise RuntimeError(f"benchmark probe {task!r} failed: {' | '.join(tail)}")
    lines = [ln for ln in proc.stdout.strip().splitlines() if ln.startswith("{")]
    out = json.loads(lines[-1])
    out["process_wall_s"] = wall
    return out


def format_value(v: float | None, unit: str) -> str:
    """``1234.5 -> "1235"``, ``0.01234 -> "0.0123"``: three significant digits, then the unit."""
    if v is None or not math.isfinite(v):
        return "n/a"
    a = abs(v)
    if a >= 100:
        s = f"{v:,.0f}"
    elif a >= 1:
        s = f"{v:.3g}" if a < 10 else f"{v:.1f}"
    else:
        s = f"{v:.3g}"
    return f"{s} {unit}".strip()


def _machine() -> dict[str, Any]:
    import numba
    import numpy

    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cores = os.cpu_count() or 1
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:  # pragma: no cover - not on Linux
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover
        load = None
    return {
        "cpu": cpu,
        "cores": cores,
        "load_average_1min": load,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "platform": platform.platform(),
    }


@dataclass
class BenchReport:
    """Every figure of one ``tendonarm bench`` run.

    Attributes
    ----------
    figures : list of Figure
    quick : bool
        Fewer repeats and smaller problems, scaled to the same measures.
    machine : dict
    notes : list of str
    wall_s : float
        How long the whole benchmark took [s].
    """

    figures: list[Figure] = field(default_factory=list)
    quick: bool = False
    machine: dict[str, Any] = field(default_factory=_machine)
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def add(self, *figures: Figure) -> None:
        """Append figures."""
        self.figures.extend(figures)

    def __getitem__(self, name: str) -> Figure:
        for f in self.figures:
            if f.name == name:
                return f
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """One JSON object: every figure by name, ``baselines`` {name: value}, then the details."""
        out: dict[str, Any] = {f.name: f.value for f in self.figures}
        out["baselines"] = {b.name: b.value for f in self.figures for b in f.baselines}
        out["speedups"] = {
            f"{f.name}/{b.name}": f.speedup(b) for f in self.figures for b in f.baselines
        }
        out["unavailable"] = {
            b.name: b.note for f in self.figures for b in f.baselines if not b.available
        }
        out["quick"] = self.quick
        out["figures"] = [f.to_dict() for f in self.figures]
        out["machine"] = self.machine
        out["notes"] = list(self.notes)
        out["wall_s"] = self.wall_s
        return out

    def to_json(self) -> str:
        """:meth:`to_dict` as indented JSON."""
        return json.dumps(self.to_dict(), indent=2)

    def format_text(self) -> str:
        """The human-readable report: each figure, its target, each baseline and the speed-up."""
        m = self.machine
        lines = [
            f"tendonarm bench{' --quick' if self.quick else ''}: {m['cpu']}, {m['cores']} cores, "
            f"Python {m['python']}, numba {m['numba']}",
        ]
        if self.quick:
            lines.append(
                "QUICK mode: fewer repeats and smaller problems, scaled to the same measures "
                "(noisier than a full run)"
            )
        if m.get("load_average_1min") is not None:
            lines.append(f"load average at the start: {m['load_average_1min']:.2f}")
        for f in self.figures:
            lines.append("")
            tgt = ""
            if f.target is not None:
                rel = ">=" if f.higher_is_better else "<="
                verdict = "met" if f.meets_target else "NOT met"
                tgt = f"  [target {rel} {format_value(f.target, f.unit)}: {verdict}]"
            lines.append(f"{f.label}: {format_value(f.value, f.unit)} ({f.statistic}){tgt}")
            if f.note:
                lines.append(f"    {f.note}")
            for b in f.baselines:
                if b.available:
                    s = f.speedup(b)
                    ratio = f"{s:.3g}x faster" if s >= 1 else f"{1 / s:.3g}x slower"
                    lines.append(
                        f"    vs {b.label}: {format_value(b.value, f.unit)} -> tendonarm {ratio}"
                        + (f"  ({b.note})" if b.note else "")
                    )
                else:
                    lines.append(f"    vs {b.label}: {b.note or 'unavailable'}")
        for n in self.notes:
            lines.append("")
            lines.append(f"note: {n}")
        lines.append("")
        lines.append(f"benchmark wall time {self.wall_s:.1f} s")
        return "\n".join(lines)
