"""``tendonarm bench``: speed of the compiled kernels against their baselines."""

from __future__ import annotations

import click

from tendonarm.errors import TendonarmError

__all__ = ["bench"]


@click.command("bench")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@click.option(
    "--quick",
    is_flag=True,
    help="Fewer repeats and a smaller batch, scaled to the same measures (about a minute).",
)
@click.option(
    "--only",
    "only",
    multiple=True,
    metavar="PART",
    help="Run only these parts (repeatable): closed_loop, batch, rls, offline, sweep, compile, "
    "startup, end_to_end.",
)
@click.option(
    "--batch-runs",
    type=int,
    default=None,
    metavar="N",
    help="Runs of the batch benchmark, scaled to 1000 (default 1000; 8 with --quick).",
)
@click.option(
    "--jobs", "n_jobs", type=int, default=None, help="Threads of the batch (default: all cores)."
)
@click.option(
    "--in-process",
    is_flag=True,
    help="Measure on the live sources with your kernel cache (closed loop, batch, RLS and "
    "fits in this process), instead of on a frozen copy (no compile run first; the cold "
    "compile still gets a copy of its own).",
)
@click.option("--no-progress", is_flag=True, help="No progress on stderr.")
def bench(
    as_json: bool,
    quick: bool,
    only: tuple[str, ...],
    batch_runs: int | None,
    n_jobs: int | None,
    in_process: bool,
    no_progress: bool,
) -> None:
    """Measure the closed loop, the batch, RLS, the off-line fits, compile time and start-up.

    Every figure is printed with its baselines measured in the same run (the
    same source uncompiled, numpy, plain Python, scipy, simulate_batch) and the
    speed-up; progress goes to stderr. The sweep figure needs the sweep extra.
    The comparisons with MuJoCo and padasip are not in the package: from a
    checkout, `python -m benchmarks.external`.
    """
    from tendonarm.bench.suite import PARTS, run_benchmarks

    bad = [p for p in only if p not in PARTS]
    if bad:
        raise TendonarmError(f"unknown part {bad[0]!r} for --only; parts: {', '.join(PARTS)}")
    if batch_runs is not None and batch_runs < 1:
        raise TendonarmError(f"--batch-runs must be >= 1, got {batch_runs}")
    if n_jobs is not None and n_jobs < 1:
        raise TendonarmError(f"--jobs must be >= 1, got {n_jobs}")
    report = run_benchmarks(
        quick=quick,
        progress=not no_progress,
        parts=only or PARTS,
        batch_runs=batch_runs,
        n_jobs=n_jobs,
        isolated=not in_process,
    )
    click.echo(report.to_json() if as_json else report.format_text())
