"""Does the machine change speed under a running loop? ``python -m benchmarks.profile_host``.

Run from a checkout of the repository, in the project's venv::

    python -m benchmarks.profile_host arm2x6 --seconds 60

One process alternates, for ``--seconds``, two fixed pieces of work: a dependent chain
of floating-point multiply-adds (no memory traffic, latency-bound) and 2000 periods of
the compiled closed loop on the same buffers from the same state. Both execute the
same instructions every time, so whatever their times do is the machine's doing: the
hypervisor, another guest on the same physical core or cache, the clock. It prints
the distribution of each, their correlation, and the loop's median in windows of a
twentieth of the run, so that phases of a slow and a fast machine show.

Measured 2026-12-20 09:45 (steal 0.02 %, nothing else running): 5 873 pairs in 60 s,
the chain 3.25-3.44 ms (p0-p90), the loop 2.83-3.95 us per period (two modes, at
2.83-2.96 and 3.7-3.8 us, in phases of seconds): the loop's "two speeds" come and go
within one process over time, with its buffers where they are
(``benchmarks.profile_layout`` places them on purpose: no effect).
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

__all__ = ["chain", "main", "summary"]


@numba.njit(cache=True)
def chain(n):
    """``n`` dependent multiply-adds: a fixed amount of latency-bound work."""
    x = 1.0
    for _ in range(n):
        x = x * 1.0000001 + 1e-9
    return x


def _alternate(preset: str, seconds: float, periods: int, links: int) -> np.ndarray:
    """Rows ``(chain seconds, loop seconds per period)``, alternated for ``seconds``."""
    import tendonarm
    from tendonarm.sim.kernel import loop_chunk, run_loop
    from tendonarm.sim.simulator import prepare_run

    p = tendonarm.make(preset)
    p = p.replace(duration=periods * p.controller.T)
    tendonarm.simulate(p.replace(duration=0.05))  # compiled, or loaded from the cache
    run = prepare_run(p)
    noise, excite = run.inputs(0, periods)
    plog = np.zeros((periods, len(run.p_ch)))
    clog = np.zeros((periods, len(run.c_ch)))
    status = np.empty(3, dtype=np.int64)
    state = [a for bundle in (run.B, run.Z) for a in bundle if isinstance(a, np.ndarray)]
    start = [a.copy() for a in state]
    chain(10)
    rows = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        chain(links)
        t1 = time.perf_counter()
        for a, a0 in zip(state, start, strict=True):
            a[...] = a0
        io = loop_chunk(run.tau_ol, noise, excite, plog, clog, status, run.open_loop)
        t2 = time.perf_counter()
        run_loop(run.P, run.C, run.B, run.Z, io, 0, periods)
        rows.append((t1 - t0, (time.perf_counter() - t2) / periods))
    return np.asarray(rows)


def summary(rows: np.ndarray, windows: int = 20) -> list[str]:
    """The report's lines for ``rows`` (chain s, loop s per period).

    Parameters
    ----------
    rows : ndarray, shape (n, 2)
    windows : int
        Consecutive windows for the loop's median over time.

    Returns
    -------
    list of str
    """
    c, loop = rows[:, 0] * 1e3, rows[:, 1] * 1e6
    q = (0, 10, 50, 90, 100)
    lines = [
        f"{len(rows)} pairs",
        "chain [ms] p0/p10/p50/p90/p100: " + " ".join(f"{np.percentile(c, k):.3f}" for k in q),
        "loop [us/period] p0/p10/p50/p90/p100: "
        + " ".join(f"{np.percentile(loop, k):.3f}" for k in q),
        f"correlation of the two: {np.corrcoef(c, loop)[0, 1]:.3f}",
        "loop median by window: "
        + " ".join(f"{np.median(w):.2f}" for w in np.array_split(loop, windows)),
    ]
    counts, edges = np.histogram(loop, bins=12)
    bins = zip(edges[:-1], counts, strict=True)
    lines.append("loop histogram: " + ", ".join(f"{e:.2f}:{n}" for e, n in bins))
    return lines


def main(argv: list[str] | None = None) -> None:
    """Alternate the two pieces of work and print :func:`summary`."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("preset", nargs="?", default="arm2x6")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--periods", type=int, default=2000)
    ap.add_argument("--links", type=int, default=2_000_000, help="the chain's length")
    a = ap.parse_args(argv)
    for line in summary(_alternate(a.preset, a.seconds, a.periods, a.links)):
        print(line)


if __name__ == "__main__":
    main()
