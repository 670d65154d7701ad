"""RLS over a 10^6-sample log and the off-line fits of a 15 s log, against baselines.

The RLS log is a two-parameter regression ``y = Ke g0 + De g1 + noise`` with
an analytic, well-exciting motion (:func:`synthetic_regression`); every
implementation runs the plain exponentially forgetting RLS (beta = 0.9999,
i.e. Tf = 10 s at 1 kHz, P0 = 1e3 I, from zero) over the same samples, and
the benchmark checks that their final estimates agree. tendonarm's kernel
additionally keeps the covariance in Joseph form and checks it is positive
definite at every sample; the baselines do not.

The off-line log is :func:`tendonarm.ident.synthetic_contact_log`
of the arm1x2 environment (Ke = 3.7819 Nm/rad, De = 3.8482 Nm s/rad, 15 s at
1 kHz, 30 dB torque noise, the thesis's joint encoder).
"""

from __future__ import annotations

import numpy as np

from tendonarm.bench.harness import Baseline, Figure, interleaved, repeat, summarize

__all__ = [
    "bench_offline",
    "bench_rls",
    "compiled_rls_run",
    "compiled_rls_updates",
    "contact_log",
    "fit_ls",
    "fit_oe",
    "offline_available",
    "recursive_available",
    "synthetic_regression",
]

BETA = 0.9999
P0 = 1e3
KE, DE = 3.7819, 3.8482


def _has(*names: str) -> bool:
    import tendonarm.ident

    return all(hasattr(tendonarm.ident, n) for n in names)


def recursive_available() -> bool:
    """Whether ``tendonarm.ident.RecursiveLeastSquares`` exists."""
    return _has("RecursiveLeastSquares")


def offline_available() -> bool:
    """Whether ``tendonarm.ident`` has ``fit_output_error`` and ``fit_least_squares``."""
    return _has("fit_output_error", "fit_least_squares")


def synthetic_regression(n: int, rng=0, T: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """A regression log: ``Gamma`` (n, 2) = (q - q_c, dq) of a two-tone motion, ``y`` (n,).

    ``y = Ke g0 + De g1`` plus white noise of 1 % of its standard deviation.
    """
    gen = np.random.default_rng(rng)
    t = np.arange(n) * T
    w1, w2 = 2 * np.pi * 0.7, 2 * np.pi * 3.1
    g0 = 0.05 + 0.02 * np.sin(w1 * t) + 0.01 * np.sin(w2 * t + 1.0)
    g1 = 0.02 * w1 * np.cos(w1 * t) + 0.01 * w2 * np.cos(w2 * t + 1.0)
    y = KE * g0 + DE * g1
    y = y + 0.01 * np.std(y) * gen.standard_normal(n)
    return np.ascontiguousarray(np.column_stack([g0, g1])), y


def _rls():
    from tendonarm.ident import RecursiveLeastSquares

    return RecursiveLeastSquares(2, beta=BETA, P0=P0, windup="none")


def compiled_rls_run(G: np.ndarray, y: np.ndarray) -> np.ndarray:
    """tendonarm's compiled batch RLS over the log; the final estimate."""
    rls = _rls()
    rls.run(G, y, record=False)
    return rls.alpha


def compiled_rls_updates(G: np.ndarray, y: np.ndarray) -> np.ndarray:
    """tendonarm's streaming ``update()`` once per sample; the final estimate."""
    rls = _rls()
    upd = rls.update
    for g, yk in zip(G.tolist(), y.tolist(), strict=True):
        upd(g, yk)
    return rls.alpha


def _per_sample(fn, n: int, reps: int) -> tuple[float, str]:
    times = repeat(fn, reps)
    best, stat = summarize(times)
    return best / n, stat


def bench_rls(quick: bool = False, progress: bool = False) -> list[Figure]:
    """ns per sample of the compiled RLS and us per streaming update, with baselines."""
    from tendonarm.bench import baselines as bl
    from tendonarm.bench._progress import step

    n_log = 1_000_000
    reps = 3 if quick else 5
    G, y = synthetic_regression(n_log)
    g0, g1, yl = G[:, 0].tolist(), G[:, 1].tolist(), y.tolist()
    n_np = 10_000 if quick else 100_000
    # short blocks, many of them, in turn: a block a neighbour's burst misses is likelier
    n_upd, n_blocks = (5_000, 9) if quick else (10_000, 21)
    with step("RLS: tendonarm compiled run over 10^6 samples", progress):
        compiled_rls_run(G[:100], y[:100])
        t_run, stat_run = _per_sample(lambda: compiled_rls_run(G, y), n_log, reps)
        alpha = compiled_rls_run(G, y)
    with step(f"RLS: update() and the plain-Python step, {n_blocks} x {n_upd} calls", progress):
        # interleaved, the minimum of each: the two see the same load
        # the data as lists and the estimator made outside the blocks, as in a user's loop
        upd = _rls().update
        gl, yb, g0b, g1b = G[:n_upd].tolist(), yl[:n_upd], g0[:n_upd], g1[:n_upd]

        def updates():
            for g, yk in zip(gl, yb, strict=True):
                upd(g, yk)

        upd_times, py_times = interleaved(
            [updates, lambda: bl.python_rls(g0b, g1b, yb, BETA, P0)], n_blocks
        )
        t_upd, stat_upd = min(upd_times) / n_upd, f"min of {len(upd_times)}"
        t_py = min(py_times) / n_upd
    agree = []
    with step(f"RLS baselines: numpy ({n_np} samples), agreement", progress):
        t_np, _ = _per_sample(lambda: bl.numpy_rls(G[:n_np], y[:n_np], BETA, P0), n_np, 1)
        ref = compiled_rls_run(G[:n_np], y[:n_np])
        agree.append(_rel(bl.numpy_rls(G[:n_np], y[:n_np], BETA, P0), ref))
        agree.append(
            _rel(np.array(bl.python_rls(g0, g1, yl, BETA, P0)), alpha)
            if not quick
            else _rel(np.array(bl.python_rls(g0[:n_np], g1[:n_np], yl[:n_np], BETA, P0)), ref)
        )
    agreement = max(agree)
    run_fig = Figure(
        "rls_ns_per_sample",
        t_run * 1e9,
        "ns",
        "RLS over a 10^6-sample log, compiled RecursiveLeastSquares.run (2 parameters)",
        f"{stat_run} runs of 10^6 samples",
        target=30.0,
        baselines=(
            Baseline(
                "rls_numpy_ns_per_sample",
                t_np * 1e9,
                "a plain numpy RLS loop",
                f"{n_np} samples, scaled",
            ),
            Baseline(
                "rls_python_ns_per_sample",
                t_py * 1e9,
                "a plain-Python two-parameter RLS",
                f"{n_upd} samples, in turn with update()",
            ),
        ),
        note=(
            f"beta = {BETA}, P0 = {P0:g} I, no anti-wind-up (the baselines' algorithm); "
            f"final estimates of all implementations agree to {agreement:.1e} relative"
        ),
    )
    upd_fig = Figure(
        "rls_update_us",
        t_upd * 1e6,
        "us",
        "RLS streaming RecursiveLeastSquares.update(gamma, y), per call",
        f"{stat_upd} x {n_upd} calls",
        target=2.0,
        baselines=(
            Baseline("rls_update_numpy_us", t_np * 1e6, "a plain numpy RLS step"),
            Baseline(
                "rls_update_python_us",
                t_py * 1e6,
                "a plain-Python two-parameter step",
                f"min of {len(py_times)} x {n_upd} calls, in turn with update()",
            ),
        ),
        note=(
            "gamma as a Python list, y a float, as a user's 1 kHz loop has them; "
            f"{t_upd / t_py:.2f} x the plain-Python step (the goal: <= 1)"
        ),
    )
    return [run_fig, upd_fig]


def _rel(a, b) -> float:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def contact_log(res=None, duration: float = 15.0, rng=0):
    """The off-line log ``(t, q - q_c, tau)``: a synthetic contact of the arm1x2 environment.

    ``res`` is ignored unless it is a SimulationResult (then its contact
    samples are used); the default is
    :func:`~tendonarm.ident.synthetic_contact_log`.
    """
    if res is not None and hasattr(res, "channels"):
        q = res["q_1"]
        q_c = res.params.environment.q_c
        inside = q > q_c
        return res.time[inside], q[inside] - q_c, res["tau_ext_meas_1"][inside]
    from tendonarm.ident import synthetic_contact_log

    t, q, tau = synthetic_contact_log(KE, DE, q_c=0.2, duration=duration, rng=rng)
    return t, q - 0.2, tau


def fit_ls(log):
    """tendonarm's ``fit_least_squares`` of the log."""
    from tendonarm.ident import fit_least_squares

    t, q, tau = log
    return fit_least_squares(t, q, tau)


def fit_oe(log):
    """tendonarm's ``fit_output_error`` of the log."""
    from tendonarm.ident import fit_output_error

    t, q, tau = log
    return fit_output_error(t, q, tau)


def _with_tests(res):
    """Force the lazily computed residual tests of a fit result."""
    return res.whiteness, res.residuals


def bench_offline(quick: bool = False, progress: bool = False) -> list[Figure]:
    """ms per off-line fit of a 15 s log, oe and ls, with scipy baselines."""
    from tendonarm.bench import baselines as bl
    from tendonarm.bench._progress import step

    reps = 3 if quick else 7
    log = contact_log()
    t, q, tau = log
    T = float(t[1] - t[0])
    with step("off-line fits of a 15 s log (ls, oe) and scipy baselines", progress):
        ls = fit_ls(log)
        t_ls, stat_ls = summarize(repeat(lambda: fit_ls(log), reps))
        # the residual tests are computed on first access: what a report that shows them costs
        t_lst, _ = summarize(repeat(lambda: _with_tests(fit_ls(log)), reps))
        oe = fit_oe(log)
        t_oe, stat_oe = summarize(repeat(lambda: fit_oe(log), reps))
        details = getattr(ls, "details", None) or {}
        wf = float(details.get("svf_cut", 20.0))
        skip = round(6.0 / wf / T)
        t_bls, _ = summarize(repeat(lambda: bl.scipy_svf_ls(q, tau, T, wf, skip), reps))
        bls = bl.scipy_svf_ls(q, tau, T, wf, skip)
        t_boe, _ = summarize(repeat(lambda: bl.scipy_output_error(q, tau, T, bls), reps))
        boe = bl.scipy_output_error(q, tau, T, bls)
    return [
        Figure(
            "oe_fit_ms",
            t_oe * 1e3,
            "ms",
            "off-line output-error fit of a 15 s log (fit_output_error)",
            stat_oe,
            target=100.0,
            baselines=(
                Baseline(
                    "oe_scipy_lfilter_ms",
                    t_boe * 1e3,
                    "scipy least_squares over an lfilter (ZOH) simulation",
                    f"{boe[2]} evaluations; Ke {boe[0]:.4f}, De {boe[1]:.4f}",
                ),
            ),
            note=f"Ke {oe.Ke:.4f}, De {oe.De:.4f} (true {KE}, {DE})",
        ),
        Figure(
            "ls_fit_ms",
            t_ls * 1e3,
            "ms",
            "off-line SVF least-squares fit of a 15 s log (fit_least_squares)",
            stat_ls,
            target=5.0,
            baselines=(
                Baseline(
                    "ls_scipy_lfilter_lstsq_ms",
                    t_bls * 1e3,
                    "scipy lfilter SVF + numpy lstsq",
                    f"Ke {bls[0]:.4f}, De {bls[1]:.4f}, no covariance or residual tests",
                ),
                Baseline(
                    "ls_fit_with_residual_tests_ms",
                    t_lst * 1e3,
                    "the same fit, then its residual tests (whiteness, Ljung-Box, correlations)",
                    "what .to_dict(), .summary() or .plot() cost on top, once",
                ),
            ),
            note=(
                f"Ke {ls.Ke:.4f}, De {ls.De:.4f}, with standard deviations; the residual "
                "tests are computed on first access"
            ),
        ),
    ]
