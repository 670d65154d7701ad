"""Time a base revision against HEAD in one run: wall times, cold compile, instruction counts.

Usage (from the repository root, in the project's venv)::

    python benchmarks/compare.py                      # 29cb5e4 against HEAD
    python benchmarks/compare.py --base main --rounds 7 --json compare.json
    python benchmarks/compare.py --quick              # 2 rounds, 2 counted processes

Both revisions are exported with ``git archive`` into a temporary folder (the
repository's worktrees and index are not touched) and imported from there through
``PYTHONPATH`` by the same venv, so only the package's sources differ. Every figure
comes from fresh processes of ``compare_probe.py``, alternating base and HEAD (base
first in even rounds, HEAD first in odd ones), each revision with its own
``NUMBA_CACHE_DIR`` so that their caches never mix:

- ``cold``: the first ``simulate`` of arm2x6 in an empty cache (compile included)
  and the process's peak RSS; the first cold round fills the cache the others use;
- ``wall``: the compiled loop's microseconds per 1 ms period (``meta["wall_time_s"]``)
  and the whole ``simulate()``'s, arm2x6 and arm1x2, per process the minimum of its
  repeats; reported as the median, minimum and spread ((max - min) / median) over
  the rounds;
- ``batch``: ``simulate_batch`` of the bench's arm1x2 sweep on 2 threads and a Python loop
  of ``simulate()`` over its first runs, both scaled to 1000 runs of 15 s (``batch_seconds``
  and its baseline), and their ratio;
- ``mujoco``: MuJoCo's plant-only rollout of arm2x6 (Euler and RK4, ``mujoco_model.py``),
  one process per round beside the wall rounds, so that the closed loop's factor over it is
  of the same round;
- ``instr``: instructions executed per control period under
  ``valgrind --tool=callgrind``, of the loop call alone and of the whole
  ``simulate()``: two run lengths in one process, their difference divided by the
  difference of periods, so that start-up and per-call costs cancel; the same for the
  Python round, ``update()``, and (arm1x2) a batch run on one thread against a run of a
  loop of ``simulate()``, from 2 and 6 runs of 2 s (each run's set-up included).

valgrind 3.19 does not decode AVX-512, which numba uses on this machine's CPU (znver4),
and numba keys its cache by the CPU name and features it compiles for. So by default every
process of both revisions compiles for ``NUMBA_CPU_NAME=haswell`` with valgrind's feature
list in ``NUMBA_CPU_FEATURES`` (AVX2, FMA; :data:`HASWELL`): one cold compile
per revision fills the cache that the wall-time and the counted processes share, and
the counts are of the very code that was timed. ``--cpu host`` times the host CPU's
code instead, at the price of a second compile per revision for the counted processes
(in a cache of their own). Either way the count is a measure of work, not of this
CPU's wall time.

The report is a table on stdout; ``--json`` writes every raw number as well.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PROBE = HERE / "compare_probe.py"

# What valgrind 3.19's virtual CPU offers (llvmlite's get_host_cpu_features() under
# valgrind on this machine). numba keys its cache by CPU name *and* features, and takes the
# features from the host unless NUMBA_CPU_FEATURES is set: without a fixed list, the counted
# processes (which see valgrind's CPU) would miss the cache filled natively and compile
# under valgrind, for hours.
HASWELL = {
    "NUMBA_CPU_NAME": "haswell",
    "NUMBA_CPU_FEATURES": "+aes,+avx,+avx2,+bmi,+bmi2,+cmov,+crc32,+cx16,+cx8,+f16c,+fma,+fxsr,"
    "+invpcid,+lzcnt,+mmx,+movbe,+pclmul,+popcnt,+rdrnd,+rdseed,+sahf,+sse,+sse2,+sse3,+sse4.1,"
    "+sse4.2,+ssse3,+xsave",
}

_CALLGRIND_C = r"""
#include <valgrind/callgrind.h>
void ta_start(void) { CALLGRIND_START_INSTRUMENTATION; CALLGRIND_ZERO_STATS; }
void ta_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; }
void ta_dump(const char *label) { CALLGRIND_DUMP_STATS_AT(label); }
"""


def export(rev: str, dest: Path) -> str:
    """Write the tree of ``rev`` into ``dest`` (git archive); return its short hash."""
    sha = subprocess.run(
        ["git", "rev-parse", "--short", rev], capture_output=True, text=True, check=True
    ).stdout.strip()
    dest.mkdir(parents=True)
    archive = subprocess.Popen(["git", "archive", sha], stdout=subprocess.PIPE)
    subprocess.run(["tar", "-x", "-C", str(dest)], stdin=archive.stdout, check=True)
    if archive.wait() != 0:
        raise SystemExit(f"compare.py: git archive {rev} failed")
    return sha


def build_callgrind_lib(tmp: Path) -> Path:
    """The client-request helper the ``instr`` probe loads with ctypes (gcc, shared)."""
    src, lib = tmp / "ta_callgrind.c", tmp / "ta_callgrind.so"
    src.write_text(_CALLGRIND_C)
    subprocess.run(["gcc", "-O1", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    return lib


class Revision:
    """One exported revision: its sources, its caches, and how to run the probe on it."""

    def __init__(self, label: str, rev: str, tmp: Path):
        self.label = label
        self.root = tmp / label
        self.sha = export(rev, self.root)
        self.cache = tmp / f"cache-{label}"
        self.cache_vg = tmp / f"cache-{label}-haswell"
        self.cpu: dict[str, str] = {}  # NUMBA_CPU_* of the cold and wall processes

    def env(self, cache: Path, **extra: str) -> dict:
        env = dict(os.environ)
        for name in ("NUMBA_DISABLE_JIT", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES"):
            env.pop(name, None)
        env.update(
            PYTHONPATH=str(self.root / "src"),
            NUMBA_CACHE_DIR=str(cache),
            PYTHONHASHSEED="0",
            OPENBLAS_NUM_THREADS="1",
            **extra,
        )
        return env

    def probe(self, args: list[str], cache: Path, prefix=(), **extra: str) -> dict:
        """Run compare_probe.py with ``args`` in a fresh process; its JSON."""
        cmd = [*prefix, sys.executable, str(self.root.parent / PROBE.name), *args]
        env = self.env(cache, **{**self.cpu, **extra})
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            tail = r.stderr[-3000:]
            raise SystemExit(f"compare.py: probe {args} on {self.label} failed:\n{tail}")
        out = json.loads(r.stdout.strip().splitlines()[-1])
        if not out["tendonarm"].startswith(str(self.root)):
            where = out["tendonarm"]
            raise SystemExit(f"compare.py: {self.label} imported tendonarm from {where}")
        return out


def alternate(revs: list[Revision], rounds: int):
    """(round, revision) pairs: base first in even rounds, HEAD first in odd ones."""
    for r in range(rounds):
        for rev in revs if r % 2 == 0 else revs[::-1]:
            yield r, rev


def cold_rounds(revs: list[Revision], rounds: int) -> dict:
    """First simulate in an empty cache: seconds and peak RSS per round, per revision."""
    out: dict = {rev.label: [] for rev in revs}
    for r, rev in alternate(revs, rounds):
        cache = rev.cache if r == 0 else rev.cache.with_name(f"{rev.cache.name}-cold{r}")
        res = rev.probe(["cold"], cache)
        out[rev.label].append(res)
        print(f"  cold {rev.label}: {res['first_simulate_s']:.1f} s", file=sys.stderr)
        if r > 0:
            shutil.rmtree(cache, ignore_errors=True)
    return out


def wall_rounds(revs: list[Revision], rounds: int, quick: bool) -> dict:
    """Per preset and revision, each process's best loop and simulate() us per period."""
    plan = (
        {"arm2x6": (2.0, 3), "arm1x2": (2.0, 3)}
        if quick
        else {"arm2x6": (4.0, 5), "arm1x2": (4.0, 5)}
    )
    out: dict = {}
    for r, rev in alternate(revs, rounds):
        for preset, (d, reps) in plan.items():
            res = rev.probe(["wall", preset, str(d), str(reps)], rev.cache)
            row = out.setdefault(preset, {}).setdefault(rev.label, {})
            for key in ("loop", "simulate", "loop_cpu", "simulate_cpu"):
                row.setdefault(key, []).append(min(res[f"{key}_us"]))
        res = rev.probe(["steps", "arm2x6", "1000" if quick else "3000", "5"], rev.cache)
        for key, values in res.items():
            if key.endswith("_us"):
                row = out.setdefault("steps", {}).setdefault(rev.label, {})
                row.setdefault(key[:-3], []).append(min(values))
        print(f"  wall round {r} {rev.label} done", file=sys.stderr)
    return out


def extra_rounds(revs: list[Revision], rounds: int, quick: bool) -> dict:
    """Per round: MuJoCo's rollouts once (HEAD's sources), then the batch of each revision."""
    n_runs, n_loop = (20, 2) if quick else (200, 10)
    out: dict = {"mujoco": {}, "batch": {}}
    for r, rev in alternate(revs, rounds):
        if rev is revs[-1]:
            res = rev.probe(["mujoco", "1.0" if quick else "5.0", "3"], rev.cache)
            for key in ("mujoco_euler_us", "mujoco_rk4_us"):
                out["mujoco"].setdefault(key, []).append(res[key][0])
        res = rev.probe(["batch", str(n_runs), "15", str(n_loop), "2"], rev.cache)
        row = out["batch"].setdefault(rev.label, {})
        for key in ("batch_s", "loop_s"):
            row.setdefault(key, []).append(res[key][0])
        print(f"  batch round {r} {rev.label}: {res['batch_s'][0]:.1f} s", file=sys.stderr)
    return out


def _totals(path: Path) -> int:
    """The instruction total (``summary:`` or ``totals:``) of one callgrind dump."""
    m = re.search(r"^(?:summary|totals):\s*(\d+)", path.read_text(), re.MULTILINE)
    if m is None:
        raise SystemExit(f"compare.py: no totals in {path}")
    return int(m.group(1))


def _dumps(folder: Path) -> dict[str, int]:
    """label -> instructions of every callgrind dump in ``folder`` (``desc: Trigger:``)."""
    out = {}
    for f in folder.glob("callgrind.out*"):
        m = re.search(r"^desc: Trigger: Client Request: (\S+)", f.read_text(), re.MULTILINE)
        if m:
            out[m.group(1)] = _totals(f)
    return out


def instr_rounds(revs, processes: int, lib: Path, presets, n1: int, n2: int) -> dict:
    """Instructions per period, loop call and simulate(), per process, per preset and revision."""
    flags = {**HASWELL, "TA_CALLGRIND_LIB": str(lib)}
    for rev in revs:  # compiled natively: compiling under valgrind would take hours
        if rev.cpu == HASWELL:
            rev.cache_vg = rev.cache  # the wall runs' cache has every kernel it needs
        else:
            rev.probe(["cold"], rev.cache_vg, **flags)
        rev.probe(["wall", "arm1x2", "0.01", "1"], rev.cache_vg, **flags)
    out: dict = {}
    for r, rev in alternate(revs, processes):
        folder = rev.root.parent / f"cg-{rev.label}-{r}"
        folder.mkdir()
        vg = [
            "valgrind",
            "--tool=callgrind",
            "--instr-atstart=no",
            f"--callgrind-out-file={folder}/callgrind.out",
        ]
        rev.probe(["instr", ",".join(presets), str(n1), str(n2)], rev.cache_vg, vg, **flags)
        counts = _dumps(folder)
        for preset in presets:
            row = out.setdefault(preset, {}).setdefault(rev.label, {"loop": [], "simulate": []})
            runs: dict = {}  # whole runs: the count by periods, of two numbers of runs
            for label, n in counts.items():
                what, _, periods = label.partition(":")[2].rpartition("-")
                if label.startswith(f"{preset}:") and what in ("batchrun", "looprun"):
                    runs.setdefault(what, {})[int(periods)] = n
            for what, by in runs.items():
                (p1, c1), (p2, c2) = sorted(by.items())
                row.setdefault(what, []).append((c2 - c1) / (p2 - p1))
            for what in ("loop", "simulate", "round", "update", "python_update"):
                if f"{preset}:{what}-{n2}" not in counts:
                    continue  # a revision without Controller/Plant or update()
                d = counts[f"{preset}:{what}-{n2}"] - counts[f"{preset}:{what}-{n1}"]
                row.setdefault(what, []).append(d / (n2 - n1))
        print(
            f"  instructions {r} {rev.label}: {out[presets[0]][rev.label]['loop'][-1]:.0f}",
            file=sys.stderr,
        )
    return out


def stats(xs: list[float]) -> dict:
    """Median, minimum, maximum and spread ((max - min) / median) of ``xs``."""
    med = statistics.median(xs)
    return {
        "median": med,
        "min": min(xs),
        "max": max(xs),
        "spread": (max(xs) - min(xs)) / med,
        "n": len(xs),
        "values": xs,
    }


_WALL_FIGURES = (
    ("loop", "loop"),
    ("simulate", "simulate()"),
    ("loop_cpu", "loop, CPU time"),
    ("simulate_cpu", "simulate(), CPU"),
)


def summarise(raw: dict, revs: list[Revision]) -> list[dict]:
    """One row per figure: statistics per revision and HEAD / base of medians and minima."""
    rows = []

    def add(name, unit, per_rev):
        s = {label: stats(v) for label, v in per_rev.items() if v}
        h = s.get(revs[-1].label)
        ratios = {
            f"ratio_{rev.label}": h["median"] / s[rev.label]["median"]
            for rev in revs[:-1]
            if h is not None and rev.label in s
        }
        rows.append({"figure": name, "unit": unit, **s, **ratios})

    for preset, per in raw.get("wall", {}).items():
        if preset == "steps":
            for key in ("round", "update", "python_update"):
                add(f"{key} from Python", "us/call", {k: v.get(key, []) for k, v in per.items()})
            continue
        for key, what in _WALL_FIGURES:
            add(f"{preset} {what}", "us/period", {k: v[key] for k, v in per.items()})
    _derived_rows(raw, add, revs[-1].label)
    for what, key in (
        ("compile cold", "first_simulate_s"),
        ("compile cold, CPU", "cpu_s"),
        ("peak RSS cold", "peak_rss_mb"),
    ):
        cold = raw.get("cold", {})
        if cold:
            add(
                what,
                "MB" if key.endswith("_mb") else "s",
                {k: [c[key] for c in v] for k, v in cold.items()},
            )
    for preset, per in raw.get("instr", {}).items():
        add(f"{preset} loop instructions", "Ir/period", {k: v["loop"] for k, v in per.items()})
        add(
            f"{preset} simulate() instructions",
            "Ir/period",
            {k: v["simulate"] for k, v in per.items()},
        )
        add(
            f"{preset} round from Python",
            "Ir/call",
            {k: v.get("round", []) for k, v in per.items()},
        )
        for key, what in (("batchrun", "batch, 1 thread, per run"),
                          ("looprun", "loop of simulate(), per run")):  # fmt: skip
            if any(key in v for v in per.values()):
                add(f"{preset} {what}", "Ir/period", {k: v.get(key, []) for k, v in per.items()})
        if any("batchrun" in v for v in per.values()):
            add(f"{preset} batch: loop / batch instructions", "x", {
                k: [lo / b for lo, b in zip(v["looprun"], v["batchrun"], strict=True)]
                for k, v in per.items() if "batchrun" in v
            })  # fmt: skip
        if preset == "arm2x6":
            for key in ("update", "python_update"):
                add(f"{key} instructions", "Ir/call", {k: v.get(key, []) for k, v in per.items()})
    return rows


def _derived_rows(raw: dict, add, head: str) -> None:
    """Real-time factors, the closed loop over MuJoCo (per round), the batch over the loop."""
    wall = raw.get("wall", {})
    mj = raw.get("extra", {}).get("mujoco", {})
    for preset in ("arm2x6", "arm1x2"):
        per = wall.get(preset, {})
        add(
            f"{preset} realtime factor",
            "x",
            {k: [1e3 / u for u in v["loop"]] for k, v in per.items()},
        )
    for key, name in (("mujoco_euler_us", "Euler"), ("mujoco_rk4_us", "RK4")):
        if mj.get(key):  # round r of MuJoCo against round r of each revision
            add(f"MuJoCo {name} plant only", "us/step", {head: mj[key]})
            add(f"arm2x6 loop / MuJoCo {name}", "x faster", {
                k: [m / u for m, u in zip(mj[key], v["loop"], strict=False)]
                for k, v in wall.get("arm2x6", {}).items()
            })  # fmt: skip
    batch = raw.get("extra", {}).get("batch", {})
    if batch:
        add("batch_seconds (1000 x 15 s)", "s", {k: v["batch_s"] for k, v in batch.items()})
        add("batch: loop of simulate()", "s", {k: v["loop_s"] for k, v in batch.items()})
        add("batch: speed-up over the loop", "x", {
            k: [lo / b for lo, b in zip(v["loop_s"], v["batch_s"], strict=True)]
            for k, v in batch.items()
        })  # fmt: skip


def _digits(s: dict) -> str:
    """Format of a figure: instruction counts in full, times to four digits."""
    return "0f" if s["median"] >= 1e4 else "4g"


def print_table(rows: list[dict], revs: list[Revision]) -> None:
    labels = [rev.label for rev in revs]
    head = f"{'figure':34s} {'unit':10s}" + "".join(
        f" {f'{rev.label} {rev.sha} median (min, spread)':>40s}" for rev in revs
    )
    print(head + "".join(f" {'head/' + b:>12s}" for b in labels[:-1]))
    for r in rows:
        cells = [
            f"{r[k]['median']:10.{_digits(r[k])}} ({r[k]['min']:.{_digits(r[k])}}, "
            f"{100 * r[k]['spread']:.2f} %)"
            if k in r
            else "-"
            for k in labels
        ]
        ratios = [
            f"{r[f'ratio_{b}']:12.3f}" if f"ratio_{b}" in r else f"{'-':>12s}" for b in labels[:-1]
        ]
        print(
            f"{r['figure']:34s} {r['unit']:10s}"
            + "".join(f" {c:>40s}" for c in cells)
            + " "
            + " ".join(ratios)
        )


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--base",
        default=["29cb5e4"],
        nargs="+",
        help="the base revisions (default 29cb5e4); ratios are HEAD against each",
    )
    ap.add_argument("--head", default="HEAD", help="the revision compared with it")
    ap.add_argument("--rounds", type=int, default=5, help="wall-time processes per revision")
    ap.add_argument("--cold-rounds", type=int, default=1, help="cold compiles per revision")
    ap.add_argument("--instr-processes", type=int, default=5, help="callgrind processes each")
    ap.add_argument("--periods", type=int, nargs=2, default=(500, 2500), metavar=("N1", "N2"))
    ap.add_argument(
        "--cpu",
        default="haswell",
        choices=("haswell", "host"),
        help="the CPU the timed processes compile for (default haswell, as the counted ones)",
    )
    ap.add_argument("--no-instr", action="store_true", help="skip the callgrind counts")
    ap.add_argument("--no-extra", action="store_true", help="skip the batch and MuJoCo rounds")
    ap.add_argument("--quick", action="store_true", help="2 rounds, 2 counted processes")
    ap.add_argument("--json", type=Path, help="write every raw number here")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.quick:
        a.rounds, a.instr_processes = 2, 2
    tmp = Path(tempfile.mkdtemp(prefix="tendonarm-compare-"))
    started = time.perf_counter()
    try:
        shutil.copy(PROBE, tmp)  # a copy: editing the probe during a run changes nothing
        revs = [Revision(f"base{i}" if len(a.base) > 1 else "base", b, tmp)
                for i, b in enumerate(a.base)]  # fmt: skip
        revs.append(Revision("head", a.head, tmp))
        for rev in revs:
            rev.cpu = {} if a.cpu == "host" else HASWELL
        names = ", ".join(f"{rev.label} {rev.sha}" for rev in revs)
        print(f"{names}, in {tmp}", file=sys.stderr)
        raw: dict = {}

        def keep(key, value):  # every phase on disk as soon as it is measured
            raw[key] = value
            if a.json:
                a.json.write_text(json.dumps({"raw": raw}, indent=1))

        keep("cold", cold_rounds(revs, a.cold_rounds))
        keep("wall", wall_rounds(revs, a.rounds, a.quick))
        if not a.no_extra:
            shutil.copy(HERE / "mujoco_model.py", tmp)
            keep("extra", extra_rounds(revs, a.rounds, a.quick))
        if not a.no_instr:
            lib = build_callgrind_lib(tmp)
            presets = ["arm2x6", "arm1x2"]
            keep("instr", instr_rounds(revs, a.instr_processes, lib, presets, *a.periods))
        rows = summarise(raw, revs)
        meta = {
            "base": [rev.sha for rev in revs[:-1]],
            "head": revs[-1].sha,
            "cpu": a.cpu,
            "load": os.getloadavg(),
            "elapsed_s": time.perf_counter() - started,
            "date": time.strftime("%F %T %Z"),
        }
        print_table(rows, revs)
        print(f"load average at the end {os.getloadavg()}, {meta['elapsed_s']:.0f} s")
        if a.json:
            a.json.write_text(json.dumps({"meta": meta, "rows": rows, "raw": raw}, indent=1))
    finally:
        if not a.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
