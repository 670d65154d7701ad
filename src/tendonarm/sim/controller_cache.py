"""Controller arrays built once per distinct controller, for runs that differ elsewhere.

Building a controller's arrays (:func:`~tendonarm.control.stack.controller_arrays`:
the design, every filter discretised by Tustin's method) takes about 10 ms for
``arm2x6``, most of a short :func:`~tendonarm.simulate` call (11.4 ms CPU for a
0.01 s run, 17 ms for 1 s, 2026-12-20). Runs that differ only in what the
controller does not see (the seed, the duration, the true environment's Ke, De
and changes: the controller knows the environment's kind, geometry and q_c) can
share them. Whether they really do is checked, not assumed: the first time a
controller meets a second such run, its arrays are built again for that run and
compared; only equal arrays are shared from then on.
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from dataclasses import fields
from typing import Any

import numpy as np

from tendonarm.control.stack import controller_arrays
from tendonarm.model.params import SystemParams

__all__ = ["ControllerCache", "shared_controllers"]

#: What does not identify a run's controller: the run's own fields (of SystemParams) and
#: the true environment's (of its ``environment``).
RUN_FIELDS = ("seed", "duration")
TRUE_FIELDS = ("Ke", "De", "changes")


@functools.cache
def _kept(cls: type, set_aside: tuple[str, ...]) -> tuple[str, ...]:
    """The field names of the dataclass ``cls`` but ``set_aside``."""
    return tuple(f.name for f in fields(cls) if f.name not in set_aside)


def _split(p: SystemParams) -> tuple[tuple, tuple]:
    """``(what identifies p's controller, what varies from run to run)``, as hashable tuples."""
    env = p.environment
    kept_p = _kept(type(p), (*RUN_FIELDS, "environment"))
    kept_env = _kept(type(env), TRUE_FIELDS)
    identity = (
        tuple(getattr(p, n) for n in kept_p),
        tuple(getattr(env, n) for n in kept_env),
    )
    varying = tuple(getattr(p, n) for n in RUN_FIELDS)
    return identity, varying + tuple(getattr(env, n) for n in TRUE_FIELDS)


def _same_arrays(a, b) -> bool:
    for u, v in zip(a, b, strict=True):
        if isinstance(u, np.ndarray):
            if u.shape != v.shape or not np.array_equal(u, v):
                return False
        elif u != v:
            return False
    return True


class ControllerCache:
    """Controller arrays per distinct controller, safe to share between threads.

    Parameters
    ----------
    max_entries : int, optional
        Keep at most this many controllers, the least recently used leaving first;
        default no limit (a batch's, which ends with the batch).

    Attributes
    ----------
    built : int
        How many times arrays were built (a new controller once, and once more to
        check it against the first run that differs only in what it does not see).

    Notes
    -----
    Looked up by a tuple of the run's fields: no new parameter set is built and no
    validation runs, so a sweep's run costs a few tens of microseconds here. The
    arrays are read-only in the compiled loop, so one set serves concurrent runs.
    """

    def __init__(self, max_entries: int | None = None):
        self.max_entries = max_entries
        self.built = 0
        self._lock = threading.Lock()
        # identity -> [arrays, the varying fields they were built for, shared: None/True/False]
        self._entries: OrderedDict[tuple, list[Any]] = OrderedDict()

    def get(self, p: SystemParams):
        """The controller arrays of ``p``, built or shared.

        Parameters
        ----------
        p : SystemParams

        Returns
        -------
        ControllerArrays
            Equal to ``controller_arrays(p)``, array for array.
        """
        identity, varying = _split(p)
        with self._lock:
            entry = self._entries.get(identity)
            if entry is None:
                C = controller_arrays(p)
                self.built += 1
                self._entries[identity] = [C, varying, None]
                if self.max_entries is not None and len(self._entries) > self.max_entries:
                    self._entries.popitem(last=False)
                return C
            self._entries.move_to_end(identity)
            C, first, shared = entry
            if shared or varying == first:
                return C
            if shared is None:  # the first run that differs elsewhere decides
                own = controller_arrays(p)
                self.built += 1
                entry[2] = _same_arrays(C, own)
                return C if entry[2] else own
            self.built += 1  # this controller depends on what the run varies: built below,
        return controller_arrays(p)  # outside the lock, so that other threads go on


#: The cache :func:`~tendonarm.simulate` uses when it is not handed arrays: a loop of
#: runs over seeds or environments builds its controller once.
shared_controllers = ControllerCache(max_entries=32)
