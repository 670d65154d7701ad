"""``tendonarm.load_result(DIR)``: a log folder opened lazily, as the object ``simulate`` returns.

:class:`LoggedResult` is a :class:`~tendonarm.sim.result.SimulationResult`
whose samples stay on disk: ``res["q"]`` reads only those columns,
:meth:`~LoggedResult.window` only the row groups that overlap the window,
:meth:`~LoggedResult.plot` draws from a min/max envelope built block by block
(the same picture in constant memory); ``res.data`` and
:meth:`~LoggedResult.to_pandas` read everything. The parameters come from
``log.json`` (or, without it, the Parquet file's own metadata).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tendonarm.errors import LogFormatError
from tendonarm.io.columnar import LogReader, log_file
from tendonarm.sim.result import SimulationResult

__all__ = ["LoggedResult", "load", "read_log_folder"]


class LoggedResult(SimulationResult):
    """A simulation log on disk (``log.parquet`` or ``log.csv`` with ``log.json``).

    Behaves as :class:`SimulationResult`; see the module docstring for what
    is read when. ``directory``, ``path`` and ``format`` name the files.
    """

    def __init__(self, directory: str | Path):
        from tendonarm.config import system_from_dict

        directory = Path(directory)
        path = log_file(directory)
        side_path = directory / "log.json"
        sidecar: dict[str, Any] = {}
        if side_path.is_file():
            try:
                sidecar = json.loads(side_path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise LogFormatError(f"{side_path} is not valid JSON: {exc}") from None
        set_ = object.__setattr__  # the dataclass is frozen
        set_(self, "directory", directory)
        set_(self, "path", path)
        set_(self, "format", "csv" if path.suffix == ".csv" else "parquet")
        set_(self, "_reader_", None)
        set_(self, "_sidecar", sidecar)
        set_(self, "_cache", {})
        # with log.json the file itself is opened only when samples are asked for
        units_of = sidecar.get("channels")
        scenario = sidecar.get("params")
        if units_of is None or scenario is None:
            meta = self._reader.metadata
            units_of = units_of or meta.get("units") or {}
            scenario = scenario or meta.get("scenario")
            names = self._reader.channels
        else:
            names = tuple(units_of)
        if scenario is None:
            raise LogFormatError(f"{directory} has no log.json and its log carries no scenario")
        missing = [c for c in names if c not in units_of]
        if missing:
            raise LogFormatError(f"{path}: no unit for the channel(s) {', '.join(missing[:5])}")
        set_(self, "channels", tuple(names))
        set_(self, "units", tuple(units_of[c] for c in names))
        set_(self, "params", system_from_dict(scenario))
        set_(self, "meta", dict(sidecar.get("meta", {})))

    @property
    def _reader(self) -> LogReader:
        if self._reader_ is None:
            reader = LogReader(self.path)
            if self._sidecar.get("channels") is not None and reader.channels != tuple(
                self._sidecar["channels"]
            ):
                raise LogFormatError(
                    f"{self.path}: its columns differ from the channels listed in log.json"
                )
            object.__setattr__(self, "_reader_", reader)
        return self._reader_

    # time and data are read on first use (properties take precedence over the dataclass fields)
    @property
    def time(self) -> np.ndarray:  # type: ignore[override]
        """Logged instants [s], shape (n_steps,)."""
        if "time" not in self._cache:
            self._cache["time"] = self._reader.columns(["time"])[:, 0]
        return self._cache["time"]

    @property
    def data(self) -> np.ndarray:  # type: ignore[override]
        """Every channel, shape (n_steps, n_channels), read from disk (float64)."""
        return self._reader.columns(self.channels)

    @property
    def n_steps(self) -> int:
        """Number of logged rows."""
        return int(self._reader.n_rows) if self._reader.n_rows is not None else self.time.size

    def __getitem__(self, name: str) -> np.ndarray:
        """A channel (n_steps,) or a numbered group (n_steps, n), read from disk."""
        cols = self._columns(name)
        names = [self.channels[i] for i in cols]
        block = self._reader.columns(names)
        if len(cols) == 1 and names[0] == name:
            return block[:, 0]
        return block

    def window(self, t0: float, t1: float | None = None) -> SimulationResult:
        """The rows with ``t0 <= time < t1``, in memory (reads only the overlapping row groups)."""
        t, d = self._reader.window(t0, t1)
        return SimulationResult(t, d, self.channels, self.units, self.params, dict(self.meta))

    def to_pandas(self):
        """A ``pandas.DataFrame`` indexed by ``time`` [s] (reads the whole log)."""
        return SimulationResult.to_pandas(self.load_all())

    def load_all(self) -> SimulationResult:
        """The whole log in memory as a plain :class:`SimulationResult`."""
        return SimulationResult(
            self.time, self.data, self.channels, self.units, self.params, dict(self.meta)
        )

    def sidecar(self) -> dict[str, Any]:
        """The folder's ``log.json`` as written (or built from the log's metadata)."""
        return self._sidecar or super().sidecar()

    def envelope(self, points: int | None = None) -> SimulationResult:
        """A min/max envelope of every channel (:mod:`tendonarm.sim.envelope`), in memory."""
        from tendonarm.sim.envelope import DEFAULT_POINTS, Envelope

        env = Envelope(self.n_steps, len(self.channels), points or DEFAULT_POINTS)
        for t, d in self._reader.blocks():
            env.add(t, d)
        t, d = env.result()
        meta = {**self.meta, "envelope_bucket": env.bucket}
        return SimulationResult(t, d, self.channels, self.units, self.params, meta)

    def plot(self, fig=None):
        """The overview figure, drawn from the envelope (constant cost); returns the Figure."""
        return self.envelope().plot(fig=fig)

    def save(self, directory: str | Path, *, figures: bool = True) -> Path:
        """Write the log as CSV into another folder (see :meth:`SimulationResult.save`)."""
        return self.load_all().save(directory, figures=figures)

    def __repr__(self) -> str:
        return (
            f"LoggedResult({str(self.path)!r}, {self.n_steps} rows, {len(self.channels)} channels)"
        )


def load(directory: str | Path) -> LoggedResult:
    """Open a log folder written by ``tendonarm simulate`` (Parquet or CSV), lazily.

    Parameters
    ----------
    directory : str or Path
        The folder holding ``log.parquet`` or ``log.csv`` (and ``log.json``).

    Returns
    -------
    LoggedResult
        A :class:`~tendonarm.sim.result.SimulationResult`: ``res.time``,
        ``res["q_meas_1"]``, ``res.window(t0, t1)``, ``res.to_pandas()``,
        ``res.plot()``, ``res.sidecar()``.

    Raises
    ------
    LogFormatError
        The folder holds no log, or its files are unreadable.

    See Also
    --------
    tendonarm.SimulationResult : The result of a run in memory.
    tendonarm.read_log : A measured CSV log.
    """
    return LoggedResult(directory)


def read_log_folder(
    directory: str | Path,
    time: str = "time",
    angle: str = "q_meas_1",
    torque: str = "tau_ext_meas_1",
    *,
    degrees: bool = False,
    resample: bool = False,
    rtol: float | None = None,
):
    """An identification :class:`~tendonarm.io.logs.Log` from a folder ``simulate`` wrote.

    Reads only the three columns (Parquet or CSV) and checks them as
    :func:`~tendonarm.io.logs.read_log` checks a CSV file: finite, enough
    samples, uniform sampling (or ``resample``), angle and torque not constant.

    Parameters
    ----------
    directory : str or Path
    time, angle, torque : str
        Channel names: time [s], the measured joint angle [rad] and the measured
        external torque [Nm] (default joint 1's).
    degrees, resample, rtol
        As in :func:`~tendonarm.io.logs.read_log`.

    Raises
    ------
    LogFormatError
        One line naming the problem and what to do.
    """
    from tendonarm.io.logs import MIN_SAMPLES, SAMPLING_RTOL, Log, uniform_excited_signals

    res = load(directory)
    for role, name in (("angle", angle), ("torque", torque)):
        if name not in res.channels:
            shown = ", ".join(c for c in res.channels if c.startswith(("q", "tau")))
            raise LogFormatError(
                f"{res.path}: channel {name!r} ({role}) not found; choose one of {shown} "
                f"with --{role}"
            )
    if time != "time":
        raise LogFormatError(f"{res.path}: the time column of a simulate log is 'time'")
    block = res._reader.columns(["time", angle, torque])
    t, q, tau = block[:, 0], block[:, 1], block[:, 2]
    bad = ~np.isfinite(block).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise LogFormatError(f"{res.path}: row {i + 1} holds NaN or inf; the run diverged there")
    if t.size < MIN_SAMPLES:
        raise LogFormatError(
            f"{res.path} has only {t.size} samples; at least {MIN_SAMPLES} are needed"
        )
    t, q, tau, resampled = uniform_excited_signals(
        t, q, tau, res.path, (angle, torque), degrees=degrees, resample=resample,
        rtol=SAMPLING_RTOL if rtol is None else rtol, kind="channel",
    )  # fmt: skip
    return Log(
        t=t,
        q=q,
        tau=tau,
        path=res.path,
        columns=(time, angle, torque),
        header=("time", *res.channels),
        resampled=resampled,
        n_raw=int(block.shape[0]),
    )
