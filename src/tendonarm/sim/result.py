"""``SimulationResult``: every logged channel of a run, time-major, with names and units."""

from __future__ import annotations

import io
import json
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendonarm._version import __version__
from tendonarm.io.atomic import atomic_dir, atomic_file, write_text_atomic
from tendonarm.model.params import SystemParams

__all__ = ["SimulationResult"]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A simulated run.

    Attributes
    ----------
    time : ndarray, shape (n_steps,)
        Control instants [s].
    data : ndarray, shape (n_steps, n_channels)
        Every channel, time-major.
    channels : tuple of str
        Column names of ``data``; vector quantities are numbered from 1
        (``q_1``, ``q_2``, ``f_1`` ...).
    units : tuple of str
        Unit of each channel.
    params : SystemParams
        The parameters of the run.
    meta : dict
        ``n_infeasible`` (clipped tension commands), ``compiled``,
        ``wall_time_s``, ``versions``, ``online_estimate`` (the on-line
        estimate judged, as a dict; None without on-line estimation: see
        :attr:`online_estimate`).

    See Also
    --------
    tendonarm.simulate : Makes it.
    tendonarm.load : Reads one written by ``tendonarm simulate``.

    Examples
    --------
    >>> import tendonarm
    >>> from tendonarm.sim import simulate
    >>> res = simulate(tendonarm.make("arm1x2"), duration=0.1)
    >>> res["q"].shape
    (100, 1)
    """

    time: np.ndarray
    data: np.ndarray
    channels: tuple[str, ...]
    units: tuple[str, ...]
    params: SystemParams
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.data.shape != (self.time.size, len(self.channels)):
            raise ValueError("data must have shape (n_steps, n_channels)")

    # -- access -----------------------------------------------------------------------------
    def _columns(self, name: str) -> list[int]:
        index = {c: i for i, c in enumerate(self.channels)}
        if name in index:
            return [index[name]]
        cols = []
        k = 1
        while f"{name}_{k}" in index:
            cols.append(index[f"{name}_{k}"])
            k += 1
        if not cols:
            raise KeyError(f"no channel {name!r}; channels: {', '.join(self.channel_groups())}")
        return cols

    def __getitem__(self, name: str) -> np.ndarray:
        """A channel (n_steps,) or a numbered group (n_steps, n), e.g. ``res["f"]``."""
        cols = self._columns(name)
        if len(cols) == 1 and self.channels[cols[0]] == name:
            return self.data[:, cols[0]]
        return self.data[:, cols]

    def __contains__(self, name: str) -> bool:
        try:
            self._columns(name)
        except KeyError:
            return False
        return True

    def unit(self, name: str) -> str:
        """Unit of a channel or group.

        Parameters
        ----------
        name : str
            A channel (``"q_1"``) or a group (``"q"``).

        Returns
        -------
        str
            E.g. ``"rad"``.
        """
        return self.units[self._columns(name)[0]]

    def channel_groups(self) -> list[str]:
        """Channel names with the numbering removed, in order.

        Returns
        -------
        list of str
            ``["q", "dq", ...]`` for channels ``q_1, q_2, dq_1, ...``.
        """
        out: list[str] = []
        for c in self.channels:
            head, _, tail = c.rpartition("_")
            g = head if tail.isdigit() and head else c
            if g not in out:
                out.append(g)
        return out

    @property
    def online_estimate(self):
        """The on-line estimate at the end of the run with its sd and verdict, or None.

        An :class:`~tendonarm.sim.online_estimate.OnlineEstimate` from
        ``meta["online_estimate"]`` (judged from the log where the meta lacks it);
        None for a run without on-line estimation.
        """
        from tendonarm.sim.online_estimate import online_estimate

        return online_estimate(self)

    @property
    def n_steps(self) -> int:
        """Number of logged control periods."""
        return self.time.size

    def window(self, t0: float, t1: float | None = None) -> SimulationResult:
        """The part of the run with ``t0 <= time < t1``.

        Parameters
        ----------
        t0 : float
            Start, included [s].
        t1 : float, optional
            End, excluded [s]; None: to the end.

        Returns
        -------
        SimulationResult
            The same channels, parameters and meta over the window.
        """
        mask = self.time >= t0
        if t1 is not None:
            mask &= self.time < t1
        return SimulationResult(
            self.time[mask],
            self.data[mask],
            self.channels,
            self.units,
            self.params,
            dict(self.meta),
        )

    # -- export -----------------------------------------------------------------------------
    def to_pandas(self):
        """A ``pandas.DataFrame`` indexed by ``time`` [s] (needs pandas).

        Returns
        -------
        pandas.DataFrame
            One column per channel, its units in ``df.attrs["units"]``.
        """
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("to_pandas needs pandas: pip install 'tendonarm[pandas]'") from None
        df = pd.DataFrame(self.data, columns=list(self.channels))
        df.insert(0, "time", self.time)
        df.attrs["units"] = dict(zip(self.channels, self.units, strict=True))
        return df.set_index("time")

    def write_csv(self, fh, *, chunk: int = 20000) -> None:
        """Write the log as CSV to an open text file: a ``time`` column [s], then every channel.

        Rows are formatted in chunks (15 significant digits), so a long run is
        streamed to disk instead of being held as text.

        Parameters
        ----------
        fh : text file
            Open for writing.
        chunk : int
            Rows formatted at a time.
        """
        fh.write(",".join(["time", *self.channels]) + "\n")
        for k0 in range(0, self.n_steps, chunk):
            block = np.column_stack([self.time[k0 : k0 + chunk], self.data[k0 : k0 + chunk]])
            np.savetxt(fh, block, delimiter=",", fmt="%.15g")

    def to_csv_text(self) -> str:
        """The log as CSV text (see :meth:`write_csv`).

        Returns
        -------
        str
            Header row, then one row per control period.
        """
        buf = io.StringIO()
        self.write_csv(buf)
        return buf.getvalue()

    def sidecar(self) -> dict[str, Any]:
        """The ``log.json`` content: parameters, channel units, versions, run facts.

        Returns
        -------
        dict
            JSON-ready; ``format`` is ``"tendonarm-log/1"``.
        """
        return sidecar_dict(self.params, self.channels, self.units, self.meta)

    @staticmethod
    def load(directory: str | Path) -> SimulationResult:
        """Open the log folder ``directory`` lazily (see :func:`tendonarm.load_result`).

        Parameters
        ----------
        directory : str or Path
            A folder written by ``tendonarm simulate`` (``log.parquet`` or ``log.csv``).

        Returns
        -------
        SimulationResult
        """
        from tendonarm.sim.logged import load

        return load(directory)

    def save(self, directory: str | Path, *, figures: bool = True) -> Path:
        """Write ``log.csv``, ``log.json`` and (optionally) ``figures/*.png`` into ``directory``.

        The folder is built beside the target and swapped in only when
        complete, so an interrupted save leaves the previous output intact.

        Parameters
        ----------
        directory : str or Path
            The output folder; replaced if it exists.
        figures : bool
            Also draw the simulation figures into ``figures/``.

        Returns
        -------
        Path
            ``directory``.
        """
        directory = Path(directory)
        with atomic_dir(directory) as tmp:
            with atomic_file(tmp / "log.csv", "w", encoding="utf-8", newline="") as fh:
                self.write_csv(fh)
            write_text_atomic(tmp / "log.json", json.dumps(self.sidecar(), indent=2) + "\n")
            if figures:
                from tendonarm.plotting import save_simulation_figures

                save_simulation_figures(self, tmp / "figures")
        return directory

    def plot(self, fig=None):
        """Overview figure: joint angles, tensions, stiffness, torques.

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Drawn into; None: a new Figure (never pyplot).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from tendonarm.plotting import plot_simulation

        return plot_simulation(self, fig=fig)


def sidecar_dict(params: SystemParams, channels, units, meta: dict[str, Any]) -> dict[str, Any]:
    """The ``log.json`` content of a run: parameters, channel units, versions, run facts.

    Parameters
    ----------
    params : SystemParams
    channels, units : sequence of str
        The logged channels and their units.
    meta : dict
        Run facts; entries that are not JSON-ready are left out.

    Returns
    -------
    dict
    """
    import numba
    import scipy

    return {
        "format": "tendonarm-log/1",
        "time": {"column": "time", "unit": "s", "T": params.controller.T},
        "channels": {c: u for c, u in zip(channels, units, strict=True)},
        "descriptions": channel_descriptions(channels),
        "params": params.to_dict(),
        "meta": {k: v for k, v in meta.items() if _jsonable(v)},
        "versions": {
            "tendonarm": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "numba": numba.__version__,
        },
    }


def channel_descriptions(channels) -> dict[str, str]:
    """``{channel: what it holds}`` for the logged ``channels`` that are described.

    From :data:`~tendonarm.control.spec.CHANNEL_DESCRIPTIONS` and
    :data:`~tendonarm.sim.plant.PLANT_DESCRIPTIONS` (groups of one column).
    """
    from tendonarm.control.spec import CHANNEL_DESCRIPTIONS
    from tendonarm.sim.plant import PLANT_DESCRIPTIONS

    known = {**PLANT_DESCRIPTIONS, **CHANNEL_DESCRIPTIONS}
    return {c: known[c] for c in channels if c in known}


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v)
    except TypeError:
        return False
    return True
