"""A Ctrl-C that Python had to drop is still an interrupt.

When SIGINT lands while Python runs a finaliser or a weakref callback (the
garbage collector's), the KeyboardInterrupt it raises there cannot propagate:
Python prints "Exception ignored in ..." with a traceback and carries on, and a
long run then finishes as if nobody had pressed Ctrl-C (seen once in the
interrupt tests, in a ``WeakSet`` callback). The command line installs
:func:`unraisable_hook`, which records such an interrupt silently, and the
simulation's chunk loop calls :func:`raise_if_interrupted` between chunks.

Once the command line has handled an interrupt it leaves through
:func:`exit_interrupted`, because ``sys.exit(130)`` does not always give 130:
CPython marks a KeyboardInterrupt "unhandled" when it passes out of code run from
a *string* (``eval``/``exec`` of source, which numba, dataclasses and
namedtuple use while modules import) and, under ``python -m`` (where a SystemExit
returns to ``Py_RunMain`` instead of exiting at once), ends the process by SIGINT
after finalising even if the program caught it (``run_eval_code_obj`` sets
``_Py_UnhandledKeyboardInterrupt``; ``Py_RunMain`` reads it). A Ctrl-C 0.55-0.85 s
after ``python -m tendonarm simulate`` started, while numba imported, exited -2 in
5 of 8 tries (2026-12-20); afterwards, 130 in 40 of 40 from 0.2 to 2.15 s.
"""

from __future__ import annotations

import atexit
import os
import sys
from typing import Any, NoReturn

__all__ = ["EXIT_INTERRUPTED", "exit_interrupted", "raise_if_interrupted", "unraisable_hook"]

#: The exit status of an interrupted command: 128 + SIGINT, as a shell reports it.
EXIT_INTERRUPTED = 130

_dropped = False


def unraisable_hook(unraisable: Any) -> None:
    """``sys.unraisablehook`` that keeps a dropped KeyboardInterrupt for later.

    Parameters
    ----------
    unraisable : sys.UnraisableHookArgs
        What Python could not raise; anything but a KeyboardInterrupt goes to the
        default hook.
    """
    global _dropped
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        _dropped = True
        return
    sys.__unraisablehook__(unraisable)


def raise_if_interrupted() -> None:
    """Raise the KeyboardInterrupt that :func:`unraisable_hook` kept, if any.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C was pressed while Python could not raise it.
    """
    global _dropped
    if _dropped:
        _dropped = False
        raise KeyboardInterrupt


def exit_interrupted(code: int = EXIT_INTERRUPTED) -> NoReturn:
    """End the process with ``code`` after an interrupt was handled, whatever CPython marked.

    Runs the ``atexit`` handlers and flushes the standard streams (what a normal exit
    would do before it could turn into a death by SIGINT), then ``os._exit``. Call it
    only after every ``finally`` and ``with`` block has unwound, as at the top of the
    command line.

    Parameters
    ----------
    code : int, optional
        The exit status, 130 (128 + SIGINT) unless told.
    """
    atexit._run_exitfuncs()  # the handlers a normal exit runs, before os._exit skips them
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can be said there
            pass
    os._exit(code)
