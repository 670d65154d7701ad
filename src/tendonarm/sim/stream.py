"""Simulate straight to a log folder: chunks go to disk as they are simulated.

:func:`simulate_to` runs :func:`~tendonarm.sim.simulate` with a
:class:`LogSink`: the compiled loop fills one chunk-long buffer, the sink adds
the derived channels (elongations, stiffness), keeps every ``log_every``-th
row and the chosen channel groups, appends them to ``log.parquet`` (a row
group per chunk) or ``log.csv``, and feeds a min/max
:class:`~tendonarm.sim.envelope.Envelope` from which the figures are drawn.
Memory therefore does not depend on the duration (only the loop's inputs,
sensor noise and excitation, 16 bytes per period and joint, are drawn up
front as before, so that a streamed run equals an in-memory one).

The folder is assembled beside its target and swapped in only when complete
(:func:`~tendonarm.io.atomic.atomic_dir`): an interrupted or diverged run
leaves the previous output as it was.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from tendonarm.errors import ParameterError
from tendonarm.io.atomic import atomic_dir, write_text_atomic
from tendonarm.io.columnar import FORMATS, PRECISIONS, LogWriter
from tendonarm.model.params import SystemParams
from tendonarm.sim.envelope import Envelope

__all__ = ["LogSink", "select_channels", "simulate_to", "write_run_folder"]

#: control periods per chunk of a streamed run (a Parquet row group of up to this many rows)
CHUNK_PERIODS = 8192


def select_channels(channels: tuple[str, ...], groups: list[str] | None) -> list[int]:
    """Indices of the channels in ``groups`` (``q`` selects q_1, q_2 ...; ``Ke`` itself).

    Raises
    ------
    ParameterError
        Naming an unknown group and listing the known ones.
    """
    if groups is None:
        return list(range(len(channels)))
    out: list[int] = []
    for g in groups:
        pat = re.compile(rf"{re.escape(g)}(_\d+)?")
        hits = [i for i, c in enumerate(channels) if pat.fullmatch(c)]
        if not hits:
            known = []
            for c in channels:
                head, _, tail = c.rpartition("_")
                name = head if tail.isdigit() and head else c
                if name not in known:
                    known.append(name)
            raise ParameterError(f"--channels: no channel group {g!r}; groups: {', '.join(known)}")
        out += [i for i in hits if i not in out]
    return sorted(out)


def _channel_groups(p_ch, c_ch) -> dict[str, tuple[int, list[int] | int]]:
    """Name -> (0 plant log / 1 controller log, column): a channel's column (an int) or a
    numbered group's columns (a list), as :meth:`SimulationResult.__getitem__` resolves them."""
    exact: dict[str, tuple[int, int]] = {}
    groups: dict[str, tuple[int, list[int]]] = {}
    for which, channels in enumerate((p_ch, c_ch)):
        for i, (name, _) in enumerate(channels):
            exact[name] = (which, i)
            head, _, tail = name.rpartition("_")
            if head and tail.isdigit():
                groups.setdefault(head, (which, []))[1].append(i)
    return {**groups, **exact}  # a channel's own name wins, as in SimulationResult


class _ChunkView:
    """One chunk of the loop's logs, read as :class:`RunNotes` reads a SimulationResult."""

    def __init__(self, time, plog, clog, groups):
        self.time = time
        self._logs = (plog, clog)
        self._groups = groups

    def __getitem__(self, name: str) -> np.ndarray:
        which, cols = self._groups[name]
        return self._logs[which][:, cols]


class LogSink:
    """Receives the loop's chunks (see ``simulate(sink=...)``) and streams them to a folder.

    Parameters
    ----------
    params : SystemParams
        The run (duration applied).
    folder : Path
        Where ``log.*`` and ``log.json`` go (the temporary folder of an atomic write).
    fmt : {"parquet", "csv"}
    log_every : int
        Keep every ``log_every``-th control period (periods 0, n, 2n ...).
    channels : list of str, optional
        Channel groups to log; default all.
    precision : {"single", "double"}
        Parquet storage of the channels.
    envelope : bool
        Keep a min/max envelope of every channel for the figures.
    extra_channels : sequence of (str, str), optional
        ``(name, unit)`` of columns the caller appends to the controller's log
        (a rig run's timing channels); ``clog`` then carries them last.
    """

    def __init__(
        self,
        params: SystemParams,
        folder: Path,
        fmt: str = "parquet",
        log_every: int = 1,
        channels: list[str] | None = None,
        precision: str = "single",
        envelope: bool = True,
        extra_channels=(),
    ):
        self.params = params
        self.extra_channels = list(extra_channels)
        self.folder = Path(folder)
        self.fmt = fmt
        self.log_every = log_every
        self.groups = channels
        self.precision = precision
        self.want_envelope = envelope
        self.envelope: Envelope | None = None
        self.writer: LogWriter | None = None
        self.names: tuple[str, ...] = ()
        self.units: tuple[str, ...] = ()
        self.keep: list[int] = []
        self._ch = None
        from tendonarm.control.force_report import RunNotes
        from tendonarm.sim.online_estimate import OnlineJudge

        self.run_notes = RunNotes(params)  # the notes of the whole run, not of the kept rows
        self.online = OnlineJudge(params)  # the on-line estimate judged over the whole run

    def _open(self, p_ch, c_ch) -> None:
        from tendonarm.sim.simulator import with_derived_channels

        self._groups = _channel_groups(p_ch, c_ch)
        probe_p = np.zeros((1, len(p_ch)))
        probe_c = np.zeros((1, len(c_ch)))
        _, ch = with_derived_channels(self.params, probe_p, probe_c, p_ch, c_ch)
        self.names = tuple(c for c, _ in ch)
        self.units = tuple(u for _, u in ch)
        self.keep = select_channels(self.names, self.groups)
        n_rows = -(-self.params.n_steps // self.log_every)
        if self.want_envelope:
            self.envelope = Envelope(n_rows, len(self.names))
        self.writer = LogWriter(
            self.folder / FORMATS[self.fmt],
            [self.names[i] for i in self.keep],
            [self.units[i] for i in self.keep],
            self.params.to_dict(),
            self.precision,
        )

    def __call__(self, k0: int, plog: np.ndarray, clog: np.ndarray) -> None:
        from tendonarm.control.stack import controller_channels
        from tendonarm.sim.simulator import plant_channels, with_derived_channels

        p = self.params
        if self.writer is None:
            c_ch = controller_channels(p.n_joints, p.n_tendons) + self.extra_channels
            self._ch = (plant_channels(p), c_ch)
            self._open(*self._ch)
        self._add_to_notes(k0, plog, clog)
        first = (-k0) % self.log_every
        rows = slice(first, None, self.log_every)
        data, _ = with_derived_channels(p, plog[rows], clog[rows], *self._ch)
        t = (k0 + first + self.log_every * np.arange(data.shape[0])) * p.controller.T
        self.writer.write(t, data if len(self.keep) == data.shape[1] else data[:, self.keep])
        if self.envelope is not None:
            self.envelope.add(t, data)

    def _add_to_notes(self, k0: int, plog: np.ndarray, clog: np.ndarray) -> None:
        # the loop's own buffers, read in place (a copy of every chunk cost ~5 % of the loop)
        t = (k0 + np.arange(plog.shape[0])) * self.params.controller.T
        view = _ChunkView(t, plog, clog, self._groups)
        self.run_notes.add(view)
        self.online.add(view)

    def close(self) -> None:
        """Close the log file (also after an interrupt)."""
        if self.writer is not None:
            self.writer.close()

    def finish(self, meta: dict):
        """Close the log, write ``log.json``; return the envelope as a SimulationResult."""
        if self.writer is None:  # a run of zero chunks cannot happen (n_steps >= 1)
            raise ParameterError("nothing was simulated")
        self.close()
        from tendonarm._jit import is_compiled

        self.meta = {
            **meta,
            "compiled": is_compiled(),
            "log_every": self.log_every,
            "logged_rows": self.writer.rows,
            "format": self.fmt,
            "notes": [] if meta.get("open_loop") else self.run_notes.notes(),
            "online_estimate": None if meta.get("open_loop") else self.online.result(),
        }
        if self.fmt == "parquet":
            self.meta["precision"] = self.precision
        return self.figure_result()

    def figure_result(self):
        """The envelope of every channel as a :class:`SimulationResult` (for the figures).

        Without an envelope (``envelope=False``) it holds no samples.
        """
        from tendonarm.sim.result import SimulationResult

        if self.envelope is None:  # no figures: a result without samples
            t, d = np.zeros(0), np.zeros((0, len(self.names)))
        else:
            t, d = self.envelope.result()
        return SimulationResult(
            time=t,
            data=d,
            channels=self.names,
            units=self.units,
            params=self.params,
            meta={**self.meta, "envelope_bucket": self.envelope.bucket if self.envelope else 0},
        )


def simulate_to(
    params: SystemParams,
    directory: str | Path,
    *,
    fmt: str = "parquet",
    log_every: int = 1,
    channels: list[str] | None = None,
    precision: str | None = None,
    figures: bool = True,
    progress: bool = False,
    rng=None,
):
    """Simulate ``params`` and write its folder: ``log.parquet`` (or ``log.csv``), ``log.json``,
    ``figures/*.png``, with memory independent of the duration.

    Parameters
    ----------
    params : SystemParams
    directory : str or Path
        The output folder; replaced as a whole only once complete.
    fmt : {"parquet", "csv"}
    log_every : int
        Log every ``log_every``-th control period.
    channels : list of str, optional
        Channel groups to log (``["q", "f", "tau_ext"]``); default all. The
        figures always show every channel they need.
    precision : {"single", "double"}, optional
        Parquet storage of the channels (default ``"single"``, float32); CSV
        always has 15 significant digits.
    figures : bool
    progress : bool
    rng : int or numpy.random.Generator, optional
        As in :func:`~tendonarm.sim.simulate`.

    Returns
    -------
    SimulationResult
        The written log, opened lazily (:func:`tendonarm.load_result`).
    """
    from tendonarm.sim.simulator import simulate

    return write_run_folder(
        params,
        directory,
        lambda sink: simulate(
            params,
            progress=progress,
            rng=rng,
            sink=sink,
            chunk_seconds=CHUNK_PERIODS * params.controller.T,
        ),
        fmt=fmt,
        log_every=log_every,
        channels=channels,
        precision=precision,
        figures=figures,
    )


def write_run_folder(
    params: SystemParams,
    directory: str | Path,
    run,
    *,
    fmt: str = "parquet",
    log_every: int = 1,
    channels: list[str] | None = None,
    precision: str | None = None,
    figures: bool = True,
    extra_channels=(),
):
    """Write the folder of a run that streams its log into a :class:`LogSink`.

    ``tendonarm simulate`` and ``tendonarm rig run`` write their folders
    through it: ``log.parquet`` (or ``log.csv``), ``log.json``,
    ``figures/*.png``, swapped in only once complete.

    Parameters
    ----------
    params : SystemParams
        The run (its duration is the log's).
    directory : str or Path
        The output folder.
    run : callable
        ``run(sink)`` feeds the sink its chunks and returns ``sink.finish(meta)``.
    fmt, log_every, channels, precision, figures
        As in :func:`simulate_to`.
    extra_channels : sequence of (str, str)
        Columns appended to the controller's log (see :class:`LogSink`).

    Returns
    -------
    LoggedResult
        The written log, opened lazily.

    Raises
    ------
    ParameterError
        A bad format, precision or ``log_every``; nothing is written.
    """
    from tendonarm.sim.logged import load

    if fmt not in FORMATS:
        raise ParameterError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if precision is not None and fmt != "parquet":
        raise ParameterError("--precision applies to Parquet logs only; CSV has 15 digits")
    precision = precision or "single"
    if precision not in PRECISIONS:
        raise ParameterError(f"precision must be 'single' or 'double', got {precision!r}")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ParameterError(f"--log-every must be a positive integer, got {log_every!r}")
    if log_every > params.n_steps:
        raise ParameterError(
            f"--log-every {log_every} exceeds the {params.n_steps} control periods of the run"
        )
    directory = Path(directory)
    with atomic_dir(directory) as tmp:
        sink = LogSink(params, tmp, fmt, log_every, channels, precision, figures, extra_channels)
        try:
            env = run(sink)
        finally:
            sink.close()
        sidecar = _sidecar(params, sink)
        write_text_atomic(tmp / "log.json", json.dumps(sidecar, indent=2) + "\n")
        if figures:
            _release_free_memory()  # before matplotlib loads: it needs 30 MB of its own
            from tendonarm.plotting import save_simulation_figures

            save_simulation_figures(env, tmp / "figures")
    return load(directory)


def _release_free_memory() -> None:
    """Hand the loop's freed chunk buffers back to the system before the figures are drawn.

    glibc keeps freed blocks of a few MB in the heap for reuse (its mmap threshold
    grows with the blocks freed); ``malloc_trim`` returns them, so the figures start
    from the memory the process needs, not the loop's high-water mark.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        ctypes.CDLL(name).malloc_trim(0)
    except (OSError, AttributeError, TypeError):  # not glibc: nothing to trim
        pass


def _sidecar(params: SystemParams, sink: LogSink) -> dict:
    from tendonarm.sim.result import sidecar_dict

    kept = [sink.names[i] for i in sink.keep]
    units = [sink.units[i] for i in sink.keep]
    return sidecar_dict(params, kept, units, {**sink.meta, "file": FORMATS[sink.fmt]})
