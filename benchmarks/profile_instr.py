"""A control period's instructions by compiled function: ``python -m benchmarks.profile_instr``.

Run from a checkout of the repository, in the project's venv, with valgrind and gcc::

    python -m benchmarks.profile_instr arm2x6            # 1000 periods of the closed loop
    python -m benchmarks.profile_instr arm1x2 --periods 500 --top 30
    python -m benchmarks.profile_instr arm2x6 --round    # the Python round instead

It runs ``simulate()`` once natively (compiling, or loading from the cache, code for
``NUMBA_CPU_NAME=haswell`` as ``benchmarks/compare.py`` does: valgrind 3.19 cannot
decode AVX-512), then once more in a child process under
``valgrind --tool=callgrind --dump-instr=yes`` with instrumentation switched on only
around the compiled loop's call (callgrind's client requests, as compare.py's probe).
numba's JIT code has no symbols that valgrind can see, so the child also writes where
each compiled function lies: every library numba loads from the cache carries its ELF
object, whose symbol table (``nm -S``) gives each function's offset and size, and one
exported symbol's address (``get_pointer_to_function``) gives the object's base. The
report is each function's *self* instructions per period (what numba and LLVM inlined
into a function counts as its own), and the calls per period of the library functions
(``exp``, ``sincos``) beside them. The loop call's own costs (the dispatcher, the chunk's
set-up) are spread over the periods: about 130 instructions per period at 500 periods.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import ctypes
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.compare import HASWELL, build_callgrind_lib

__all__ = ["CALLGRIND_FLAGS", "breakdown", "main"]

#: valgrind's options for :func:`breakdown`'s dump: per instruction, nothing compressed.
CALLGRIND_FLAGS = ("--tool=callgrind", "--instr-atstart=no", "--dump-instr=yes",
                   "--dump-line=no", "--compress-pos=no", "--compress-strings=no")  # fmt: skip


def _count_round(cg, p, periods: int) -> None:
    """Count ``periods`` rounds ``plant.step(ctrl.step(plant.measure()))`` after 200 uncounted."""
    import tendonarm

    plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    for _ in range(200):
        plant.step(ctrl.step(plant.measure()))
    cg.ta_start()
    for _ in range(periods):
        plant.step(ctrl.step(plant.measure()))
    cg.ta_dump(b"round")
    cg.ta_stop()


def _child(preset: str, periods: int, symbols: str, what: str = "loop") -> None:
    """Under callgrind: the counted loop call (or rounds), then the map of every compiled
    function."""
    import numba.core.codegen as codegen

    objects: dict[int, tuple] = {}
    original = codegen.CPUCodeLibrary._set_compiled_object

    def record(self, value):
        objects[id(self)] = (self, value)
        return original(self, value)

    codegen.CPUCodeLibrary._set_compiled_object = record

    import tendonarm
    from tendonarm.sim import simulate, simulator

    cg = ctypes.CDLL(os.environ["TA_CALLGRIND_LIB"])
    cg.ta_dump.argtypes = [ctypes.c_char_p]
    p = tendonarm.make(preset)
    simulate(p, duration=0.01)  # loaded from the cache, outside instrumentation
    if what == "round":
        _count_round(cg, p.replace(duration=60.0), periods)
    inner = simulator.run_loop

    def counted(*args):
        cg.ta_start()
        inner(*args)
        cg.ta_dump(b"loop")
        cg.ta_stop()

    simulator.run_loop = counted
    d = periods * p.controller.T
    if what == "loop":
        simulate(p, duration=d, chunk_seconds=d)
    simulator.run_loop = inner
    out, seen = [], set()
    for lib, obj in objects.values():
        with tempfile.NamedTemporaryFile(suffix=".o") as f:
            f.write(obj)
            f.flush()
            nm = subprocess.run(["nm", "-S", "--defined-only", f.name], capture_output=True,
                                text=True).stdout  # fmt: skip
        funcs = [
            (int(a, 16), int(size, 16), kind, name)
            for a, size, kind, name in (
                line.split() for line in nm.splitlines() if line.count(" ") == 3
            )
            if kind.lower() in ("t", "w")
        ]
        # the base from a global symbol: a weak one (a callee linked into several
        # libraries) resolves to whichever copy was loaded first
        base = next(
            (lib.get_pointer_to_function(n) - a for a, _, kind, n in funcs
             if kind == "T" and lib.get_pointer_to_function(n)),
            None,
        )  # fmt: skip
        for a, size, _, n in funcs if base is not None else ():
            if base + a not in seen:
                seen.add(base + a)
                out.append((base + a, size, n))
    Path(symbols).write_text(json.dumps(out))


def _short(name: str) -> str:
    """A numba symbol's dotted name (``_ZN9tendonarm3sim6kernel8run_loopB..``: the loop)."""
    if not name.startswith("_ZN"):
        return name
    parts, i = [], 3
    while i < len(name) and name[i].isdigit():
        j = i
        while name[j].isdigit():
            j += 1
        k = int(name[i:j])
        parts.append(name[j : j + k])
        i = j + k
    return ".".join(parts[1:] if parts[:1] == ["tendonarm"] else parts)


def breakdown(dump: Path, symbols: Path, periods: int) -> tuple[float, list, dict]:
    """``(total, [(function, self instructions)], {library function: calls})`` per period."""
    funcs = sorted(json.loads(symbols.read_text()))
    starts = [f[0] for f in funcs]
    cost: collections.Counter = collections.Counter()
    calls: collections.Counter = collections.Counter()
    fn = cfn = "?"
    after_call = False
    for line in dump.read_text().splitlines():
        if line.startswith("fn="):
            fn = line[3:]
        elif line.startswith("cfn="):
            cfn = line[4:]
        elif line.startswith("calls="):
            calls[cfn] += int(line.split()[0][6:])
            after_call = True
        elif line.startswith("0x"):
            if after_call:  # the call's inclusive cost, counted where it is spent
                after_call = False
                continue
            addr, n = line.split()[:2]
            i = bisect.bisect_right(starts, int(addr, 16)) - 1
            inside = i >= 0 and int(addr, 16) < funcs[i][0] + funcs[i][1]
            cost[_short(funcs[i][2]) if inside else fn] += int(n)
    total = sum(cost.values()) / periods
    rows = [(name, c / periods) for name, c in cost.most_common()]
    lib_calls = {k: v / periods for k, v in calls.items() if not k.startswith("0x")}
    return total, rows, lib_calls


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("preset", nargs="?", default="arm2x6")
    parser.add_argument("--periods", type=int, default=1000)
    parser.add_argument("--top", type=int, default=20)
    parser.add_argument(
        "--round",
        action="store_true",
        help="count Python rounds plant.step(ctrl.step(plant.measure())) instead",
    )
    parser.add_argument("--child", nargs=2, metavar=("PERIODS", "SYMBOLS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.preset, int(args.child[0]), args.child[1], "round" if args.round else "loop")
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = {**os.environ, **HASWELL, "TA_CALLGRIND_LIB": str(build_callgrind_lib(tmp))}
        warm = "import tendonarm; from tendonarm.sim import simulate; "
        warm += f"p = tendonarm.make({args.preset!r}); simulate(p, duration=0.01); "
        warm += (
            "pl, c = tendonarm.Plant(p), tendonarm.Controller(p); pl.step(c.step(pl.measure()))"
        )
        subprocess.run([sys.executable, "-c", warm], env=env, check=True)
        out = tmp / "callgrind.out"
        cmd = ["valgrind", *CALLGRIND_FLAGS, f"--callgrind-out-file={out}", sys.executable,
               "-m", "benchmarks.profile_instr", args.preset, "--child", str(args.periods),
               str(tmp / "symbols.json"), *(["--round"] if args.round else [])]  # fmt: skip
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        dump = next(tmp.glob("callgrind.out.*"))
        total, rows, lib_calls = breakdown(dump, tmp / "symbols.json", args.periods)
    what = "Python round" if args.round else "control period"
    print(f"{args.preset}: {total:.0f} instructions per {what} (self, per function)\n")
    print("| function | instructions | share | calls |\n| --- | ---: | ---: | ---: |")
    for name, c in rows[: args.top]:
        n = lib_calls.get(name)
        print(f"| {name} | {c:.0f} | {100 * c / total:.1f} % | {'' if n is None else f'{n:g}'} |")


if __name__ == "__main__":
    main()
