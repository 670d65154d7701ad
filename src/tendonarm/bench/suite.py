"""Run every benchmark and collect a :class:`~tendonarm.bench.harness.BenchReport`.

By default (``isolated=True``) the benchmark runs against a frozen copy of
the sources with its own, initially empty kernel cache
(:func:`~tendonarm.bench.harness.package_snapshot`):

1. the cold-compile probe compiles every kernel into that cache (measured),
   then the cached probe loads them (measured);
2. the in-process figures (closed loop, batch, RLS, off-line fits) are
   measured in one subprocess that imports the copy, so its kernels come
   from that cache and nothing is compiled twice;
3. the start-up figure runs ``tendonarm simulate`` on the copy, warm.

The user's own kernel cache is neither used nor invalidated, and an edit of
the live sources during the benchmark changes nothing.
"""

from __future__ import annotations

import contextlib
import time

from tendonarm.bench.harness import BenchReport, Figure, package_snapshot, run_probe

__all__ = ["EXTERNAL", "IN_PROCESS", "PARTS", "measure", "run_benchmarks"]

#: benchmark parts in report order
PARTS = ("closed_loop", "batch", "rls", "offline", "sweep", "compile", "startup", "end_to_end",
         "rig")  # fmt: skip
#: the parts measured inside one Python process
IN_PROCESS = ("closed_loop", "batch", "rls", "offline", "sweep")
#: where the baselines that need MuJoCo or padasip are (the repository, not the package)
EXTERNAL = (
    "MuJoCo and padasip baselines: from a checkout, `pip install mujoco padasip` then "
    "`python -m benchmarks.external`"
)


def measure(
    quick: bool = False,
    progress: bool = False,
    *,
    parts=IN_PROCESS,
    batch_runs: int | None = None,
    n_jobs: int | None = None,
) -> tuple[list[Figure], list[str]]:
    """The in-process figures, measured in this process against the imported sources.

    Returns
    -------
    (figures, notes)
    """
    from tendonarm.bench import batch_bench, ident_bench, loop_bench

    figures: list[Figure] = []
    notes: list[str] = []
    if "closed_loop" in parts:
        figures += loop_bench.bench_closed_loop(quick, progress)
    if "batch" in parts:
        figures += batch_bench.bench_batch(quick, progress, n_runs=batch_runs, n_jobs=n_jobs)
    if "rls" in parts:
        if ident_bench.recursive_available():
            figures += ident_bench.bench_rls(quick, progress)
        else:
            notes.append("tendonarm.ident.recursive is not available: RLS not measured")
    if "offline" in parts:
        if ident_bench.offline_available():
            figures += ident_bench.bench_offline(quick, progress)
        else:
            notes.append("tendonarm.ident.offline is not available: fits not measured")
    if "sweep" in parts:
        from tendonarm.bench import scale_bench

        missing = scale_bench.sweep_missing()
        if missing is None:
            figures += scale_bench.bench_sweep(quick, progress)
        else:
            notes.append(f"sweep not measured: {missing}")
    return figures, notes


def run_benchmarks(
    quick: bool = False,
    progress: bool = False,
    *,
    parts=PARTS,
    batch_runs: int | None = None,
    n_jobs: int | None = None,
    isolated: bool = True,
) -> BenchReport:
    """Measure every figure of issue 6 with its baselines.

    Parameters
    ----------
    quick : bool
        Fewer repeats and smaller problems (an 8-run batch, shorter loops),
        scaled to the same measures.
    progress : bool
        Report progress on stderr.
    parts : sequence of str
        Which parts of :data:`PARTS` to run.
    batch_runs : int, optional
        Runs of the batch benchmark (scaled to 1000); default 1000, quick 8.
    n_jobs : int, optional
        Threads of the batch; default all usable cores.
    isolated : bool
        Run against a frozen copy of the sources (module docstring); False
        measures the in-process parts in this process and the start-up, end-to-end
        and rig parts on the live sources, all with the user's kernel cache
        (compiled first if needed); the cold compile still gets a copy and an empty
        cache of its own.

    Returns
    -------
    BenchReport
    """
    from tendonarm.bench import loop_bench
    from tendonarm.bench._progress import step

    parts = tuple(parts)
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f"unknown benchmark parts {sorted(unknown)}; parts: {', '.join(PARTS)}")
    report = BenchReport(quick=quick)
    t0 = time.perf_counter()
    inproc = [p for p in IN_PROCESS if p in parts]
    # in process, the subprocess figures (start-up, end to end, the rig) run the live tree
    # with the user's kernel cache too; a cold compile always needs a snapshot of its own
    with package_snapshot() if isolated else contextlib.nullcontext({}) as env:
        if "compile" in parts:
            report.add(*loop_bench.bench_compile(quick, progress, env if isolated else None))
        elif isolated and (inproc or "startup" in parts or "end_to_end" in parts):
            with step("compiling the kernels of the frozen copy (not measured)", progress):
                run_probe("compile", env=env)
        if inproc:
            if isolated:
                args = [
                    f"parts={','.join(inproc)}",
                    f"quick={int(quick)}",
                    f"progress={int(progress)}",
                ]
                if batch_runs is not None:
                    args.append(f"batch_runs={batch_runs}")
                if n_jobs is not None:
                    args.append(f"n_jobs={n_jobs}")
                out = run_probe("measure", *args, env=env, stream_stderr=True)
                figures = [Figure.from_dict(d) for d in out["figures"]]
                report.notes.extend(out["notes"])
            else:
                figures, notes = measure(
                    quick, progress, parts=inproc, batch_runs=batch_runs, n_jobs=n_jobs
                )
                report.notes.extend(notes)
            # in-process figures first, as in PARTS
            report.figures[0:0] = figures
        if "startup" in parts:
            report.add(*loop_bench.bench_startup(quick, progress, env))
        if "end_to_end" in parts:
            from tendonarm.bench import scale_bench

            report.add(*scale_bench.bench_end_to_end(quick, progress, env))
        if "rig" in parts:
            from tendonarm.bench import rig_bench

            report.add(*rig_bench.bench_rig(quick, progress, env))
    if isolated:
        report.notes.append(
            "measured on a frozen copy of the sources with its own kernel cache (compiled once "
            "by the cold-compile probe), in subprocesses"
        )
    report.notes.append(EXTERNAL)
    report.notes.append(
        "speed-ups are tendonarm over the baseline (>1: tendonarm faster); times are wall "
        "times on a machine that may be shared, so minima of repeats are reported"
    )
    report.wall_s = time.perf_counter() - t0
    return report
