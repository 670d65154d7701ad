"""``tendonarm presets`` and ``tendonarm simulate``."""

from __future__ import annotations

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
@click.option("--quiet", is_flag=True, help="No progress bar or summary.")
def simulate(
    source: str,
    duration: float | None,
    out: Path | None,
    seed: int | None,
    no_figures: bool,
    quiet: bool,
) -> None:
    """Simulate a preset or a TOML scenario; write DIR/log.csv, DIR/log.json, DIR/figures/*.png."""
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
    out = out or Path("tendonarm-out") / params.name
    from tendonarm.sim import simulate as run  # numba loads only for a valid scenario

    started = time.perf_counter()
    res = run(params, progress=not quiet and params.duration > 2.0)
    res.save(out, figures=not no_figures)
    if not quiet:
        wall = time.perf_counter() - started
        n_inf = res.meta["n_infeasible"]
        click.echo(
            f"{params.name}: {params.duration:g} s simulated in {wall:.2f} s; "
            f"{n_inf} infeasible tension commands; wrote {out}/log.csv, log.json"
            + ("" if no_figures else ", figures/*.png")
        )
        for note in res.meta.get("notes", ()):
            click.echo(f"note: {note}")
