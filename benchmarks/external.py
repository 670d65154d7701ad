"""tendonarm against MuJoCo and padasip, in the same run: ``python -m benchmarks.external``.

Run from a checkout of the repository with MuJoCo and padasip installed
(``pip install mujoco padasip``, or ``pip install -e ".[test]"``); neither is
a dependency of the package, so ``tendonarm bench`` (what a user runs) leaves
them out and points here. Two figures, each with its baselines measured in
this process:

* the closed loop of arm2x6 (plant and full controller at 1 kHz, compiled)
  against MuJoCo's plant-only rollout of the equivalent model
  (:mod:`benchmarks.mujoco_model`): Euler and RK4 in MuJoCo's C loop, and a
  Python loop of ``mj_step``;
* the two-parameter RLS over a regression log, tendonarm's compiled run and
  streaming ``update()`` against padasip's ``FilterRLS.run`` and
  ``FilterRLS.adapt``; the final estimates are checked to agree.

A baseline whose package is missing is reported as unavailable, with the
command that installs it. ``--quick`` runs shorter loops; ``--json`` prints
one object (the format of ``tendonarm bench --json``).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time

import numpy as np

from tendonarm.bench.harness import Baseline, BenchReport, Figure, repeat, summarize

__all__ = ["bench_mujoco", "bench_padasip", "main", "padasip_rls"]

_MISSING = "not installed (pip install {0}, or pip install -e '.[test]' in the checkout)"


def padasip_rls(G: np.ndarray, y: np.ndarray, beta: float, P0: float) -> np.ndarray:
    """padasip's ``FilterRLS(n, mu=beta, eps=1/P0).run(y, G)``; the final weights.

    Parameters
    ----------
    G : ndarray, shape (n_samples, n)
        Regressors.
    y : ndarray, shape (n_samples,)
        Outputs.
    beta : float
        Forgetting factor.
    P0 : float
        Initial covariance ``P0 * I``.

    Returns
    -------
    ndarray, shape (n,)
    """
    import padasip

    f = padasip.filters.FilterRLS(G.shape[1], mu=beta, eps=1.0 / P0, w="zeros")
    f.run(y, G)
    return np.asarray(f.w, dtype=float)


def _mujoco_baselines(quick: bool) -> list[Baseline]:
    if importlib.util.find_spec("mujoco") is None:
        return [
            Baseline(
                "mujoco_rollout_realtime_factor",
                None,
                "MuJoCo plant-only rollout",
                _MISSING.format("mujoco"),
            )
        ]
    import tendonarm
    from benchmarks.mujoco_model import rollout_realtime_factor

    p = tendonarm.make("arm2x6")
    duration, reps = (0.5, 2) if quick else (10.0, 5)
    out = []
    for name, integ, loop, dur in (
        ("mujoco_rollout_realtime_factor", "Euler", False, duration),
        ("mujoco_rollout_rk4_realtime_factor", "RK4", False, duration),
        ("mujoco_mj_step_loop_realtime_factor", "Euler", True, duration / 4),
    ):
        f, stat, info = rollout_realtime_factor(p, dur, reps, integrator=integ, python_loop=loop)
        out.append(
            Baseline(
                name,
                f,
                f"MuJoCo {info['mujoco']} plant only, {integ}, dt = 1 ms, {info['method']}",
                f"{info['us_per_step']:.2f} us/step, {stat} x {dur:g} s; linear pull-only "
                "tendon springs of the SAT's mid-range stiffness, no wall, no controller",
            )
        )
    return out


def bench_mujoco(quick: bool = False) -> Figure:
    """The closed loop of arm2x6 with MuJoCo's plant-only rollouts as baselines.

    Parameters
    ----------
    quick : bool
        Shorter runs and fewer repeats.

    Returns
    -------
    Figure
        ``closed_loop_realtime_factor`` [x real time].
    """
    from tendonarm.bench.loop_bench import loop_walls

    duration, reps = (0.5, 2) if quick else (8.0, 5)
    best, stat = summarize(loop_walls("arm2x6", duration, reps))
    return Figure(
        "closed_loop_realtime_factor",
        duration / best,
        "x real time",
        "closed loop arm2x6 (plant + full controller, 1 kHz), one core",
        f"{stat} x {duration:g} s",
        higher_is_better=True,
        baselines=tuple(_mujoco_baselines(quick)),
        note=f"{best / round(duration / 0.001) * 1e6:.2f} us per control period",
    )


def bench_padasip(quick: bool = False) -> list[Figure]:
    """tendonarm's RLS run and ``update()`` with padasip's as baselines.

    Parameters
    ----------
    quick : bool
        Fewer samples and repeats.

    Returns
    -------
    list of Figure
        ``rls_ns_per_sample`` [ns] and ``rls_update_us`` [us].
    """
    from tendonarm.bench.ident_bench import (
        BETA,
        P0,
        compiled_rls_run,
        compiled_rls_updates,
        synthetic_regression,
    )

    n = 2_000 if quick else 100_000
    reps = 2 if quick else 5
    G, y = synthetic_regression(n)
    t_run, stat = summarize(repeat(lambda: compiled_rls_run(G, y), reps))
    t_upd, stat_upd = summarize(repeat(lambda: compiled_rls_updates(G, y), reps))
    if importlib.util.find_spec("padasip") is None:
        note = _MISSING.format("padasip")
        run_b = Baseline("rls_padasip_ns_per_sample", None, "padasip FilterRLS.run", note)
        upd_b = Baseline("rls_update_padasip_us", None, "padasip FilterRLS.adapt", note)
        agree = ""
    else:
        from importlib.metadata import version

        import padasip

        t_pa, _ = summarize(repeat(lambda: padasip_rls(G, y, BETA, P0), 1))
        f = padasip.filters.FilterRLS(2, mu=BETA, eps=1.0 / P0, w="zeros")
        rows = [np.ascontiguousarray(r) for r in G]
        t0 = time.perf_counter()
        for r, yk in zip(rows, y.tolist(), strict=True):
            f.adapt(yk, r)
        t_pa_upd = time.perf_counter() - t0
        ref = compiled_rls_run(G, y)
        rel = np.max(np.abs(padasip_rls(G, y, BETA, P0) - ref) / np.abs(ref))
        agree = f"; padasip's final estimate agrees to {rel:.1e} relative"
        v = version("padasip")
        run_b = Baseline("rls_padasip_ns_per_sample", t_pa / n * 1e9, f"padasip {v} FilterRLS.run")
        upd_b = Baseline(
            "rls_update_padasip_us", t_pa_upd / n * 1e6, f"padasip {v} FilterRLS.adapt"
        )
    return [
        Figure(
            "rls_ns_per_sample",
            t_run / n * 1e9,
            "ns",
            f"RLS over {n} samples, compiled RecursiveLeastSquares.run (2 parameters)",
            f"{stat} runs",
            baselines=(run_b,),
            note=f"beta = {BETA}, P0 = {P0:g} I" + agree,
        ),
        Figure(
            "rls_update_us",
            t_upd / n * 1e6,
            "us",
            "RLS streaming RecursiveLeastSquares.update(gamma, y), per call",
            f"{stat_upd} x {n} calls",
            baselines=(upd_b,),
        ),
    ]


def main(argv: list[str] | None = None) -> int:
    """Measure both figures and print the report.

    Parameters
    ----------
    argv : list of str, optional
        ``[--quick] [--json]``; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code (0).
    """
    parser = argparse.ArgumentParser(prog="python -m benchmarks.external", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter runs (a smoke test)")
    parser.add_argument("--json", action="store_true", help="one JSON object")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    report = BenchReport(quick=args.quick)
    report.add(bench_mujoco(args.quick), *bench_padasip(args.quick))
    report.notes.append("speed-ups are tendonarm over the baseline (>1: tendonarm faster)")
    report.wall_s = time.perf_counter() - t0
    text = report.format_text().replace("tendonarm bench", "python -m benchmarks.external", 1)
    print(report.to_json() if args.json else text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
