"""A Ctrl-C that lands where Python cannot raise it (a weakref callback) still interrupts."""

from __future__ import annotations

import gc
import subprocess
import sys
import weakref

import pytest

import tendonarm
from tendonarm import _interrupt
from tendonarm.sim import simulate


class _Dropped:
    pass


def _drop_an_interrupt(monkeypatch):
    """Raise KeyboardInterrupt inside a weakref callback, as SIGINT can during a collection."""
    monkeypatch.setattr(sys, "unraisablehook", _interrupt.unraisable_hook)

    def callback(_ref):
        raise KeyboardInterrupt

    obj = _Dropped()
    ref = weakref.ref(obj, callback)
    del obj
    gc.collect()
    return ref


def test_a_dropped_interrupt_is_raised_at_the_next_check(monkeypatch):
    _drop_an_interrupt(monkeypatch)  # Python swallows it here: nothing propagates
    with pytest.raises(KeyboardInterrupt):
        _interrupt.raise_if_interrupted()
    _interrupt.raise_if_interrupted()  # once only


def test_simulate_stops_at_the_chunk_after_a_dropped_interrupt(monkeypatch):
    _drop_an_interrupt(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        simulate(tendonarm.make("arm1x2"), duration=0.5, chunk_seconds=0.1)


def test_other_unraisable_errors_go_to_the_default_hook(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "__unraisablehook__", seen.append)
    monkeypatch.setattr(sys, "unraisablehook", _interrupt.unraisable_hook)

    def callback(_ref):
        raise ValueError("not an interrupt")

    obj = _Dropped()
    ref = weakref.ref(obj, callback)  # noqa: F841
    del obj
    gc.collect()
    assert len(seen) == 1 and seen[0].exc_type is ValueError
    _interrupt.raise_if_interrupted()  # nothing kept


# The Ctrl-C lands in `simulate` while it loads the scenario, and passes through code run
# from a string, as numba's, dataclasses' and namedtuple's do while modules import: CPython
# then marks the interrupt unhandled and, after a plain sys.exit(130), ends the process by
# SIGINT (-2) instead. Only under ``python -m`` (runpy), which is how the scripts run here:
# a script's SystemExit exits at once, before Python looks at that mark.
_INTERRUPT_IN_EXEC = """
import tendonarm.config
from tendonarm.cli import main

def interrupted(*args, **kwargs):
    {body}

tendonarm.config.load_system = interrupted
main(["simulate", "arm1x2", "--duration", "0.1", "--out", "never", "--quiet"])
"""


def _python_m(tmp_path, script: str) -> subprocess.CompletedProcess:
    """Run ``script`` as ``python -m`` a module, in a folder of its own under ``tmp_path``."""
    (tmp_path / "case").mkdir()
    (tmp_path / "case" / "interrupt_case.py").write_text(script)
    command = [sys.executable, "-m", "interrupt_case"]
    return subprocess.run(command, capture_output=True, text=True, timeout=60,
                          cwd=tmp_path / "case")  # fmt: skip


@pytest.mark.parametrize(
    "body",
    [
        'exec("raise KeyboardInterrupt")',  # through a string: the case sys.exit gets wrong
        "raise KeyboardInterrupt",  # plain
        'try:\n        exec("raise KeyboardInterrupt")\n    finally:\n        print("cleaned")',
    ],
)
def test_an_interrupted_command_exits_130_with_one_line(tmp_path, body):
    run = _python_m(tmp_path, _INTERRUPT_IN_EXEC.format(body=body))
    assert run.returncode == _interrupt.EXIT_INTERRUPTED, (run.returncode, run.stderr)
    assert [line for line in run.stderr.splitlines() if line.strip()] == [
        "interrupted; no partial output was written"
    ]
    assert run.stdout == ("cleaned\n" if "finally" in body else "")
    assert not (tmp_path / "case" / "never").exists()


def test_an_interrupted_exit_runs_the_exit_handlers_and_flushes(tmp_path):
    script = (
        "import atexit, sys\n"
        "from tendonarm._interrupt import exit_interrupted\n"
        "atexit.register(lambda: print('handler ran'))\n"
        "sys.stdout.write('buffered, no newline')\n"
        "exit_interrupted(7)\n"
    )
    run = _python_m(tmp_path, script)
    assert run.returncode == 7
    assert run.stdout == "buffered, no newlinehandler ran\n"
