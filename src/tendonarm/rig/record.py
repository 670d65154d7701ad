"""A rig run's folder: the one ``tendonarm simulate`` writes, with the timing channels added."""

from __future__ import annotations

from pathlib import Path

from tendonarm.rig.loop import RigRun
from tendonarm.rig.protocol import as_dict
from tendonarm.rig.timing import TIMING_CHANNELS

__all__ = ["save_run"]


def save_run(
    result: RigRun,
    params,
    directory: str | Path,
    *,
    fmt: str = "parquet",
    precision: str | None = None,
    figures: bool = True,
):
    """Write ``result`` as ``tendonarm simulate`` writes a run (log, log.json, figures).

    The log's plant channels are the rig's readings: ``q``, ``theta_m`` and
    ``tau_ext`` hold the sensors' values as ``q_meas`` ... do, ``f`` the
    tension sensors, ``tau_m`` the commands sent; what a rig does not measure
    (``dq``, ``dtheta_m``, ``h``, ``Ke``, ``De``, ``energy``, ``work``,
    ``object_s``) is NaN. The timing channels follow the controller's.

    Parameters
    ----------
    result : RigRun
    params : SystemParams
        The run's scenario (its duration becomes the periods logged).
    directory : str or Path
    fmt : {"parquet", "csv"}
    precision : {"single", "double"}, optional
    figures : bool

    Returns
    -------
    LoggedResult
        The folder, opened lazily (:func:`tendonarm.load`).
    """
    from tendonarm.sim.stream import CHUNK_PERIODS, write_run_folder

    T = params.controller.T
    p = params.replace(duration=result.periods * T)
    rig = {
        **result.summary,
        "exit_code": result.exit_code,
        "rig_arm": as_dict(result.rig),
        "realtime": result.realtime,
        "requested_duration_s": params.duration,
        "channels": "q, theta_m, tau_ext hold the sensors' readings; dq, dtheta_m, h, Ke, De, "
        "energy, work, object_s are not measured on a rig (NaN)",
        "timing_channels": {n: w for n, _, w in TIMING_CHANNELS},
    }
    meta = {
        "n_infeasible": result.summary["n_infeasible"],
        "wall_time_s": result.summary["wall_time_s"],
        "open_loop": False,
        "rig": rig,
    }

    def feed(sink):
        for k0 in range(0, result.periods, CHUNK_PERIODS):
            k1 = min(result.periods, k0 + CHUNK_PERIODS)
            sink(k0, result.plog[k0:k1], result.clog[k0:k1])
        return sink.finish(meta)

    return write_run_folder(
        p,
        directory,
        feed,
        fmt=fmt,
        precision=precision,
        figures=figures,
        extra_channels=[(n, u) for n, u, _ in TIMING_CHANNELS],
    )
