"""A Ctrl-C that Python had to drop is still an interrupt.

When SIGINT lands while Python runs a finaliser or a weakref callback (the
garbage collector's), the KeyboardInterrupt it raises there cannot propagate:
Python prints "Exception ignored in ..." with a traceback and carries on, and a
long run then finishes as if nobody had pressed Ctrl-C (seen once in the
interrupt tests, in a ``WeakSet`` callback). The command line installs
:func:`unraisable_hook`, which records such an interrupt silently, and the
simulation's chunk loop calls :func:`raise_if_interrupted` between chunks.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["raise_if_interrupted", "unraisable_hook"]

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
