"""``tendonarm identify``: a contact model of the environment from a CSV log or a simulate folder.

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


def _read_simulate_folder(folder: Path):
    """The measured contact channels of a ``tendonarm simulate`` output folder.

    Reads ``log.json`` (the environment and the channel names) and the log
    (``log.parquet`` or ``log.csv``, through :func:`tendonarm.sim.logged.read_log_folder`):
    for a joint contact the measured angle ``q_meas_<j>`` and torque
    ``tau_ext_meas_<j>`` of the contact joint (sign-flipped for a contact on the
    negative side, so that the contact is entered towards +q); for a Cartesian
    object the measured normal force ``F_n_meas`` and the ``penetration``.
    Returns ``(t, q, tau, columns, data)``.
    """
    from tendonarm.errors import LogFormatError
    from tendonarm.sim.logged import read_log_folder

    side_car = folder / "log.json"
    if not side_car.is_file():
        raise LogFormatError(
            f"{folder} is a folder without log.json; give a CSV log or a tendonarm simulate "
            "output folder"
        )
    try:
        meta = json.loads(side_car.read_text(encoding="utf-8"))
        env = meta["params"]["environment"]
        channels = meta["channels"]
        time_col = meta["time"]["column"]
    except (ValueError, KeyError, TypeError) as exc:
        raise LogFormatError(f"{side_car} is not a tendonarm log sidecar ({exc})") from None
    kind = env.get("kind")
    if kind == "joint":
        j = int(env["joint"]) + 1
        angle, torque = f"q_meas_{j}", f"tau_ext_meas_{j}"
        sign = 1.0 if float(env.get("side", 1)) > 0 else -1.0
    elif kind in ("wall", "object"):
        angle, torque, sign = "penetration", "F_n_meas", 1.0
    else:
        raise LogFormatError(
            f"{side_car}: the environment kind {kind!r} has no contact to identify"
        )
    missing = [c for c in (angle, torque) if c not in channels]
    if missing:
        raise LogFormatError(
            f"{side_car}: the {kind} contact needs the channels {', '.join(missing)}, which this "
            "log does not have"
        )
    data = read_log_folder(folder, time_col, angle, torque)
    return data.t, sign * data.q, sign * data.tau, (time_col, angle, torque), data


def _check_options(
    model,
    contact,
    contact_threshold,
    detect_changes,
    online,
    method,
    forgetting_time,
    windup,
    track,
    plot_dir,
    svf_cut,
) -> None:
    """Refuse options that contradict each other, before anything is read."""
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
    if detect_changes and method not in _RECURSIVE:
        raise TendonarmError(
            f"--detect-changes needs a recursive method (--method rls or svf-rls), not {method!r}"
        )
    if detect_changes and model != "kv":
        raise TendonarmError("--detect-changes applies to --model kv, not --model " + model)
    if online is not None and not (model == "hc" and method in _RECURSIVE):
        raise TendonarmError("--online applies to --model hc with --method rls or svf-rls")
    if track is not None and model == "auto":
        raise TendonarmError("--track needs --model kv or hc (the model of the recursive track)")
    if contact_threshold is not None and not (contact_threshold > 0 and contact_threshold < 1e300):
        raise TendonarmError(
            f"--contact-threshold must be a positive torque [Nm], got {contact_threshold}"
        )
    if contact_threshold is not None and contact == "all":
        raise TendonarmError("--contact-threshold applies to --contact auto, not --contact all")


def _read_input(log: Path, time_col, angle_col, torque_col, *, degrees, resample):
    """``(t, q, tau, columns, data)`` of a CSV log or a simulate folder; warnings to stderr."""
    from tendonarm.io.logs import read_log

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if log.is_dir():
            given = [name for name, v, default in (
                ("--time", time_col, "time"), ("--angle", angle_col, "theta"),
                ("--torque", torque_col, "tau_ext"), ("--degrees", degrees, False),
                ("--resample", resample, False)) if v != default]  # fmt: skip
            if given:
                raise TendonarmError(
                    f"{', '.join(given)} do not apply to a simulate folder (its log.json names "
                    "the channels); leave them out"
                )
            t, q, tau, columns, data = _read_simulate_folder(log)
        else:
            data = read_log(
                log, time_col, angle_col, torque_col, degrees=degrees, resample=resample
            )
            t, q, tau, columns = data.t, data.q, data.tau, data.columns
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    return t, q, tau, columns, data


@click.command("identify")
@click.argument("log", type=click.Path(path_type=Path))
@click.option(
    "--model",
    type=click.Choice(["kv", "hc", "auto"]),
    default="kv",
    show_default=True,
    help="kv: Kelvin-Voigt; hc: Hunt-Crossley k d^n + lambda d^n dd; auto: the one that "
    "predicts held-out contacts better and has the lower BIC.",
)
@click.option(
    "--contact",
    type=click.Choice(["auto", "all"]),
    default="auto",
    show_default=True,
    help="auto: detect the contact segments and the sensor offset; all: the whole log is contact.",
)
@click.option(
    "--contact-threshold",
    type=float,
    default=None,
    metavar="NM",
    help="Contact begins above this offset-corrected torque [Nm] (default: 6 noise sigmas).",
)
@click.option(
    "--detect-changes",
    is_flag=True,
    help="Detect abrupt changes of the environment (rls, svf-rls) and reset the covariance.",
)
@click.option(
    "--online",
    type=click.Choice(["single-stage", "two-stage"]),
    default=None,
    help="On-line Hunt-Crossley estimator of --model hc with a recursive method "
    "[default: single-stage].",
)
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
    help="Write time, Ke, De, P_0, P_1, ... per sample (recursive methods; --model hc: "
    "time, k, n, lambda, q_c, torque_offset, state).",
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
@click.option(
    "--force-filter",
    type=float,
    default=None,
    metavar="HZ",
    help="Cut-off [Hz] of a first-order low-pass inside the force sensor (40 on the TU/e "
    "lever): the angle gets the same lag before the fit.",
)
def identify(
    log: Path,
    model: str,
    contact: str,
    contact_threshold: float | None,
    detect_changes: bool,
    online: str | None,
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
    force_filter: float | None,
) -> None:
    """Identify a contact model of the environment from LOG.

    LOG is a CSV file with a header row (default columns time [s], theta [rad],
    tau_ext [Nm]; others are ignored) or a `tendonarm simulate` output folder,
    whose measured contact channels are found from its log.json. The contact is
    entered towards +theta. Kelvin-Voigt: tau_ext = Ke (theta - q_c) + De
    dtheta/dt; Hunt-Crossley: k d^n + lambda d^n dd with d = theta - q_c > 0.
    Every result ends with a verdict, "good" or "poor: <reason>"; a poor one
    also prints one "warning: ..." line on stderr (the exit code stays 0).
    """
    _check_options(
        model, contact, contact_threshold, detect_changes, online, method, forgetting_time,
        windup, track, plot_dir, svf_cut,
    )  # fmt: skip
    t, q, tau, columns, data = _read_input(
        log, time_col, angle_col, torque_col, degrees=degrees, resample=resample
    )

    from tendonarm.ident.contact_ident import identify_contact

    result = identify_contact(
        t, q, tau, model=model, method=method, contact=contact,
        contact_threshold=contact_threshold, offset=offset, Tf=forgetting_time, windup=windup,
        svf_cut=svf_cut, detect_changes=detect_changes, online=online or "single-stage",
        force_filter=force_filter,
    )  # fmt: skip
    if data.resampled:
        result.notes.insert(
            0,
            f"the log's {data.n_raw} irregular samples were interpolated linearly onto a "
            f"uniform grid of {data.n_samples} samples at {data.T * 1e3:.4g} ms",
        )
    base = result.base
    tracked = result.online_run if result.online_run is not None else getattr(base, "track", None)
    if track is not None and tracked is None:
        raise TendonarmError("--track: this identification has no recursive track")

    # Outputs, each atomic, only after the identification succeeded.
    if track is not None:
        tracked.to_csv(track)
    if plot_dir is not None:
        from tendonarm.ident.contact_plot import plot_contact

        plot_dir.mkdir(parents=True, exist_ok=True)
        stem = log.stem if not log.is_dir() else log.resolve().name
        if base is not None and result.fit is None:
            _write_png(base.plot(), plot_dir / f"{stem}_{method}_fit.png")
            if base.residuals is not None:
                _write_png(base.residuals.plot(), plot_dir / f"{stem}_{method}_residuals.png")
        _write_png(plot_contact(result, title=stem), plot_dir / f"{stem}_contact.png")
    if as_json:
        out = result.to_dict()
        out["log"] = str(log)
        out["columns"] = list(columns)
        click.echo(json.dumps(out, allow_nan=False))
    else:
        click.echo(f"log         {log} ({data.n_samples} samples, T = {data.T * 1e3:.4g} ms)")
        click.echo(result.summary())
        if track is not None:
            click.echo(f"track       {track}")
        if plot_dir is not None:
            click.echo(f"figures     {plot_dir}")
    if result.verdict.warning:
        click.echo(f"warning: {result.verdict.warning}", err=True)
