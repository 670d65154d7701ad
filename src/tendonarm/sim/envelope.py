"""A min/max envelope of a long log, so that figures cost the same for any duration.

A line figure is a few hundred pixels wide; a 10-minute log at 1 kHz has
600 000 samples per line. :class:`Envelope` splits the rows into
``points / 2`` equal buckets and keeps, per bucket and channel, its minimum
and its maximum in the order they occur (the first at the bucket's first
instant, the second at its last). Drawn as a line, that passes through every
extreme of the signal, so the picture is the one of the full log while the
plot has at most ``points`` vertices per line. A log of at most ``points``
rows is kept as it is.

It is fed block by block (as the loop or a log file hands them over) and never
holds more than one bucket of pending rows besides its output.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DEFAULT_POINTS", "Envelope"]

#: vertices per line of the simulation figures
DEFAULT_POINTS = 2000


class Envelope:
    """Running min/max reduction of ``n_rows`` rows of ``n_channels`` channels.

    Parameters
    ----------
    n_rows : int
        Rows that will be fed in total (decides the bucket length).
    n_channels : int
    points : int
        Largest number of output rows.
    """

    def __init__(self, n_rows: int, n_channels: int, points: int = DEFAULT_POINTS):
        self.bucket = 1 if n_rows <= points else math.ceil(n_rows / (points // 2))
        self._t: list[np.ndarray] = []
        self._d: list[np.ndarray] = []
        self._pend_t = np.zeros(0)
        self._pend_d = np.zeros((0, n_channels))

    def add(self, t: np.ndarray, data: np.ndarray) -> None:
        """Feed rows: ``t`` (n,) [s] and ``data`` (n, n_channels)."""
        if self.bucket == 1:
            self._t.append(np.array(t, dtype=float))
            self._d.append(np.array(data, dtype=float))
            return
        b = self.bucket
        if self._pend_t.size:  # complete the bucket left over from the last block first
            need = b - self._pend_t.size
            self._pend_t = np.concatenate([self._pend_t, t[:need]])
            self._pend_d = np.concatenate([self._pend_d, data[:need]])
            t, data = t[need:], data[need:]
            if self._pend_t.size < b:
                return
            self._reduce(self._pend_t, self._pend_d)
        full = (t.size // b) * b
        self._reduce(t[:full], data[:full])  # views: no copy of the block
        self._pend_t = np.array(t[full:], dtype=float)
        self._pend_d = np.array(data[full:], dtype=float)

    def _reduce(self, t: np.ndarray, data: np.ndarray) -> None:
        if t.size == 0:
            return
        n = t.size // self.bucket if t.size >= self.bucket else 1
        b = t.size // n
        blocks = data.reshape(n, b, data.shape[1])
        i_lo = np.argmin(blocks, axis=1)
        i_hi = np.argmax(blocks, axis=1)
        lo = np.take_along_axis(blocks, i_lo[:, None, :], axis=1)[:, 0, :]
        hi = np.take_along_axis(blocks, i_hi[:, None, :], axis=1)[:, 0, :]
        lo_first = i_lo <= i_hi
        first = np.where(lo_first, lo, hi)
        second = np.where(lo_first, hi, lo)
        tb = t.reshape(n, b)
        out_t = np.column_stack([tb[:, 0], tb[:, -1]]).ravel()
        out_d = np.stack([first, second], axis=1).reshape(2 * n, data.shape[1])
        self._t.append(out_t)
        self._d.append(out_d)

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """``(time, data)`` of the envelope, time non-decreasing."""
        if self._pend_t.size:
            self._reduce(self._pend_t, self._pend_d)
            self._pend_t = np.zeros(0)
            self._pend_d = self._pend_d[:0]
        if not self._t:
            return np.zeros(0), self._pend_d[:0].copy()
        return np.concatenate(self._t), np.concatenate(self._d)
