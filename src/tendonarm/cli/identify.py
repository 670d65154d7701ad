"""``tendonarm identify``: Ke and De of the environment from a CSV log.

Every bad input (a malformed log, a missing column, an option that does not fit
the method) is a :class:`~tendonarm.errors.TendonarmError`: the command group
prints it as one line ``error: ...`` and exits with code 2. All output files are
written atomically, after the identification has succeeded, so a failed run
leaves none behind.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import click

from tendonarm.errors import TendonarmError

__all__ = ["identify"]

_RECURSIVE = ("rls", "svf-rls")


def _write_png(fig, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from tendonarm.io.atomic import atomic_file

    FigureCanvasAgg(fig)
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)


@click.command("identify")
@click.argument("log", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--method",
    type=click.Choice(["oe", "ls", "rls", "svf-rls"]),
    default="ls",
    show_default=True,
    help="oe: output error (inverse model); ls: least squares on SVF signals; "
    "svf-rls: recursive on the SVF regression; rls: the thesis's discrete model.",
)
@click.option("--time", "time_col", default="time", show_default=True, help="Time column [s].")
@click.option("--angle", "angle_col", default="theta", show_default=True, help="Angle [rad].")
@click.option("--torque", "torque_col", default="tau_ext", show_default=True, help="Torque [Nm].")
@click.option(
    "--forgetting-time",
    type=float,
    default=None,
    metavar="S",
    help="Forgetting time constant Tf [s] of the recursive methods (beta = exp(-T/Tf)).",
)
@click.option(
    "--windup",
    type=click.Choice(["bounded", "conditional", "directional", "none"]),
    default="bounded",
    show_default=True,
    help="Anti-wind-up of the recursive methods (conditional: the thesis's (6.12)).",
)
@click.option("--offset", is_flag=True, help="Also estimate the contact angle q_c.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option(
    "--track",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    metavar="OUT.csv",
    help="Write time, Ke, De, P_0, P_1, ... per sample (recursive methods).",
)
@click.option(
    "--plot",
    "plot_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    metavar="DIR",
    help="Write PNG figures into DIR.",
)
@click.option("--resample", is_flag=True, help="Interpolate an irregular log onto a uniform grid.")
@click.option("--degrees", is_flag=True, help="The angle column is in degrees.")
@click.option(
    "--svf-cut", type=float, default=None, metavar="RAD_S", help="SVF bandwidth [rad/s]."
)
def identify(
    log: Path,
    method: str,
    time_col: str,
    angle_col: str,
    torque_col: str,
    forgetting_time: float | None,
    windup: str,
    offset: bool,
    as_json: bool,
    track: Path | None,
    plot_dir: Path | None,
    resample: bool,
    degrees: bool,
    svf_cut: float | None,
) -> None:
    """Identify the stiffness Ke and damping De of the environment from LOG.

    LOG is a CSV file with a header row; the default columns are time [s],
    theta [rad] and tau_ext [Nm]; other columns are ignored. The model is
    tau_ext = Ke (theta - q_c) + De dtheta/dt.
    """
    # Check the options against each other before reading anything.
    if track is not None and method not in _RECURSIVE:
        raise TendonarmError(
            f"--track needs a recursive method (--method rls or svf-rls), not {method!r}"
        )
    if forgetting_time is not None and method not in _RECURSIVE:
        raise TendonarmError(
            f"--forgetting-time applies to the recursive methods (rls, svf-rls), not {method!r}"
        )
    if windup != "bounded" and method not in _RECURSIVE:
        raise TendonarmError(
            f"--windup applies to the recursive methods (rls, svf-rls), not {method!r}"
        )
    if forgetting_time is not None and not forgetting_time > 0:
        raise TendonarmError(f"--forgetting-time must be > 0 s, got {forgetting_time}")
    if svf_cut is not None and not svf_cut > 0:
        raise TendonarmError(f"--svf-cut must be > 0 rad/s, got {svf_cut}")
    if svf_cut is not None and method == "rls":
        raise TendonarmError("--svf-cut does not apply to --method rls (no SVF)")
    if plot_dir is not None and plot_dir.exists() and not plot_dir.is_dir():
        raise TendonarmError(f"--plot {plot_dir} exists and is not a folder")
    if track is not None and track.exists() and track.is_dir():
        raise TendonarmError(f"--track {track} is a folder; give a CSV file name")

    from tendonarm.io.logs import read_log

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = read_log(log, time_col, angle_col, torque_col, degrees=degrees, resample=resample)
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)

    from tendonarm.ident.offline import identify as run_identification

    options: dict = {"offset": offset}
    if method != "rls":
        options["svf_cut"] = svf_cut
    if method in _RECURSIVE:
        options["Tf"] = forgetting_time
        options["windup"] = windup
    result = run_identification(data.t, data.q, data.tau, method, **options)
    if data.resampled:
        result.details.setdefault("notes", []).insert(
            0,
            f"the log's {data.n_raw} irregular samples were interpolated linearly onto a "
            f"uniform grid of {data.n_samples} samples at {data.T * 1e3:.4g} ms",
        )

    # Outputs, each atomic, only after the identification succeeded.
    if track is not None:
        result.track.to_csv(track)
    if plot_dir is not None:
        plot_dir.mkdir(parents=True, exist_ok=True)
        stem = log.stem
        _write_png(result.plot(), plot_dir / f"{stem}_{method}_fit.png")
        if result.residuals is not None:
            _write_png(result.residuals.plot(), plot_dir / f"{stem}_{method}_residuals.png")
    if as_json:
        out = result.to_dict()
        out["log"] = str(log)
        out["columns"] = list(data.columns)
        click.echo(json.dumps(out, allow_nan=False))
    else:
        click.echo(f"log         {log} ({data.n_samples} samples, T = {data.T * 1e3:.4g} ms)")
        click.echo(result.summary())
        if track is not None:
            click.echo(f"track       {track}")
        if plot_dir is not None:
            click.echo(f"figures     {plot_dir}")
