"""Write files and folders so that an interrupted run never leaves half of one.

Every writer goes to a temporary sibling first and is renamed into place only
when complete (``os.replace`` is atomic on POSIX within one file system).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_dir", "atomic_file", "write_text_atomic"]


def _sibling(path: Path, suffix: str) -> Path:
    """A fresh hidden name beside ``path`` (not created)."""
    return path.parent / f".{path.name}.{secrets.token_hex(6)}{suffix}"


@contextlib.contextmanager
def atomic_file(path: str | Path, mode: str = "w", **kw) -> Iterator:
    """Open a temporary file beside ``path``; on success rename it to ``path``.

    On any exception (KeyboardInterrupt included) the temporary file is
    removed and ``path`` keeps its previous content, or stays absent.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the name is chosen before the ``try`` and the file created inside it, so that an
    # interrupt at any point leaves nothing behind (with mkstemp, Ctrl-C between the
    # creation and the ``try`` left a .part: seen once in the interrupt tests)
    tmp = _sibling(path, ".part")
    ours = True
    try:
        try:
            # O_EXCL: never another's file; mode 0o666 under the umask, as for any file
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            ours = False
            raise
        with open(tmp, mode, **kw) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        if ours:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_file(path, "w", encoding="utf-8") as fh:
        fh.write(text)


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Build a folder in a temporary sibling; on success swap it in for ``path``.

    Yields the temporary folder to write into. The previous ``path`` (if any)
    is replaced only after everything was written; on failure or interrupt
    it is left untouched and the temporary folder is removed.
    """
    path = Path(path).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(path, ".part")  # named before the try, created inside it (atomic_file)
    old: Path | None = None
    ours = True
    try:
        try:
            os.mkdir(tmp, 0o777)
        except FileExistsError:
            ours = False
            raise
        yield tmp
        if path.exists():
            old = _sibling(path, ".old")
            # the two renames are not one atomic step: should anything interrupt between
            # them, the except branch below moves the previous folder back
            os.replace(path, old)
            os.replace(tmp, path)
            moved, old = old, None
            shutil.rmtree(moved, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        if old is not None and old.exists() and not path.exists():
            os.replace(old, path)
        if ours:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
