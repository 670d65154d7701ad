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
from dataclasses import dataclass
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


@dataclass(frozen=True)
class _FolderInput:
    """What a simulate folder's contact is: its kind, units and what to say about it.

    ``kind`` is the environment kind ("joint", "wall" or "object"); ``units``
    those of the angle and force columns; ``notes`` go into the result;
    ``contact_angle`` the surface angle of a joint contact [rad] (sign-flipped with
    the angle), so that its contacts are where the angle is beyond it.
    """

    kind: str
    units: tuple[str, str]
    notes: tuple[str, ...] = ()
    contact_angle: float | None = None

    @property
    def task_space(self) -> bool:
        """A Cartesian contact: penetration [m] and normal force [N]."""
        return self.kind != "joint"


#: The flag of each parameter of :func:`tendonarm.ident.identify_contact` that messages name.
_FLAGS = {
    "model": "--model", "method": "--method", "contact": "--contact",
    "contact_threshold": "--contact-threshold", "detect_changes": "--detect-changes",
    "online": "--online", "Tf": "--forgetting-time", "windup": "--windup",
    "svf_cut": "--svf-cut", "offset": "--offset", "force_filter": "--force-filter",
    "intervals": "--intervals",
}  # fmt: skip


def _flag(name: str, value: str | None) -> str:
    """A parameter of a library message as this command's flag (``--model kv``, ``--offset``)."""
    flag = _FLAGS[name]
    return flag if value in (None, "True") else f"{flag} {value}"


def _read_simulate_folder(folder: Path):
    """The measured contact channels of a ``tendonarm simulate`` output folder.

    Reads ``log.json`` (the environment and the channel names) and the log
    (``log.parquet`` or ``log.csv``, through :func:`tendonarm.sim.logged.read_log_folder`):
    for a joint contact the measured angle ``q_meas_<j>`` [rad] and torque
    ``tau_ext_meas_<j>`` [Nm] of the contact joint (sign-flipped for a contact on
    the negative side, so that the contact is entered towards +q) and its known
    surface angle ``environment.q_c``; for a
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
        surface = sign * float(env["q_c"])
    elif kind in ("wall", "object"):
        angle, torque, sign, surface = "penetration", "F_n_meas", 1.0, None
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
    online = (meta.get("meta") or {}).get("online_estimate")
    if isinstance(online, dict) and "verdict" in online:
        from tendonarm.sim.online_estimate import OnlineEstimate

        units = (channels.get("Ke_hat", ""), channels.get("De_hat", ""))
        est = OnlineEstimate.from_dict(online).summary(units)
        notes.append(f"the run's {est} (log.json meta.online_estimate; beside this fit)")
    data = read_log_folder(folder, time_col, angle, torque)
    info = _FolderInput(kind, (channels[angle], channels[torque]), tuple(notes), surface)
    return data.t, sign * data.q, sign * data.tau, (time_col, angle, torque), data, info


def _object_moved(folder: Path, result):
    """The result, judged poor if the object of a simulate folder moved during contact
    (:func:`tendonarm.ident.pipeline.judgement.moved_object`; ``object_s`` is in every
    simulate log of an object)."""
    from tendonarm.ident.pipeline.judgement import moved_object
    from tendonarm.sim.logged import load

    res = load(folder)
    if "object_s" not in res.channels:
        return result
    return moved_object(result, res.time, res["object_s"])


def _check_outputs(model, method, track, plot_dir) -> None:
    """Refuse output options that cannot be written, before anything is read."""
    if track is not None and method not in _RECURSIVE:
        raise TendonarmError(
            f"--track needs a recursive method (--method rls or svf-rls), not {method!r}"
        )
    if plot_dir is not None and plot_dir.exists() and not plot_dir.is_dir():
        raise TendonarmError(f"--plot {plot_dir} exists and is not a folder")
    if track is not None and track.exists() and track.is_dir():
        raise TendonarmError(f"--track {track} is a folder; give a CSV file name")
    if track is not None and model == "auto":
        raise TendonarmError("--track needs --model kv or hc (the model of the recursive track)")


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


def _run_paths(logs: tuple[Path, ...]) -> list[Path]:
    """The runs: the LOGs given, or the CSV logs of one folder that has no log.json."""
    if len(logs) == 1 and logs[0].is_dir() and not (logs[0] / "log.json").is_file():
        found = sorted(logs[0].glob("*.csv"))
        if len(found) > 1:
            return found
    return list(logs)  # one folder: a simulate folder (or refused as one without log.json)


def _kind_of(path: Path) -> str:
    """A run's contact kind before it is read: a CSV log is a joint contact; a simulate
    folder's log.json names its environment (an unreadable one is refused when read)."""
    if not path.is_dir():
        return "joint"
    try:
        meta = json.loads((path / "log.json").read_text(encoding="utf-8"))
        kind = meta["params"]["environment"]["kind"]
    except (OSError, ValueError, KeyError, TypeError):
        return "joint"
    return "joint" if kind == "joint" else "Cartesian"


def _identify_runs(runs, model, method, *, contact, offset, as_json, track, plot_dir,
                   force_filter, contact_threshold, columns, degrees, resample,
                   others) -> None:  # fmt: skip
    """Several runs of one material (``identify_contact`` on a list of logs)."""
    from tendonarm.ident.options import OptionError
    from tendonarm.ident.pipeline import check_options, identify_contact
    from tendonarm.ident.pipeline.identify import check_runs

    if track is not None or plot_dir is not None:
        raise TendonarmError("--track and --plot take one run; leave them out for several")
    given = [_FLAGS[k] for k, v in others.items() if v not in (None, False, "bounded")]
    if given:
        raise TendonarmError(
            f"{', '.join(given)} do not apply to several runs (fitted off-line, --method ls, "
            "sandwich intervals)"
        )
    try:
        check_options(model if model != "auto" else "kv", method, contact=contact,
                      contact_threshold=contact_threshold)  # fmt: skip
        check_runs([None, None], model, method, contact=contact, offset=offset)
        for path in runs:
            if not path.exists():
                raise TendonarmError(f"{path}: no such file or folder (a run of several)")
        kinds = {p: _kind_of(p) for p in runs}
        if len(set(kinds.values())) > 1:
            listed = ", ".join(f"{p.name} ({k})" for p, k in kinds.items())
            raise TendonarmError(
                f"the runs are of different kinds ({listed}): several runs must be trials of "
                "one contact (all joint, or all Cartesian)"
            )
        read = [(p, *_read_input(p, *columns, degrees=degrees, resample=resample)) for p in runs]
        task_space = next(iter(kinds.values())) != "joint"
        names = [p.stem if not p.is_dir() else p.resolve().name for p in runs]
        # each simulate folder's own surface angle, as for one run (not with a threshold)
        angles = [None if info is None or contact_threshold is not None else info.contact_angle
                  for *_, info in read]  # fmt: skip
        result = identify_contact(
            [(t, q, tau) for _, t, q, tau, *_ in read], model=model, method=method,
            force_filter=force_filter, contact_threshold=contact_threshold,
            surface_known=task_space, names=names,
            contact_angle=angles if any(a is not None for a in angles) else None,
        )  # fmt: skip
    except OptionError as exc:
        raise TendonarmError(exc.render(_flag)) from None
    if as_json:
        from tendonarm.ident.numerics import jsonable

        out = jsonable(result.to_dict())
        out["logs"] = [str(p) for p in runs]
        click.echo(json.dumps(out, allow_nan=False))
    else:
        for p, _, _, _, _, data, _ in read:
            click.echo(f"log         {p} ({data.n_samples} samples, T = {data.T * 1e3:.4g} ms)")
        unit = "N/m" if task_space else "Nm/rad"
        click.echo(result.summary(unit))
    if not result.good:
        click.echo(f"warning: {result.consistency['verdict']}", err=True)


@click.command("identify")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--model",
    type=click.Choice(["kv", "hc", "sls", "hcu", "zhc", "auto"]),
    default="kv",
    show_default=True,
    help="kv: Kelvin-Voigt; hc: Hunt-Crossley k d^n + lambda d^n dd; sls: standard linear "
    "solid (Zener); hcu: Hunt-Crossley with Lankarani-Nikravesh unloading; zhc: Zener with a "
    "Hunt-Crossley spring, read with the force sensor's inertia J_s; auto: every one "
    "compared on held-out contacts, a richer one kept only when 5 % better there and "
    "determined. Several runs: kv, sls, hcu or zhc.",
)
@click.option(
    "--intervals",
    type=click.Choice(["sandwich", "bootstrap"]),
    default="sandwich",
    show_default=True,
    help="95 % intervals: sandwich (coloured residuals, blocks within contacts) or a "
    "bootstrap of whole contact segments (200 refits, at least 5 contacts).",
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
    logs: tuple[Path, ...],
    intervals: str,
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
    """Identify a contact model of the environment from LOG, or one material from several.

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

    Several LOGs (or one folder of CSV logs without a log.json) are trials of one
    material: one law (--model kv, sls, hcu or zhc) is fitted to all of them with each
    run's own contact angles and sensor offset; printed: each run, the shared fit,
    the leave-one-run-out spread and a consistency verdict.
    """
    from tendonarm.ident.options import OptionError
    from tendonarm.ident.pipeline import check_options, identify_contact

    runs = _run_paths(logs)
    if len(runs) > 1:
        _identify_runs(
            runs,
            model,
            method,
            contact=contact,
            offset=offset,
            as_json=as_json,
            track=track,
            plot_dir=plot_dir,
            force_filter=force_filter,
            contact_threshold=contact_threshold,
            columns=(time_col, angle_col, torque_col),
            degrees=degrees,
            resample=resample,
            others=dict(
                detect_changes=detect_changes,
                online=online,
                Tf=forgetting_time,
                windup=windup,
                svf_cut=svf_cut,
                intervals=None if intervals == "sandwich" else intervals,
            ),
        )
        return
    log = runs[0]
    _check_outputs(model, method, track, plot_dir)
    options = dict(
        contact=contact, contact_threshold=contact_threshold, detect_changes=detect_changes,
        online=online, Tf=forgetting_time, windup=windup, svf_cut=svf_cut,
    )  # fmt: skip
    try:
        check_options(model, method, **options)
        t, q, tau, columns, data, info = _read_input(
            log, time_col, angle_col, torque_col, degrees=degrees, resample=resample
        )
        task_space = info is not None and info.task_space
        surface = None if info is None or contact_threshold is not None else info.contact_angle
        result = identify_contact(
            t, q, tau, model=model, method=method, offset=offset, force_filter=force_filter,
            surface_known=task_space, intervals=intervals, contact_angle=surface, **options,
        )  # fmt: skip
    except OptionError as exc:
        raise TendonarmError(exc.render(_flag)) from None
    before = []
    if data.resampled:
        before.append(
            f"the log's {data.n_raw} irregular samples were interpolated linearly onto a "
            f"uniform grid of {data.n_samples} samples at {data.T * 1e3:.4g} ms"
        )
    if info is not None:
        before += info.notes
        if info.kind == "object":
            result = _object_moved(log, result)
    result = result.with_notes(before)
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
        units = (result.units.angle, result.units.torque)
        _write_png(plot_contact(result, title=stem, units=units), plot_dir / f"{stem}_contact.png")
    if as_json:
        out = result.to_dict()
        out["log"] = str(log)
        out["columns"] = list(columns)
        click.echo(json.dumps(out, allow_nan=False))
    else:
        click.echo(f"log         {log} ({data.n_samples} samples, T = {data.T * 1e3:.4g} ms)")
        if info is not None:
            click.echo(
                f"channels    {columns[1]} [{info.units[0]}], {columns[2]} [{info.units[1]}] "
                f"({info.kind} contact)"
            )
        click.echo(result.summary())
        if track is not None:
            click.echo(f"track       {track}")
        if plot_dir is not None:
            click.echo(f"figures     {plot_dir}")
    if not result.verdict.good:
        click.echo(f"warning: {result.verdict.warning_in(_flag)}", err=True)
