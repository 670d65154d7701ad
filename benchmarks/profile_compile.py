"""What a cold run compiles: every numba compilation, its signature and its seconds.

``python -m benchmarks.profile_compile [--json F] -- reproduce --quick --out /tmp/r``
runs a ``tendonarm`` command in this process with a listener on numba's
``numba:compile`` events and prints one row per compilation (a dispatcher and
one signature): the wall seconds it took with and without the compilations it
started inside (its callees), and the experiment (or the command) in whose
time it fell. Run it with an empty ``NUMBA_CACHE_DIR``, else most kernels load
from the cache and raise no event.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from dataclasses import asdict, dataclass, field

from numba.core import event

__all__ = ["Compilation", "CompileRecorder", "main"]


@dataclass
class Compilation:
    """One numba compilation: a dispatcher's specialisation for one signature.

    Attributes
    ----------
    name : str
        ``module.function`` of the kernel.
    signature : str
        The argument types numba compiled it for.
    total_s : float
        Wall seconds from the start to the end of the compilation [s].
    self_s : float
        ``total_s`` less the compilations started inside it [s].
    phase : str
        The experiment (or the label) running when it started.
    """

    name: str
    signature: str
    total_s: float = 0.0
    self_s: float = 0.0
    phase: str = ""
    children_s: float = field(default=0.0, repr=False)


class CompileRecorder(event.Listener):
    """Records every ``numba:compile`` event of the process, nested ones included."""

    def __init__(self):
        self.done: list[Compilation] = []
        self.phase = ""
        self._local = threading.local()

    def on_start(self, ev):
        stack = self._local.__dict__.setdefault("stack", [])
        disp = ev.data["dispatcher"]
        func = getattr(disp, "py_func", None)
        name = f"{getattr(func, '__module__', '?')}.{getattr(func, '__name__', disp)}"
        sig = ev.data.get("args")
        stack.append((Compilation(name, str(sig), phase=self.phase), time.perf_counter()))

    def on_end(self, ev):
        comp, t0 = self._local.stack.pop()
        comp.total_s = time.perf_counter() - t0
        comp.self_s = comp.total_s - comp.children_s
        if self._local.stack:
            self._local.stack[-1][0].children_s += comp.total_s
        self.done.append(comp)


def _hook_experiments(recorder: CompileRecorder) -> None:
    """Label compilations by the experiment whose ``run`` is executing."""
    from tendonarm import experiments

    for spec in experiments.EXPERIMENTS.values():
        run = spec.run

        def labelled(*a, _run=run, _id=spec.id, **k):
            recorder.phase = _id
            try:
                return _run(*a, **k)
            finally:
                recorder.phase = ""

        object.__setattr__(spec, "run", labelled)


def _table(done: list[Compilation]) -> str:
    rows = sorted(done, key=lambda c: -c.self_s)
    lines = [f"{'self s':>7} {'total s':>8} {'phase':>5}  kernel  [signature]"]
    for c in rows:
        lines.append(
            f"{c.self_s:7.2f} {c.total_s:8.2f} {c.phase:>5}  {c.name}  {c.signature[:160]}"
        )
    by_phase: dict[str, float] = {}
    for c in done:
        by_phase[c.phase or "-"] = by_phase.get(c.phase or "-", 0.0) + c.self_s
    lines.append(
        f"{len(done)} compilations of {len({c.name for c in done})} kernels, "
        f"{sum(c.self_s for c in done):.1f} s; by phase: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in by_phase.items())
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run ``tendonarm ARGS`` under the recorder, print the compilations."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="write the compilations here as JSON")
    ap.add_argument("args", nargs=argparse.REMAINDER, help="tendonarm's arguments, after --")
    ns = ap.parse_args(argv)
    args = [a for a in ns.args if a != "--"] or ["reproduce", "--quick"]
    recorder = CompileRecorder()
    event.register("numba:compile", recorder)
    _hook_experiments(recorder)
    from tendonarm.cli import cli

    t0 = time.perf_counter()
    try:
        cli.main(args=args, standalone_mode=False)
    finally:
        wall = time.perf_counter() - t0
        print(_table(recorder.done), file=sys.stderr)
        print(f"command wall {wall:.1f} s", file=sys.stderr)
        if ns.json:
            with open(ns.json, "w") as fh:
                json.dump([asdict(c) for c in recorder.done], fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
