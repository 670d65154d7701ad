"""``tendonarm sweep``: a parameter sweep on dask.distributed, one row per run."""

from __future__ import annotations

import os
from pathlib import Path

import click

from tendonarm._interrupt import exit_interrupted


class _NeedsSweepExtra(click.Command):
    """A command that first checks the ``sweep`` extra is installed (``--help`` works without)."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if not {"-h", "--help"} & set(args):
            from tendonarm.errors import TendonarmError
            from tendonarm.sweeps import missing_dependency

            missing = missing_dependency()
            if missing:
                raise TendonarmError(missing)
        return super().parse_args(ctx, args)


@click.command("sweep", cls=_NeedsSweepExtra)
@click.argument("source", metavar="PRESET_OR_TOML")
@click.option(
    "--grid",
    "grid",
    multiple=True,
    required=True,
    metavar="KEY=V1,V2,...",
    help="A dotted parameter and its values, e.g. environment.Ke=2,4,8 (repeatable: every "
    "combination is run).",
)
@click.option("--seeds", type=int, default=1, show_default=True, help="Seeds per combination.")
@click.option("--duration", type=float, default=None, help="Simulated time per run [s].")
@click.option(
    "--workers", type=int, default=None, help="Processes of a local cluster (default: the cores)."
)
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="A running dask scheduler (tcp://host:8786) instead of a local cluster.",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Folder of results.parquet and summary.png; runs already there are skipped.",
)
@click.option("--block-size", type=int, default=None, help="Runs per task (default: automatic).")
@click.option("--no-figure", is_flag=True, help="Skip summary.png.")
@click.option("--quiet", is_flag=True, help="No progress bar or summary.")
def sweep(
    source: str,
    grid: tuple[str, ...],
    seeds: int,
    duration: float | None,
    workers: int | None,
    scheduler: str | None,
    out: Path,
    block_size: int | None,
    no_figure: bool,
    quiet: bool,
) -> None:
    """Run PRESET_OR_TOML over a grid of parameters and seeds on dask; write DIR/results.parquet.

    Each task runs a block of scenarios through the compiled batch driver; a
    finished block is saved at once, so a sweep that is interrupted or loses a
    worker resumes where it stopped when the same command is run again (Ctrl-C
    writes every finished row into results.parquet first). A run is keyed by
    its parameters, the tendonarm version and the kernels' source hash, so a
    rerun after an upgrade simulates every run again. Needs the sweep extra:
    pip install "tendonarm[sweep]".
    """
    from tendonarm.errors import ParameterError

    if block_size is not None and block_size < 1:
        raise ParameterError(f"--block-size must be a positive integer, got {block_size}")
    os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")
    from tendonarm.sweeps import sweep as run

    try:
        df = run(
            source,
            list(grid),
            seeds=seeds,
            duration=duration,
            workers=workers,
            scheduler=scheduler,
            out=out,
            progress=not quiet,
            block_size=block_size,
            figure=not no_figure,
        )
    except KeyboardInterrupt:
        # unlike other commands a sweep keeps what it finished: say so, and how to resume
        click.echo(
            f"interrupted; the finished runs are saved in {out / 'results.parquet'}, run the "
            "same command to complete the sweep",
            err=True,
        )
        exit_interrupted()
    if not quiet:
        n_div = int(df["diverged"].sum())
        a = df.attrs
        click.echo(
            f"{len(df)} runs ({a['ran']} simulated now, {a['reused']} found in {out}); "
            f"{n_div} diverged; {a['wall_time_s']:.1f} s; wrote {out}/results.parquet"
            + ("" if no_figure else ", summary.png")
        )
