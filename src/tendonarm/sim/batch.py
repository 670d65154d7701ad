"""``simulate_batch``: many independent closed-loop runs on all cores, summaries only.

A sweep over thousands of environments rarely needs every logged sample of
every run; it needs a few numbers per run (the final estimate of Ke and De,
the RMS tracking error, the largest tension). :func:`simulate_batch` runs
each simulation as one call of a compiled driver that steps the simulator's
own loop (:func:`tendonarm.sim.kernel.run_loop`) through a small reusable log
buffer and reduces every channel on the fly to its mean, RMS, minimum,
maximum and final value. The compiled kernels release the GIL
(``nogil=True``), so a pool of threads keeps every core busy while the
Python side only packs parameters: the controller's arrays are built once per
distinct controller and reused (a self-check rebuilds them for a changed
environment and falls back to one build per run if they differ).

With ``keep_logs=True`` the log buffer is as long as the run and every
run's full :class:`~tendonarm.sim.SimulationResult` comes back too, with the
same channels :func:`~tendonarm.sim.simulate` gives.

Example
-------
>>> import tendonarm
>>> from tendonarm.sim.batch import simulate_batch
>>> base = tendonarm.make("arm1x2")
>>> runs = [base.with_changes(**{"environment.Ke": k}).replace(seed=i, duration=0.2)
...         for i, k in enumerate([3.0, 4.0])]
>>> res = simulate_batch(runs, n_jobs=2)
>>> res.stat("q_1", "final").shape
(2,)
"""

from __future__ import annotations

import os
import threading
import time as _time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm import _layout
from tendonarm._jit import is_compiled, jit, jit_inline
from tendonarm.control.stack import controller_channels
from tendonarm.errors import NumericalError, ParameterError
from tendonarm.model.params import SystemParams
from tendonarm.sim.controller_cache import ControllerCache
from tendonarm.sim.kernel import LoopChunk, loop_chunk, run_loop
from tendonarm.sim.simulator import (
    UNBOUND_MESSAGE,
    build_result,
    divergence_error,
    plant_channels,
    prepare_run,
    state_names,
)

__all__ = ["STATISTICS", "BatchResult", "simulate_batch"]

#: per-channel statistics of a run, in the order of :attr:`BatchResult.stats`' last axis
STATISTICS = ("mean", "rms", "min", "max", "final")

_CHUNK = 256  # rows of the reusable log buffer: about 90 kB for arm2x6, stays in L2


#: The running statistics of one run, the fields of :data:`Summary`: (name, shape, what).
SUMMARY_FIELDS = (
    ("acc", "(5, n_plant + n_controller)", "sum, sum of squares, min, max, last per channel"),
    ("iq", "(N,) int64", "plant column of each q_j"),
    ("iqref", "(N,) int64", "controller column of each q_ref_j"),
    ("track", "(N,)", "sum of squared tracking errors q_j - q_ref_j [rad^2]"),
    ("out", "(4,) int64", "receives n_rows, k_fail, i_fail, n_infeasible"),
)

#: The accumulators of :func:`run_summarized`, one bundle.
Summary = _layout.bundle_type(
    "Summary",
    SUMMARY_FIELDS,
    __name__,
    "The running statistics of one batch run (see SUMMARY_FIELDS).",
)


@jit
def accumulate(IO, n_rows, S):
    """Add rows ``0 .. n_rows-1`` of a chunk's logs ``IO.plog``, ``IO.clog`` to ``S``.

    ``S.acc`` (5, n_plant + n_controller) holds sum, sum of squares, min, max
    and last value per channel; ``S.track`` (N,) the sum of squared tracking
    errors ``q_j - q_ref_j`` (plant column ``S.iq[j]``, controller column
    ``S.iqref[j]``). A NaN enters the sums, not the minimum or maximum. Each
    channel is folded down the chunk's rows in registers, in the order of the
    rows, so the sums are those of a row-by-row fold to the bit.
    """
    if n_rows <= 0:
        return
    plog = IO.plog
    clog = IO.clog
    acc = S.acc
    n_p = plog.shape[1]
    _fold(plog, n_rows, acc, 0)
    _fold(clog, n_rows, acc, n_p)
    for j in range(S.iq.shape[0]):
        ip = S.iq[j]
        ic = S.iqref[j]
        t = S.track[j]
        for k in range(n_rows):
            e = plog[k, ip] - clog[k, ic]
            t += e * e
        S.track[j] = t
    last = n_rows - 1
    for c in range(n_p):
        acc[4, c] = plog[last, c]
    for c in range(clog.shape[1]):
        acc[4, n_p + c] = clog[last, c]


@jit_inline
def _fold(log, n_rows, acc, at):
    """Fold rows ``0 .. n_rows-1`` of ``log`` into the sums, minima, maxima of ``acc``'s
    columns ``at ..``, one column at a time (its four figures held in registers)."""
    for c in range(log.shape[1]):
        i = at + c
        s = acc[0, i]
        q = acc[1, i]
        lo = acc[2, i]
        hi = acc[3, i]
        for k in range(n_rows):
            v = log[k, c]
            s += v
            q += v * v
            lo = v if v < lo else lo
            hi = v if v > hi else hi
        acc[0, i] = s
        acc[1, i] = q
        acc[2, i] = lo
        acc[3, i] = hi


@jit
def run_summarized(P, C, B, Z, IO, S):
    """One whole run through the simulator's loop in chunks of ``IO.plog.shape[0]`` periods.

    ``IO`` holds the whole run's noise and excitation and one chunk's log
    buffers; each chunk runs :func:`~tendonarm.sim.kernel.run_loop` on its
    rows, and :func:`accumulate` folds its logs into ``S``. ``S.out`` (4,)
    int64 receives ``[n_rows, k_fail, i_fail, n_infeasible]``: the logged
    periods, the period after which the state became non-finite and its first
    bad entry (-1, -1 for a completed run), and the number of clipped tension
    commands.
    """
    chunk = IO.plog.shape[0]
    n_steps = IO.noise.shape[0]
    status = IO.status
    out = S.out
    n_inf = 0
    out[1] = -1
    out[2] = -1
    n_rows = 0
    for k0 in range(0, n_steps, chunk):
        n = min(chunk, n_steps - k0)
        rows = LoopChunk(
            IO.tau_ol, IO.noise[k0 : k0 + n], IO.excite[k0 : k0 + n], IO.plog[0:n],
            IO.clog[0:n], status, IO.open_loop,
        )  # fmt: skip
        run_loop(P, C, B, Z, rows, k0, n)
        n_inf += status[2]
        if status[0] >= 0:
            # the failing period was logged before its integration blew up
            accumulate(IO, status[0] + 1, S)
            n_rows += status[0] + 1
            out[1] = k0 + status[0]
            out[2] = status[1]
            break
        accumulate(IO, n, S)
        n_rows += n
    out[0] = n_rows
    out[3] = n_inf


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Summaries of many independent runs.

    Attributes
    ----------
    channels : tuple of str
        The logged channels (plant, then controller; see :func:`plant_channels`
        and :func:`~tendonarm.control.stack.controller_channels`).
    units : tuple of str
        Unit of each channel.
    stats : ndarray, shape (n_runs, n_channels, 5)
        Per run and channel: mean, RMS, min, max and final value over the
        logged periods (:data:`STATISTICS`); NaN for a run that failed
        before its first period.
    tracking_rms : ndarray, shape (n_runs, N)
        RMS of the joint tracking error ``q - q_ref`` [rad].
    final_state : ndarray, shape (n_runs, 2N + 3M + 1)
        Plant state at the end of each run (see :func:`state_names`).
    n_infeasible : ndarray of int, shape (n_runs,)
        Clipped tension commands per run.
    n_logged : ndarray of int, shape (n_runs,)
        Logged control periods per run (fewer than requested if it diverged).
    failed : ndarray of bool, shape (n_runs,)
    errors : tuple of str
        One message per run ("" when it completed).
    params : tuple of SystemParams
        The parameters of each run (with ``duration`` applied).
    wall_time_s : float
        Wall time of the whole batch [s].
    n_jobs : int
        Worker threads used.
    logs : tuple of SimulationResult or None
        Full logs when asked for (``keep_logs=True``).
    meta : dict
        ``compiled``, ``state_names``, ``controllers_built``; with ``keep_logs``,
        ``online_estimate``: each run's judged on-line estimate, as its log's
        ``meta["online_estimate"]`` (None for a run without on-line estimation or
        that logged nothing). Without logs it is not given: the judgement rebuilds the
        estimator's regression from the run's log, which a summarized run does not keep.
    """

    channels: tuple[str, ...]
    units: tuple[str, ...]
    stats: np.ndarray
    tracking_rms: np.ndarray
    final_state: np.ndarray
    n_infeasible: np.ndarray
    n_logged: np.ndarray
    failed: np.ndarray
    errors: tuple[str, ...]
    params: tuple[SystemParams, ...]
    wall_time_s: float
    n_jobs: int
    logs: tuple | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return self.stats.shape[0]

    def stat(self, channel: str, kind: str = "final") -> np.ndarray:
        """One statistic of one channel over the runs, shape (n_runs,).

        Parameters
        ----------
        channel : str
            A channel name, e.g. ``"Ke_hat"`` or ``"q_1"``.
        kind : {"mean", "rms", "min", "max", "final"}
        """
        if kind not in STATISTICS:
            raise ParameterError(f"kind must be one of {', '.join(STATISTICS)}, got {kind!r}")
        try:
            c = self.channels.index(channel)
        except ValueError:
            raise ParameterError(
                f"no channel {channel!r}; channels: {', '.join(self.channels)}"
            ) from None
        return self.stats[:, c, STATISTICS.index(kind)]

    def unit(self, channel: str) -> str:
        """Unit of ``channel``."""
        return self.units[self.channels.index(channel)]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: ``{channel: {kind: [one value per run]}}`` and the run facts."""
        stats = {
            c: {k: _jsonable_list(self.stats[:, i, s]) for s, k in enumerate(STATISTICS)}
            for i, c in enumerate(self.channels)
        }
        return {
            "n_runs": len(self),
            "channels": dict(zip(self.channels, self.units, strict=True)),
            "stats": stats,
            "tracking_rms": [_jsonable_list(row) for row in self.tracking_rms],
            "final_state": [_jsonable_list(row) for row in self.final_state],
            "n_infeasible": self.n_infeasible.tolist(),
            "n_logged": self.n_logged.tolist(),
            "failed": self.failed.tolist(),
            "errors": list(self.errors),
            "wall_time_s": self.wall_time_s,
            "n_jobs": self.n_jobs,
            "meta": {k: v for k, v in self.meta.items() if k != "state_names"},
        }

    def plot(
        self, ax=None, *, channel: str = "Ke_hat", kind: str = "final", x=None, xlabel: str = "run"
    ):
        """Scatter one statistic over the runs; returns the matplotlib Figure.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        channel, kind : str
            What to show (see :meth:`stat`).
        x : array_like, shape (n_runs,), optional
            Abscissa (e.g. the true Ke of each run); default the run index.
        xlabel : str
            Label of the abscissa, with its unit.
        """
        from matplotlib.figure import Figure

        if ax is None:
            fig = Figure(figsize=(6.0, 4.0), layout="constrained")
            ax = fig.subplots()
        fig = ax.figure
        y = self.stat(channel, kind)
        xs = np.arange(len(self)) if x is None else np.asarray(x, dtype=float)
        ok = ~self.failed
        ax.plot(xs[ok], y[ok], "o", ms=3, label=f"{kind} of {channel}")
        if np.any(~ok):
            ax.plot(xs[~ok], np.nan_to_num(y[~ok]), "x", color="C3", label="failed runs")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"{channel} [{self.unit(channel)}]")
        ax.legend()
        return fig


def _jsonable_list(a: np.ndarray) -> list:
    return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, dtype=float)]


def default_jobs() -> int:
    """The number of cores this process may use (the default of ``n_jobs``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def simulate_batch(
    params_list,
    n_jobs: int | None = None,
    *,
    duration: float | None = None,
    keep_logs: bool = False,
    on_error: str = "mark",
    progress: bool = False,
) -> BatchResult:
    """Run many independent closed-loop simulations in parallel; return per-run summaries.

    Each run is exactly what :func:`~tendonarm.sim.simulate` computes for its
    parameters (sensor noise from ``params.seed``, excitation from
    ``params.reference``), reduced to statistics of every channel.

    Parameters
    ----------
    params_list : sequence of SystemParams
        One parameter set per run; all must share N and M. Vary
        ``environment.*`` and ``seed`` for a sweep.
    n_jobs : int, optional
        Worker threads; default the number of usable cores.
    duration : float, optional
        Override every run's ``duration`` [s].
    keep_logs : bool
        Also return every run's full :class:`~tendonarm.sim.SimulationResult`
        (each run then needs memory for its whole log).
    on_error : {"mark", "raise"}
        A diverging run is marked in :attr:`BatchResult.failed` (its
        statistics cover the periods before the failure), or raises
        :class:`~tendonarm.errors.NumericalError`.
    progress : bool
        A progress bar (tqdm) on stderr, one tick per run.

    Returns
    -------
    BatchResult

    See Also
    --------
    tendonarm.simulate : One run.
    tendonarm.sweep : A grid of runs, on a Dask cluster if one is given.
    """
    params, n_jobs = _checked_runs(params_list, n_jobs, duration, on_error)
    batch = _Batch(params, keep_logs)
    started = _time.perf_counter()
    _run_all(batch.run_one, len(params), n_jobs, progress)
    wall = _time.perf_counter() - started
    failed = batch.failed
    if on_error == "raise" and failed.any():
        r = int(np.flatnonzero(failed)[0])
        raise NumericalError(f"run {r} of the batch: {batch.errors[r]}")
    return BatchResult(
        channels=tuple(batch.names),
        units=tuple(batch.units),
        stats=batch.stats,
        tracking_rms=batch.tracking,
        final_state=batch.final_state,
        n_infeasible=batch.n_inf,
        n_logged=batch.n_logged,
        failed=failed,
        errors=tuple(batch.errors),
        params=params,
        wall_time_s=wall,
        n_jobs=n_jobs,
        logs=tuple(batch.logs) if batch.logs is not None else None,
        meta={
            "compiled": is_compiled(),
            "state_names": tuple(state_names(params[0])),
            "controllers_built": batch.cache.built,
            "chunk_rows": _CHUNK,
            **({"online_estimate": [g.meta["online_estimate"] if g is not None else None
                                    for g in batch.logs]} if keep_logs else {}),
        },
    )  # fmt: skip


def _checked_runs(params_list, n_jobs, duration, on_error) -> tuple[tuple[SystemParams, ...], int]:
    """The runs (with ``duration`` applied) and the worker count, or a ParameterError."""
    params = tuple(params_list)
    if not params:
        raise ParameterError("simulate_batch needs at least one parameter set")
    if not all(isinstance(p, SystemParams) for p in params):
        raise ParameterError("simulate_batch takes a sequence of SystemParams")
    if on_error not in ("mark", "raise"):
        raise ParameterError(f"on_error must be 'mark' or 'raise', got {on_error!r}")
    if duration is not None:
        if not duration > 0:
            raise ParameterError(f"duration must be > 0 s, got {duration}")
        params = tuple(p.replace(duration=float(duration)) for p in params)
    N, M = params[0].n_joints, params[0].n_tendons
    if any((p.n_joints, p.n_tendons) != (N, M) for p in params):
        raise ParameterError("simulate_batch: every run must have the same N joints and M tendons")
    if n_jobs is None:
        n_jobs = default_jobs()
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ParameterError(f"n_jobs must be a positive integer, got {n_jobs!r}")
    return params, min(n_jobs, len(params))


def _run_all(work, n_runs: int, n_jobs: int, progress: bool) -> None:
    """``work(r)`` for every run, on ``n_jobs`` threads, with an optional progress bar."""
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_runs, unit="run", desc="simulate_batch", leave=False)
    try:
        if n_jobs == 1:
            for r in range(n_runs):
                work(r)
                if bar is not None:
                    bar.update(1)
        else:
            with ThreadPoolExecutor(
                max_workers=n_jobs, thread_name_prefix="tendonarm-batch"
            ) as pool:
                futures = [pool.submit(work, r) for r in range(n_runs)]
                for fut in as_completed(futures):
                    fut.result()
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()


class _Batch:
    """The runs of one batch, their shared channels and controllers, and their outcomes."""

    def __init__(self, params: tuple[SystemParams, ...], keep_logs: bool):
        self.params = params
        self.keep_logs = keep_logs
        N, M = params[0].n_joints, params[0].n_tendons
        self.p_ch = plant_channels(params[0])
        self.c_ch = controller_channels(N, M)
        self.names = [c for c, _ in self.p_ch] + [c for c, _ in self.c_ch]
        self.units = [u for _, u in self.p_ch] + [u for _, u in self.c_ch]
        n_p = len(self.p_ch)
        self.iq = np.array([self.names.index(f"q_{j + 1}") for j in range(N)], dtype=np.int64)
        self.iqref = np.array(
            [self.names.index(f"q_ref_{j + 1}") - n_p for j in range(N)], dtype=np.int64
        )
        n_runs, n_ch = len(params), len(self.names)
        self.stats = np.full((n_runs, n_ch, len(STATISTICS)), np.nan)
        self.tracking = np.full((n_runs, N), np.nan)
        self.final_state = np.full((n_runs, len(state_names(params[0]))), np.nan)
        self.n_inf = np.zeros(n_runs, dtype=np.int64)
        self.n_logged = np.zeros(n_runs, dtype=np.int64)
        self.failed = np.zeros(n_runs, dtype=bool)
        self.errors = [""] * n_runs
        self.logs: list | None = [None] * n_runs if keep_logs else None
        self.cache = ControllerCache()
        self._local = threading.local()

    def _buffers(self):
        """This thread's reusable log buffer and accumulators."""
        b = self._local
        if not hasattr(b, "plog"):
            b.plog = np.zeros((_CHUNK, len(self.p_ch)))
            b.clog = np.zeros((_CHUNK, len(self.c_ch)))
            b.status = np.empty(3, dtype=np.int64)
            b.summary = Summary(
                acc=np.empty((5, len(self.names))),
                iq=self.iq,
                iqref=self.iqref,
                track=np.empty(len(self.iq)),
                out=np.empty(4, dtype=np.int64),
            )
        return b

    def run_one(self, r: int) -> None:
        """Run ``r`` through the compiled driver; record its statistics (thread-safe by row)."""
        p = self.params[r]
        run = prepare_run(p, C=self.cache.get(p), channels=(self.p_ch, self.c_ch))
        b = self._buffers()
        plog, clog = b.plog, b.clog
        if self.keep_logs:
            plog = np.zeros((p.n_steps, len(self.p_ch)))
            clog = np.zeros((p.n_steps, len(self.c_ch)))
        S = b.summary
        acc = S.acc
        acc[0:2] = 0.0
        acc[2] = np.inf
        acc[3] = -np.inf
        acc[4] = np.nan
        S.track[:] = 0.0
        # open_loop is 0, passed as a variable so that run_loop is compiled for an int64
        # as the simulator calls it, not for a literal
        io = loop_chunk(run.tau_ol, run.noise, run.excitation, plog, clog, b.status, 0)
        if run.Z.step == 0:  # run_loop would run nothing and the statistics stay empty
            raise RuntimeError(UNBOUND_MESSAGE)
        run_summarized(run.P, run.C, run.B, run.Z, io, S)
        rows, k_fail, i_fail, inf = (int(v) for v in S.out)
        self.n_logged[r] = rows
        self.n_inf[r] = inf
        self.final_state[r] = run.x
        if rows > 0:
            self.stats[r, :, 0] = acc[0] / rows
            self.stats[r, :, 1] = np.sqrt(np.maximum(acc[1], 0.0) / rows)
            self.stats[r, :, 2:5] = acc[2:5].T
            self.tracking[r] = np.sqrt(S.track / rows)
        if k_fail >= 0:
            self.failed[r] = True
            self.errors[r] = str(divergence_error(p, k_fail, i_fail))
        if self.logs is not None:
            self.logs[r] = _result(p, plog[:rows], clog[:rows], self.p_ch, self.c_ch, inf)


def _result(p, plog, clog, p_ch, c_ch, n_infeasible):
    """A :class:`SimulationResult` of one run, built as :func:`simulate` builds it, with its
    judged on-line estimate in ``meta["online_estimate"]`` (None without one)."""
    from tendonarm.sim.online_estimate import OnlineJudge

    meta = {"n_infeasible": n_infeasible, "open_loop": False, "batch": True}
    res = build_result(p, plog, clog, p_ch, c_ch, meta)
    res.meta["online_estimate"] = OnlineJudge(p).add(res).result() if len(res.time) else None
    return res
