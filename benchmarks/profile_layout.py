"""Does where the buffers lie change the loop's speed? ``python -m benchmarks.profile_layout``.

Run from a checkout of the repository, in the project's venv::

    python -m benchmarks.profile_layout arm2x6 --layouts 12 --repeats 9

The compiled closed loop has measured anywhere from 1x to 2x its best speed from one
fresh process to the next while executing the same instructions (docs/develop.md,
"the two-speed effect"). One suspect is where numpy happens to put the many small
arrays the loop reads and writes: two of them at the same address modulo 4096 can
make a load wait for an unrelated store (4K aliasing), a line shared by an array
the loop writes and one it only reads moves between caches. This probe takes one
run's set-up (:func:`tendonarm.sim.simulator.prepare_run`) and re-places every
array of the plant's and the controller's bundles and arrays at chosen offsets,
from the same process, then times the same 2000 periods of
:func:`tendonarm.sim.kernel.run_loop` for each placement, interleaved, the
minimum of ``--repeats`` CPU times each:

- ``numpy``: where numpy put them (what every run does);
- ``page``: every array at offset 0 of its own 4 KiB page (every pair aliases);
- ``staggered``: array i at offset ``64 i`` of its own page (no pair aliases,
  each on its own cache lines);
- ``random-k``: each array at a random 64-byte-aligned offset (seed k).

A spread between placements well above the spread between repeats of one
placement says the layout matters; the report prints both.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

__all__ = ["main", "place", "time_placements"]

PAGE = 4096
LINE = 64


def _placed(a: np.ndarray, offset: int, keep: list) -> np.ndarray:
    """A copy of ``a`` that starts ``offset`` bytes into a fresh page."""
    raw = np.empty(a.nbytes + 2 * PAGE, dtype=np.uint8)
    keep.append(raw)
    start = (-raw.ctypes.data) % PAGE + offset
    out = raw[start : start + a.nbytes].view(a.dtype).reshape(a.shape)
    out[...] = a
    return out


def place(bundles: dict, offsets) -> tuple[dict, list]:
    """``bundles`` (name -> named tuple) with every ndarray field re-placed.

    Parameters
    ----------
    bundles : dict of str to named tuple
        The kernels' arguments (``P``, ``C``, ``B``, ``Z``).
    offsets : callable
        ``offsets(i)`` gives array ``i``'s offset into its page [bytes].

    Returns
    -------
    placed : dict
        The same bundles, the arrays copied to their places.
    keep : list
        The backing buffers (keep them alive while the bundles are used).
    """
    keep: list = []
    placed, i = {}, 0
    for name, bundle in bundles.items():
        fields = {}
        for field, value in zip(bundle._fields, bundle, strict=True):
            if isinstance(value, np.ndarray) and value.nbytes > 0:
                fields[field] = _placed(value, offsets(i) % (PAGE - LINE), keep)
                i += 1
        placed[name] = bundle._replace(**fields)
    return placed, keep


def _state(bundles: dict) -> list[np.ndarray]:
    """The arrays of the plant's and the controller's buffers (what a run writes)."""
    return [a for key in ("B", "Z") for a in bundles[key] if isinstance(a, np.ndarray)]


def time_placements(preset: str, n_layouts: int, repeats: int, periods: int) -> dict:
    """CPU time per period [us] of ``run_loop`` under each placement.

    Parameters
    ----------
    preset : str
    n_layouts : int
        Random placements besides numpy's, page-aligned and staggered.
    repeats : int
        Timed runs of each placement, interleaved.
    periods : int
        Control periods per timed run.

    Returns
    -------
    dict
        ``{placement: [us per period, one per repeat]}``.
    """
    import tendonarm
    from tendonarm.sim.kernel import loop_chunk, run_loop
    from tendonarm.sim.simulator import prepare_run

    p = tendonarm.make(preset).replace(duration=periods * tendonarm.make(preset).controller.T)
    run = prepare_run(p)
    tendonarm.simulate(p.replace(duration=0.05))  # compiled, or loaded from the cache
    noise, excite = run.inputs(0, periods)
    base = {"P": run.P, "C": run.C, "B": run.B, "Z": run.Z}
    rng = np.random.default_rng(0)
    layouts = {
        "numpy": None,
        "page": lambda i: 0,
        "staggered": lambda i: LINE * i,
    }
    for k in range(n_layouts):
        offs = rng.integers(0, (PAGE - LINE) // LINE, size=256) * LINE
        layouts[f"random-{k}"] = lambda i, offs=offs: int(offs[i])
    placed = {}
    for name, offsets in layouts.items():
        placed[name] = (dict(base), []) if offsets is None else place(base, offsets)
    # every run starts from the set-up's state: the plant's and the controller's buffers
    start = {name: [a.copy() for a in _state(bd)] for name, (bd, _) in placed.items()}
    times: dict[str, list[float]] = {name: [] for name in layouts}
    plog = np.zeros((periods, len(run.p_ch)))
    clog = np.zeros((periods, len(run.c_ch)))
    status = np.empty(3, dtype=np.int64)
    for _ in range(repeats):
        for name, (bd, _) in placed.items():
            for a, a0 in zip(_state(bd), start[name], strict=True):
                a[...] = a0
            io = loop_chunk(run.tau_ol, noise, excite, plog, clog, status, run.open_loop)
            t0 = time.process_time()
            run_loop(bd["P"], bd["C"], bd["B"], bd["Z"], io, 0, periods)
            times[name].append((time.process_time() - t0) / periods * 1e6)
    return times


def main(argv: list[str] | None = None) -> None:
    """Print each placement's minimum and spread, and the spread between placements."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("preset", nargs="?", default="arm2x6")
    ap.add_argument("--layouts", type=int, default=12, help="random placements")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--periods", type=int, default=2000)
    ap.add_argument("--json", default=None, help="also write the times here")
    a = ap.parse_args(argv)
    times = time_placements(a.preset, a.layouts, a.repeats, a.periods)
    print(f"{a.preset}: CPU us per period, {a.repeats} interleaved runs of {a.periods} periods")
    print("| placement | min | median | repeat spread (median/min) |")
    print("| --- | ---: | ---: | ---: |")
    mins = {}
    for name, ts in times.items():
        ts = np.asarray(ts)
        mins[name] = ts.min()
        med = np.median(ts)
        print(f"| {name} | {ts.min():.3f} | {med:.3f} | {med / ts.min():.3f} |")
    lo, hi = min(mins.values()), max(mins.values())
    print(f"between placements: min {lo:.3f}, max {hi:.3f} us, ratio {hi / lo:.3f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(times, fh, indent=1)


if __name__ == "__main__":
    main()
