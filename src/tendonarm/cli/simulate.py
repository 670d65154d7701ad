"""``tendonarm presets`` and ``tendonarm simulate``."""

from __future__ import annotations

import os
import time
from pathlib import Path

import click

from tendonarm.errors import ParameterError


@click.command("presets")
def presets() -> None:
    """List the named presets (usable wherever a PRESET_OR_TOML is asked)."""
    from tendonarm.presets import list_presets

    for spec in list_presets():
        p = spec.factory()
        click.echo(f"{spec.name:10s} N={p.n_joints} M={p.n_tendons}  {spec.summary}")


@click.command("simulate")
@click.argument("source", metavar="PRESET_OR_TOML", default="arm1x2")
@click.option(
    "--duration", type=float, default=None, help="Simulated time [s] (default: the scenario's)."
)
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder (default: ./tendonarm-out/NAME).",
)
@click.option("--seed", type=int, default=None, help="Seed of the sensor noise.")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["parquet", "csv"]),
    default="parquet",
    show_default=True,
    help="Log format: log.parquet (compressed, columnar) or log.csv.",
)
@click.option(
    "--log-every",
    type=int,
    default=1,
    metavar="N",
    help="Log every Nth control period (default every one).",
)
@click.option(
    "--channels",
    default=None,
    metavar="GROUPS",
    help="Channel groups to log, comma separated (e.g. q,f,tau_ext); default all.",
)
@click.option(
    "--precision",
    type=click.Choice(["single", "double"]),
    default=None,
    help="Parquet storage of the channels: single (float32, default) or double (bit-exact).",
)
@click.option("--quiet", is_flag=True, help="No progress bar or summary.")
def simulate(
    source: str,
    duration: float | None,
    out: Path | None,
    seed: int | None,
    no_figures: bool,
    fmt: str,
    log_every: int,
    channels: str | None,
    precision: str | None,
    quiet: bool,
) -> None:
    """Simulate a preset or a TOML scenario; write DIR/log.parquet (or log.csv), DIR/log.json,
    DIR/figures/*.png, streaming the log to disk as it is simulated."""
    from tendonarm.config import load_system

    params = load_system(source)
    changes = {}
    if duration is not None:
        if not duration > 0:
            raise ParameterError(f"--duration must be > 0 s, got {duration}")
        changes["duration"] = duration
    if seed is not None:
        if seed < 0:
            raise ParameterError(f"--seed must be >= 0, got {seed}")
        changes["seed"] = seed
    if changes:
        params = params.replace(**changes)
    groups = None
    if channels is not None:
        groups = [g.strip() for g in channels.split(",") if g.strip()]
        if not groups:
            raise ParameterError("--channels needs at least one group, e.g. --channels q,f")
    out = out or Path("tendonarm-out") / params.name
    # the process ends after this run: let pyarrow allocate from the C heap, which hands
    # freed chunk buffers back (its default pool keeps them), unless the user chose a pool
    os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")
    from tendonarm.sim.startup import announce_compilation
    from tendonarm.sim.stream import simulate_to  # numba loads only for a valid scenario

    started = time.perf_counter()
    if not quiet:
        announce_compilation("simulate")
    res = simulate_to(
        params,
        out,
        fmt=fmt,
        log_every=log_every,
        channels=groups,
        precision=precision,
        figures=not no_figures,
        progress=not quiet and params.duration > 2.0,
    )
    if not quiet:
        wall = time.perf_counter() - started
        n_inf = res.meta["n_infeasible"]
        click.echo(
            f"{params.name}: {params.duration:g} s simulated in {wall:.2f} s; "
            f"{n_inf} infeasible tension commands; wrote {out}/{res.path.name}, log.json"
            + ("" if no_figures else ", figures/*.png")
        )
        for note in res.meta.get("notes", ()):
            click.echo(f"note: {note}")
        estimate = res.online_estimate if "online_estimate" in res.meta else None
        if estimate is not None:
            from tendonarm.sim.simulator import ENV_UNITS

            click.echo(estimate.summary(ENV_UNITS[params.environment.kind]))
