"""How the identification's messages name its arguments, so that each caller can spell them.

A message that names an argument (an error, the advice of a verdict) is written as a
template in which ``{name}`` stands for the parameter and ``{name=value}`` for the
parameter given that value. :func:`render` spells them as a Python call would
(``detect_changes``, ``model="kv"``, ``offset=True``); the command line passes its own
spelling (``--detect-changes``, ``--model kv``, ``--offset``), so the library speaks of
parameters and ``tendonarm identify`` of its flags, from the same message.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from tendonarm.errors import LogFormatError, TendonarmError

__all__ = ["LogOptionError", "OptionError", "Spelling", "python_spelling", "render"]

#: ``spell(name, value)``: how a message names parameter ``name`` (given ``value``, or None).
Spelling = Callable[[str, "str | None"], str]

_REFERENCE = re.compile(r"\{(\w+)(?:=([^{}]*))?\}")


def python_spelling(name: str, value: str | None) -> str:
    """A parameter as a Python call names it: ``name``, ``name=True``, ``name="value"``.

    Parameters
    ----------
    name : str
        The parameter.
    value : str or None
        The value the message is about, as written in the template, or None.

    Returns
    -------
    str
    """
    if value is None:
        return name
    if value in ("True", "False", "None") or re.fullmatch(r"[-+.0-9e]+", value):
        return f"{name}={value}"
    return f'{name}="{value}"'


def render(template: str, spell: Spelling = python_spelling) -> str:
    """A message template with its parameter references spelled by ``spell``.

    Parameters
    ----------
    template : str
        Text with ``{name}`` and ``{name=value}`` references.
    spell : callable, optional
        ``spell(name, value) -> str``; default :func:`python_spelling`.

    Returns
    -------
    str
    """
    return _REFERENCE.sub(lambda m: spell(m.group(1), m.group(2)), template)


class OptionError(TendonarmError):
    """An argument that is wrong or contradicts another, in a message that names parameters.

    ``str(error)`` names them as Python does; :meth:`render` as a caller wants.

    Parameters
    ----------
    template : str
        The message, with ``{name}`` / ``{name=value}`` references (:func:`render`).
    """

    def __init__(self, template: str) -> None:
        super().__init__(render(template))
        self.template = template

    def render(self, spell: Spelling) -> str:
        """The message with the parameters spelled by ``spell``.

        Parameters
        ----------
        spell : callable
            ``spell(name, value) -> str``.

        Returns
        -------
        str
        """
        return render(self.template, spell)


class LogOptionError(OptionError, LogFormatError):
    """A log that cannot be used with the arguments given, naming the argument that would help.

    A :class:`~tendonarm.errors.LogFormatError` (the log is the problem) whose message
    names parameters as :class:`OptionError` does, so the command line can spell them
    as its flags.

    Parameters
    ----------
    template : str
        The message, with ``{name}`` / ``{name=value}`` references (:func:`render`).
    """
