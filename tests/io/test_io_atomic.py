"""Atomic writers: an interrupt at any point leaves the previous output, and no ``.part``."""

from __future__ import annotations

import os

import pytest

from tendonarm.io import atomic
from tendonarm.io.atomic import atomic_dir, atomic_file


def _interrupt_after(monkeypatch, name):
    """Make ``os.<name>`` do its work, then raise KeyboardInterrupt (Ctrl-C right after it)."""
    real = getattr(os, name)

    def created_then_interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, name, created_then_interrupted)


def test_interrupt_right_after_the_temporary_file_is_created(tmp_path, monkeypatch):
    target = tmp_path / "log.csv"
    target.write_text("previous")
    _interrupt_after(monkeypatch, "open")
    with pytest.raises(KeyboardInterrupt), atomic_file(target) as fh:
        fh.write("new")
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


def test_interrupt_right_after_the_temporary_folder_is_created(tmp_path, monkeypatch):
    target = tmp_path / "out"
    target.mkdir()
    (target / "a.txt").write_text("previous")
    _interrupt_after(monkeypatch, "mkdir")
    with pytest.raises(KeyboardInterrupt), atomic_dir(target) as tmp:
        (tmp / "a.txt").write_text("new")
    assert (target / "a.txt").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_results_have_ordinary_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        with atomic_file(tmp_path / "f.txt") as fh:
            fh.write("x")
        with atomic_dir(tmp_path / "d"):
            pass
    finally:
        os.umask(mask)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755


def test_a_name_taken_by_someone_else_is_not_removed(tmp_path, monkeypatch):
    target = tmp_path / "out"
    taken = tmp_path / ".out.taken.part"
    taken.mkdir()
    monkeypatch.setattr(atomic, "_sibling", lambda path, suffix: taken)
    with pytest.raises(FileExistsError), atomic_dir(target):
        pass
    assert taken.is_dir() and not target.exists()
