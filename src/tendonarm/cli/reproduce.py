"""``tendonarm reproduce``: run the thesis's experiments and write one report.

``tendonarm reproduce [--out DIR] [--quick] [--only E1,E5]`` runs T1 and E1-E5
(:mod:`tendonarm.experiments`) with a progress bar per experiment on stderr,
then writes DIR/report.html, DIR/figures/*.png and DIR/results.json. The
folder is assembled beside DIR and swapped in only when complete
(:func:`tendonarm.io.atomic.atomic_dir`): an interrupted or failed run leaves
the previous report, or none.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import click

__all__ = ["reproduce"]


def _usual_permissions(folder: Path) -> None:
    """Give the report the permissions of ordinary files (the temporary ones are private)."""
    mask = os.umask(0)
    os.umask(mask)
    folder.chmod(0o777 & ~mask)
    for path in folder.rglob("*"):
        path.chmod((0o777 if path.is_dir() else 0o666) & ~mask)


@click.command("reproduce")
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("tendonarm-report"),
    show_default=True,
    help="Folder of the report (replaced atomically).",
)
@click.option("--quick", is_flag=True, help="Shorter runs (well under a minute in total).")
@click.option(
    "--only",
    default=None,
    metavar="IDS",
    help="Comma-separated experiments to run, e.g. E1,E5 (default: all).",
)
@click.option(
    "--seed",
    type=int,
    default=0,
    show_default=True,
    help="Seed of the sensor noise and excitations.",
)
@click.option("--strict", is_flag=True, help="Exit with code 1 if an acceptance check fails.")
@click.option("--quiet", is_flag=True, help="No progress bars or summary.")
def reproduce(
    out: Path, quick: bool, only: str | None, seed: int, strict: bool, quiet: bool
) -> None:
    """Reproduce the thesis's experiments (T1, E1-E6) into DIR/report.html."""
    from tqdm import tqdm

    from tendonarm.errors import ParameterError
    from tendonarm.experiments import select
    from tendonarm.io.atomic import atomic_dir
    from tendonarm.report import FigureRenderer, default_meta, write_report

    if seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {seed}")
    specs = select(only)
    started = time.perf_counter()  # the total includes the warm-up's compile
    results, walls = [], {}
    # the figures are drawn on the other core while the next experiment runs; the worker is
    # forked first, while this process is small (its peak RSS 241 MiB, this one's 504 MiB)
    with FigureRenderer() as renderer:
        if any(spec.id != "T1" for spec in specs):  # all but T1 run the loop
            from tendonarm.sim.startup import announce_compilation, warm_loop_cache

            if not quiet:
                announce_compilation("reproduce")
            warm_loop_cache(say=not quiet)  # a cold loop compiles on two cores
        with atomic_dir(out) as tmp:
            for spec in specs:
                bar = tqdm(
                    total=100,
                    desc=f"{spec.id} {spec.title[:40]}",
                    unit="%",
                    file=sys.stderr,
                    disable=quiet,
                    leave=True,
                    bar_format="{desc:<46} {percentage:3.0f}%|{bar:24}| {elapsed}",
                )

                def progress(fraction: float, bar=bar) -> None:
                    bar.update(round(100 * fraction) - bar.n)

                t0 = time.perf_counter()
                try:
                    results.append(spec.run(quick=quick, rng=seed, progress=progress))
                finally:
                    bar.close()
                walls[spec.id] = time.perf_counter() - t0
                renderer.submit(results[-1])
            meta = default_meta(quick=quick, rng=seed, wall_time_s=walls)
            write_report(tmp, results, meta, pngs=renderer.pngs(results))
            _usual_permissions(tmp)
    total = time.perf_counter() - started
    failed = [(r.id, name) for r in results for name, ok in r.checks().items() if not ok]
    if not quiet:
        for why in renderer.fallbacks:
            click.echo(f"figures drawn in this process instead: {why}", err=True)
        for r in results:
            checks = r.checks()
            n_ok = sum(checks.values())
            click.echo(f"{r.id}: {n_ok}/{len(checks)} checks passed ({walls[r.id]:.1f} s)")
        for rid, name in failed:
            click.echo(f"  {rid} check failed: {name}")
        click.echo(
            f"wrote {out}/report.html, {out}/results.json, {out}/figures/*.png in {total:.1f} s"
        )
    if strict and failed:
        sys.exit(1)
