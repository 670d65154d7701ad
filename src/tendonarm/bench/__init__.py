"""Benchmarks: tendonarm's kernels against baselines doing the same work.

``tendonarm bench`` runs :func:`run_benchmarks`; every figure is measured with
its baselines in the same run. Modules:

- :mod:`~tendonarm.bench.suite`: runs the parts below and collects the report;
- :mod:`~tendonarm.bench.harness`: figures with their baselines, repeats, the
  frozen copy of the sources that compile-time probes import, the report;
- :mod:`~tendonarm.bench.loop_bench`: closed loop, compile time, start-up;
- :mod:`~tendonarm.bench.batch_bench`: :func:`~tendonarm.sim.batch.simulate_batch`
  against a Python loop over :func:`~tendonarm.sim.simulate`;
- :mod:`~tendonarm.bench.ident_bench`: RLS and the off-line fits;
- :mod:`~tendonarm.bench.baselines`: numpy and plain-Python RLS and fits;
- :mod:`~tendonarm.bench.mujoco_model`: MuJoCo's plant-only rollout;
- :mod:`~tendonarm.bench.probe`: the measurements that need a fresh interpreter;
- :mod:`~tendonarm.bench.profile_loop`: ``python -m tendonarm.bench.profile_loop``,
  the breakdown of a control period (plant derivative, controller step, heap
  layouts) that the README's Speed section quotes.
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
