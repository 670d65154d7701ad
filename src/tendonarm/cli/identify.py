"""``tendonarm identify``: a contact model of the environment from a CSV log or a simulate folder.

Every bad input (a malformed log, a missing column, an option that does not fit
the method) is a :class:`~tendonarm.errors.TendonarmError`: the command group
prints it as one line ``error: ...`` and exits with code 2. All output files are
written atomically, after the identification has succeeded, so a failed run
leaves none behind.
"""

from __future__ import annotations

import dataclasses
import json
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np

from tendonarm.errors import TendonarmError

__all__ = ["identify"]

_RECURSIVE = ("rls", "svf-rls")


def _write_png(fig, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from tendonarm.io.atomic import atomic_file

    FigureCanvasAgg(fig)
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)


@dataclass(frozen=True)
class _FolderInput:
    """What a simulate folder's contact is: its kind, units and what to say about it.

    ``kind`` is the environment kind ("joint", "wall" or "object"); ``units``
    those of the angle and force columns; ``notes`` go into the result.
    """

    kind: str
    units: tuple[str, str]
    notes: tuple[str, ...] = ()

    @property
    def task_space(self) -> bool:
        """A Cartesian contact: penetration [m] and normal force [N]."""
        return self.kind != "joint"


#: Units of the reported parameters, joint (Nm, rad) and Cartesian (N, m) contacts.
_UNITS = {
    False: {"Ke": "Nm/rad", "De": "Nm s/rad", "k": "Nm/rad^n", "n": "-",
            "lambda": "Nm s/rad^(n+1)", "q_c": "rad", "torque_offset": "Nm"},
    True: {"Ke": "N/m", "De": "N s/m", "k": "N/m^n", "n": "-", "lambda": "N s/m^(n+1)",
           "q_c": "m", "torque_offset": "N"},
}  # fmt: skip

# the summary's joint units, most specific first, as a Cartesian contact states them
_TASK_SPACE_TEXT = (
    (re.compile(r"Nm s/rad\^\(n\+1\)"), "N s/m^(n+1)"),
    (re.compile(r"Nm/rad\^n"), "N/m^n"),
    (re.compile(r"Nm s/rad"), "N s/m"),
    (re.compile(r"Nm/rad"), "N/m"),
    (re.compile(r"\bNm\b"), "N"),
    (re.compile(r"\brad\b(?!/s)"), "m"),  # rad/s is the SVF's bandwidth, a frequency
    (re.compile(r"\btorque\b"), "force"),
)


def _in_task_space(text: str) -> str:
    """The summary of a joint-level identification, in a Cartesian contact's units."""
    for pattern, unit in _TASK_SPACE_TEXT:
        text = pattern.sub(unit, text)
    return text


def _read_simulate_folder(folder: Path):
    """The measured contact channels of a ``tendonarm simulate`` output folder.

    Reads ``log.json`` (the environment and the channel names) and the log
    (``log.parquet`` or ``log.csv``, through :func:`tendonarm.sim.logged.read_log_folder`):
    for a joint contact the measured angle ``q_meas_<j>`` [rad] and torque
    ``tau_ext_meas_<j>`` [Nm] of the contact joint (sign-flipped for a contact on
    the negative side, so that the contact is entered towards +q); for a
    Cartesian contact (a wall or an object) the force sensor's normal force
    ``F_n_meas`` [N] and the measured ``penetration`` [m] (the joint encoders
    through the forward kinematics, from the surface's known place; see
    :data:`tendonarm.control.spec.CHANNEL_DESCRIPTIONS`), whichever force the
    run's controller used. Returns ``(t, q, tau, columns, data, input)``.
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
        kind = env.get("kind")
        force_estimate = meta["params"].get("controller", {}).get("force_estimate", "sensor")
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise LogFormatError(f"{side_car} is not a tendonarm log sidecar ({exc})") from None
    notes: list[str] = []
    if kind == "joint":
        j = int(env["joint"]) + 1
        angle, torque = f"q_meas_{j}", f"tau_ext_meas_{j}"
        sign = 1.0 if float(env.get("side", 1)) > 0 else -1.0
    elif kind in ("wall", "object"):
        angle, torque, sign = "penetration", "F_n_meas", 1.0
        if force_estimate == "observer":
            notes.append(
                "the force is the sensor's F_n_meas; this run's controller pressed with the "
                "workspace observer's estimate F_n_hat (controller.force_estimate = observer)"
            )
    else:
        raise LogFormatError(
            f"{side_car}: the environment kind {kind!r} has no contact to identify"
        )
    missing = [c for c in (angle, torque) if c not in channels]
    if missing:
        raise LogFormatError(
            f"{side_car}: the {kind} contact needs the channels {', '.join(missing)}, which this "
            "log does not have (it was written before they were logged: simulate it again)"
        )
    data = read_log_folder(folder, time_col, angle, torque)
    info = _FolderInput(kind, (channels[angle], channels[torque]), tuple(notes))
    return data.t, sign * data.q, sign * data.tau, (time_col, angle, torque), data, info


#: Largest displacement of the object during contact, as a share of the penetration's span,
#: for which the penetration from the surface's first place still is the contact's own.
MOVED = 0.01


def _moved_object(folder: Path, result):
    """A poor verdict when the object moved during contact by more than MOVED of the
    penetration's span (``object_s`` is in every simulate log of an object), else None."""
    from tendonarm.ident.diagnostics.verdict import Verdict
    from tendonarm.sim.logged import load

    res = load(folder)
    if "object_s" not in res.channels or result.no_contact:
        return None
    t = res.time
    inside = np.zeros(t.size, bool)
    for t0, t1 in result.segmentation.times(result.t):
        inside |= (t >= t0) & (t <= t1)
    s = res["object_s"][inside]
    span = float(np.ptp(result.q[result.segmentation.index()]))
    moved = float(np.ptp(s)) if s.size else 0.0
    if not moved > MOVED * span:
        return None
    reason = (
        f"the object moved {moved:.3g} m during contact, {100 * moved / span:.0f} % of the "
        "penetration's span: the penetration is measured from the surface's first place, so "
        "Ke and De describe the contact in series with the object's motion"
    )
    warning = (
        "identify a movable object only while it stays put (environment.object_mass and "
        f"object_damping large) ({reason})"
    )
    return Verdict(f"poor: {reason}", warning, [reason, *result.verdict.reasons])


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
    """``(t, q, tau, columns, data, input)`` of a CSV log or a simulate folder (``input``:
    a :class:`_FolderInput`, None for a CSV log); warnings to stderr."""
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
            t, q, tau, columns, data, info = _read_simulate_folder(log)
        else:
            info = None
            data = read_log(
                log, time_col, angle_col, torque_col, degrees=degrees, resample=resample
            )
            t, q, tau, columns = data.t, data.q, data.tau, data.columns
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    return t, q, tau, columns, data, info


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
    help="Contact begins above this offset-corrected torque [Nm; N for a Cartesian object] "
    "(default: 6 noise sigmas).",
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
    whose measured contact channels are found from its log.json: the contact
    joint's angle and torque, or for a Cartesian wall or object the measured
    penetration [m] and the force sensor's normal force F_n_meas [N] (then Ke
    is in N/m, De in N s/m). The contact is entered towards +theta.
    Kelvin-Voigt: tau_ext = Ke (theta - q_c) + De dtheta/dt; Hunt-Crossley:
    k d^n + lambda d^n dd with d = theta - q_c > 0.
    Every result ends with a verdict, "good" or "poor: <reason>"; a poor one
    also prints one "warning: ..." line on stderr (the exit code stays 0).
    """
    _check_options(
        model, contact, contact_threshold, detect_changes, online, method, forgetting_time,
        windup, track, plot_dir, svf_cut,
    )  # fmt: skip
    t, q, tau, columns, data, info = _read_input(
        log, time_col, angle_col, torque_col, degrees=degrees, resample=resample
    )
    task_space = info is not None and info.task_space

    from tendonarm.ident.pipeline.identify import identify_contact

    result = identify_contact(
        t, q, tau, model=model, method=method, contact=contact,
        contact_threshold=contact_threshold, offset=offset, Tf=forgetting_time, windup=windup,
        svf_cut=svf_cut, detect_changes=detect_changes, online=online or "single-stage",
        force_filter=force_filter, surface_known=task_space,
    )  # fmt: skip
    if info is not None:
        result.notes[:0] = info.notes
        moved = _moved_object(log, result) if info.kind == "object" else None
        if moved is not None:
            result = dataclasses.replace(result, verdict=moved)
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
        from tendonarm.ident.diagnostics.contact_plot import plot_contact

        plot_dir.mkdir(parents=True, exist_ok=True)
        stem = log.stem if not log.is_dir() else log.resolve().name
        if base is not None and result.fit is None:
            _write_png(base.plot(), plot_dir / f"{stem}_{method}_fit.png")
            if base.residuals is not None:
                _write_png(base.residuals.plot(), plot_dir / f"{stem}_{method}_residuals.png")
        units = info.units if info is not None else ("rad", "Nm")
        _write_png(plot_contact(result, title=stem, units=units), plot_dir / f"{stem}_contact.png")
    if as_json:
        out = result.to_dict()
        out["log"] = str(log)
        out["columns"] = list(columns)
        out["units"] = {k: u for k, u in _UNITS[task_space].items() if k in out}
        click.echo(json.dumps(out, allow_nan=False))
    else:
        click.echo(f"log         {log} ({data.n_samples} samples, T = {data.T * 1e3:.4g} ms)")
        if info is not None:
            click.echo(
                f"channels    {columns[1]} [{info.units[0]}], {columns[2]} [{info.units[1]}] "
                f"({info.kind} contact)"
            )
        summary = result.summary()
        click.echo(_in_task_space(summary) if task_space else summary)
        if track is not None:
            click.echo(f"track       {track}")
        if plot_dir is not None:
            click.echo(f"figures     {plot_dir}")
    if result.verdict.warning:
        click.echo(f"warning: {result.verdict.warning}", err=True)
