"""Ctrl-C (SIGINT) during ``simulate`` and ``reproduce``: the previous output or none.

A real ``python -m tendonarm ...`` process is interrupted while it simulates and
while it writes its folder. Afterwards the output folder holds exactly the bytes
of the previous complete run (or does not exist if there was none), no temporary
``.part``/``.old`` sibling is left, and the process has printed one line and
exited with code 130.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import leftovers, tendonarm

INTERRUPTED = "interrupted; no partial output was written"


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _interrupt(args: list[str], cwd: Path, *, after: float, when=None, timeout: float = 120.0):
    """Start ``python -m tendonarm ARGS``, send SIGINT ``after`` seconds or once ``when()``."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "tendonarm", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started = time.monotonic()
    while proc.poll() is None and time.monotonic() - started < timeout:
        waited = time.monotonic() - started
        if (when is None and waited >= after) or (when is not None and when()):
            break
        time.sleep(0.01)
    finished_early = proc.poll() is not None
    if not finished_early:
        proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err, finished_early


def _part_sibling(out: Path):
    return lambda: any(p.name.endswith(".part") for p in out.parent.glob(f".{out.name}.*"))


def _assert_clean_interrupt(code, err, finished_early):
    assert not finished_early, "the run finished before it could be interrupted"
    assert "Traceback" not in err, err
    assert code == 130, (code, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines == [INTERRUPTED], err


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A complete earlier output of ``simulate arm2x6`` (0.2 s, with figures)."""
    tmp = tmp_path_factory.mktemp("previous")
    run = tendonarm("simulate", "arm2x6", "--duration", "0.2", "--out", "out", "--quiet", cwd=tmp)
    assert run.returncode == 0, run.stderr
    snap = _snapshot(tmp / "out")
    assert {"log.parquet", "log.json"} <= set(snap) and any(k.startswith("figures/") for k in snap)
    return snap


def _seed_previous(tmp_path: Path, snap: dict[str, bytes]) -> Path:
    out = tmp_path / "out"
    for name, data in snap.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(data)
    return out


@pytest.mark.parametrize("phase", ["simulating", "writing"])
def test_sigint_during_simulate_keeps_the_previous_output(tmp_path, previous, phase):
    out = _seed_previous(tmp_path, previous)
    args = ["simulate", "arm2x6", "--duration", "60", "--out", str(out), "--quiet"]
    if phase == "simulating":
        code, _, err, early = _interrupt(args, tmp_path, after=2.0)
    else:  # once the new folder is being assembled beside the old one
        code, _, err, early = _interrupt(args, tmp_path, after=0, when=_part_sibling(out))
    _assert_clean_interrupt(code, err, early)
    assert _snapshot(out) == previous  # byte for byte
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no .part or .old sibling


def test_sigint_during_simulate_without_previous_output_leaves_nothing(tmp_path):
    out = tmp_path / "out"
    args = ["simulate", "arm2x6", "--duration", "60", "--out", str(out), "--quiet"]
    code, _, err, early = _interrupt(args, tmp_path, after=0, when=_part_sibling(out))
    _assert_clean_interrupt(code, err, early)
    assert not out.exists()
    assert leftovers(tmp_path) == []


@pytest.mark.skipif(
    importlib.util.find_spec("tendonarm.cli.reproduce") is None,
    reason="tendonarm reproduce (cli/reproduce.py) is not there yet",
)
@pytest.mark.parametrize("previous_report", [True, False])
def test_sigint_during_reproduce_keeps_the_previous_report(tmp_path, previous_report):
    out = tmp_path / "report"
    before = {}
    if previous_report:  # a stand-in for an earlier complete report
        before = {
            "report.html": b"<html>previous</html>\n",
            "results.json": b"{}\n",
            "figures/e1.png": b"\x89PNG previous",
        }
        for name, data in before.items():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            (out / name).write_bytes(data)
    args = ["reproduce", "--quick", "--out", str(out), "--quiet"]
    # after 2 s, and only once the new report is being assembled beside the old one
    started = time.monotonic()
    code, _, err, early = _interrupt(
        args,
        tmp_path,
        after=0,
        when=lambda: time.monotonic() - started >= 2.0 and _part_sibling(out)(),
    )
    _assert_clean_interrupt(code, err, early)
    if previous_report:
        assert _snapshot(out) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
    else:
        assert not out.exists() and leftovers(tmp_path) == []


def test_interrupt_message_is_what_the_cli_prints():
    """The text the tests expect is the one the command group prints (cli/__init__.py)."""
    source = (Path(importlib.util.find_spec("tendonarm.cli").origin)).read_text()
    assert INTERRUPTED in source
    assert os.name == "posix"  # SIGINT semantics as on the CI machine


def test_interrupt_between_the_two_renames_keeps_the_previous_output(tmp_path, monkeypatch):
    """The swap's narrow window, hit deterministically: the second rename raises Ctrl-C."""
    from tendonarm.io import atomic

    target = tmp_path / "out"
    target.mkdir()
    (target / "log.csv").write_text("previous\n")
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt), atomic.atomic_dir(target) as tmp:
        (tmp / "log.csv").write_text("new\n")
    monkeypatch.undo()
    assert len(calls) == 3  # previous -> .old, new -> out (interrupted), .old moved back
    assert (target / "log.csv").read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
