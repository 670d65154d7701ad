"""Render the report's figures in a second process while the experiments run.

``tendonarm reproduce`` spends longer drawing its 20 figures than running the
experiments (10.6 s of CPU for the PNGs; T1 and E1-E6 took 4.2 s idle, from the
cache, 2026-12-20), one after the other on one core. :class:`FigureRenderer`
hands each experiment's result, as soon as it is there, to a worker process that
draws its figures into PNG bytes on the second core; once the experiments are
done the calling process draws too, from the last result back, until the two
meet. The bytes are those :func:`~tendonarm.report.figure_png` gives in the
calling process (the same matplotlib, the same default rcParams, which tendonarm
never changes). A worker that fails, or a machine with one core, leaves the
drawing to the calling process.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import queue
import signal
import threading
from collections.abc import Sequence
from typing import Any

__all__ = ["FigureRenderer", "render_figures"]


def render_figures(result: Any, dpi: int = 100) -> dict[str, bytes]:
    """Every figure of ``result`` as PNG bytes, by name.

    Parameters
    ----------
    result : ExperimentResult
        Anything with a ``figures()`` method returning ``{name: Figure}``.
    dpi : int
        Resolution [dots per inch].

    Returns
    -------
    dict of str to bytes
    """
    from tendonarm.report.html import figure_png

    return {name: figure_png(fig, dpi=dpi) for name, fig in result.figures().items()}


#: Results one renderer can share out; beyond, the rest are drawn in the calling process.
CAPACITY = 256
_FREE, _WORKER, _CALLER = 0, 1, 2  # who draws result i: claims[i]


def _claim(claims, lock, i: int, who: int) -> bool:
    """Claim result ``i`` for ``who``; False if the other side has it."""
    with lock:
        if claims[i] != _FREE:
            return False
        claims[i] = who
        return True


def _worker(jobs, done, claims, lock, dpi: int) -> None:
    """Draw each result from ``jobs`` not claimed by the caller, until ``None``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a terminal's Ctrl-C is the parent's to handle
    import tendonarm.experiments  # noqa: F401 -- imported while the first experiment runs

    while (job := jobs.get()) is not None:
        i, key, blob = job
        if not _claim(claims, lock, i, _WORKER):
            continue  # the caller, done with its experiments, drew it
        try:
            done.put((key, render_figures(pickle.loads(blob), dpi), None))
        except Exception as exc:
            done.put((key, None, f"{type(exc).__name__}: {exc}"))


def _start_method() -> str:
    """``fork`` where it is safe (POSIX, one thread): no re-import, no second start-up of
    the calling script; else ``spawn``."""
    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        return "fork"
    return "spawn"


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class FigureRenderer:
    """Draw results' figures in a worker process; a context manager.

    Parameters
    ----------
    dpi : int, optional
        Resolution of the PNGs [dots per inch].
    parallel : bool, optional
        Use a worker process; default when this process may run on two cores or more.

    Examples
    --------
    >>> with FigureRenderer() as renderer:  # doctest: +SKIP
    ...     for spec in specs:
    ...         result = spec.run()
    ...         renderer.submit(result)
    ...     pngs = renderer.pngs(results)
    """

    def __init__(self, dpi: int = 100, parallel: bool | None = None):
        self.dpi = dpi
        self.fallbacks: list[str] = []  # "E6: <why>" for each result drawn here instead
        self._process = None
        if parallel if parallel is not None else _cores() >= 2:
            ctx = multiprocessing.get_context(_start_method())
            self._jobs, self._done = ctx.Queue(), ctx.Queue()
            self._claims, self._lock = ctx.RawArray("b", CAPACITY), ctx.Lock()
            self._process = ctx.Process(
                target=_worker,
                args=(self._jobs, self._done, self._claims, self._lock, dpi),
                name="tendonarm-figures",
            )
            self._process.daemon = True
            self._process.start()
        self._sent: list[str] = []
        self._got: dict[str, dict[str, bytes] | None] = {}

    @property
    def pid(self) -> int | None:
        """The worker's process id, None without a worker."""
        return None if self._process is None else self._process.pid

    def submit(self, result: Any) -> None:
        """Start drawing ``result``'s figures (in the worker; here, if there is none).

        Parameters
        ----------
        result : ExperimentResult
            Identified by its ``id``.
        """
        if self._process is None:
            self._got[result.id] = render_figures(result, self.dpi)
            return
        if len(self._sent) == CAPACITY:
            return  # drawn by pngs(), here
        try:
            blob = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            self.fallbacks.append(f"{result.id}: {type(exc).__name__}: {exc}")
            return
        self._jobs.put((len(self._sent), result.id, blob))
        self._sent.append(result.id)

    def pngs(self, results: Sequence[Any]) -> dict[str, dict[str, bytes]]:
        """The PNGs of ``results``, ``{result id: {figure name: bytes}}``, waiting for the worker.

        The caller, its experiments done, draws too: from the last result back, each
        one the worker has not begun, while the worker goes on from the first.

        Parameters
        ----------
        results : sequence of ExperimentResult
            Each submitted before, in any order; one the worker could not draw is drawn here.

        Returns
        -------
        dict
        """
        by_id = {r.id: r for r in results}
        for i in reversed(range(len(self._sent))):
            key = self._sent[i]
            if key not in by_id or not _claim(self._claims, self._lock, i, _CALLER):
                break
            self._got[key] = render_figures(by_id[key], self.dpi)
        while any(key not in self._got for key in self._sent):
            if not self._receive():
                break
        out: dict[str, dict[str, bytes]] = {}
        for r in results:
            pngs = self._got.get(r.id)
            out[r.id] = render_figures(r, self.dpi) if pngs is None else pngs
        return out

    def _receive(self) -> bool:
        """Take one answer from the worker; False if it died."""
        while True:
            try:
                key, pngs, error = self._done.get(timeout=1.0)
            except queue.Empty:  # is the worker still there?
                if self._process.is_alive():
                    continue
                missing = [k for k in self._sent if k not in self._got]
                why = f"the figure process ended (exit {self._process.exitcode})"
                self.fallbacks.extend(f"{k}: {why}" for k in missing)
                self._got.update(dict.fromkeys(missing))
                return False
            if error is not None:
                self.fallbacks.append(f"{key}: {error}")
            self._got[key] = pngs
            return True

    def close(self, *, abandon: bool = False) -> None:
        """End the worker: let it finish, or with ``abandon`` stop it at once.

        Parameters
        ----------
        abandon : bool, optional
            Terminate the worker without waiting (an interrupt, an error).
        """
        if self._process is None:
            return
        if abandon or not self._process.is_alive():
            self._process.terminate()
        else:
            self._jobs.put(None)
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        for channel in (self._jobs, self._done):
            channel.cancel_join_thread()  # what it still holds is not needed
            channel.close()
        self._process = None

    def __enter__(self) -> FigureRenderer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(abandon=exc_type is not None)
