"""Benchmarks: tendonarm's kernels against baselines doing the same work.

``tendonarm bench`` runs :func:`run_benchmarks`; every figure is measured with
its baselines in the same run, on what a user has installed (numpy, scipy,
plain Python, the same source uncompiled). The developers' lab is not part of
the package: the comparisons with MuJoCo and padasip (``python -m
benchmarks.external``) and the profile of a control period (``python -m
benchmarks.profile_loop``) live in the repository's top-level ``benchmarks/``
and run from a checkout. Modules:

- :mod:`~tendonarm.bench.suite`: runs the parts below and collects the report;
- :mod:`~tendonarm.bench.harness`: figures with their baselines, repeats, the
  frozen copy of the sources that compile-time probes import, the report;
- :mod:`~tendonarm.bench.loop_bench`: closed loop, compile time, start-up;
- :mod:`~tendonarm.bench.batch_bench`: :func:`~tendonarm.sim.batch.simulate_batch`
  against a Python loop over :func:`~tendonarm.sim.simulate`;
- :mod:`~tendonarm.bench.ident_bench`: RLS and the off-line fits;
- :mod:`~tendonarm.bench.baselines`: numpy and plain-Python RLS and fits;
- :mod:`~tendonarm.bench.scale_bench`: the command line end to end, sweeps;
- :mod:`~tendonarm.bench.probe`: the measurements that need a fresh interpreter
  (compile times, the uncompiled loop, the in-process figures on a frozen copy).
"""

from __future__ import annotations

__all__ = ["run_benchmarks"]


def run_benchmarks(*args, **kwargs):
    """Run every benchmark; see :func:`tendonarm.bench.suite.run_benchmarks`.

    Parameters
    ----------
    *args, **kwargs
        The arguments of :func:`tendonarm.bench.suite.run_benchmarks`.

    Returns
    -------
    BenchReport
        Every figure with its baselines.
    """
    from tendonarm.bench.suite import run_benchmarks as run

    return run(*args, **kwargs)
