"""Uniform pseudo-random generators that reproduce the thesis's C code bit for bit.

:class:`LaggedFibonacciGenerator` and :class:`CRandLCG`, and the LFSR of a PRBS
(:func:`lfsr_fill`); the excitation signals are in :mod:`.excitation`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonarm._jit import jit
from tendonarm.errors import TendonarmError

__all__ = ["CRandLCG", "LaggedFibonacciGenerator", "check_count", "lfsr_fill"]


@jit
def _lfg_fill(buf, pos, j, k, modulus, out):
    """Advance an additive lagged-Fibonacci generator len(out) steps.

    ``buf`` (int64, length k) is a ring of the last k words with ``buf[pos]`` the
    oldest, F_{n-k}; F_{n-j} sits k - j slots later.  Returns the new ``pos``.
    """
    n = out.shape[0]
    for i in range(n):
        jj = pos + k - j
        if jj >= k:
            jj -= k
        v = buf[pos] + buf[jj]  # F_n = F_{n-k} + F_{n-j}; both < m, so one subtraction
        if v >= modulus:
            v -= modulus
        buf[pos] = v  # the newest word replaces the oldest
        out[i] = v
        pos += 1
        if pos == k:
            pos = 0
    return pos


@jit
def _lcg_fill(state, multiplier, increment, mask, shift, out_mask, out):
    """Advance ``state <- (a state + c) & mask`` len(out) steps; out = (state >> shift) & out_mask.

    state < 2^31 and a < 2^31, so the product stays below 2^62 (int64-safe).
    Returns the new state.
    """
    s = state
    for i in range(out.shape[0]):
        s = (s * multiplier + increment) & mask
        out[i] = (s >> shift) & out_mask
    return s


@jit
def lfsr_fill(state, order, tap_mask, out):
    """Fibonacci LFSR: output the low bit, shift right, feed the tap parity in at the top.

    Returns the new state (never 0 when started non-zero).
    """
    s = state
    top = order - 1
    for i in range(out.shape[0]):
        out[i] = s & 1
        v = s & tap_mask
        p = 0
        while v:
            p ^= 1
            v &= v - 1
        s = (s >> 1) | (p << top)
    return s


def _box_muller(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Standard normals from pairs of uniforms in [0, 1), interleaved (z0, z1, z0, ...)."""
    r = np.sqrt(-2.0 * np.log1p(-u1))  # 1 - u1 in (0, 1]: log defined
    phi = 2.0 * np.pi * u2
    z = np.empty(2 * u1.size)
    z[0::2] = r * np.cos(phi)
    z[1::2] = r * np.sin(phi)
    return z


def check_count(n: Any, name: str = "n") -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise TendonarmError(f"{name} must be a non-negative integer, got {n!r}")
    if n < 0:
        raise TendonarmError(f"{name} must be a non-negative integer, got {n}")
    return int(n)


class _UniformSource:
    """Shared ``uniform``/``normal`` on top of ``integers`` with ``n_levels`` levels."""

    n_levels: int

    def integers(self, n: int) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError

    def uniform(self, n: int) -> np.ndarray:
        """``n`` uniforms ``F / n_levels`` in [0, 1), shape (n,), float64."""
        return self.integers(n) / float(self.n_levels)

    def normal(self, n: int) -> np.ndarray:
        """``n`` standard normals by Box-Muller from this generator's uniforms, shape (n,).

        Consumes ``2 ceil(n/2)`` uniforms (an odd ``n`` discards the last normal).
        """
        n = check_count(n)
        h = (n + 1) // 2
        u = self.uniform(2 * h)
        return _box_muller(u[0::2], u[1::2])[:n]

    @property
    def uniform_mean(self) -> float:
        """Exact mean of ``uniform()`` over its grid ``{0, 1, .., L-1}/L``: (L - 1)/(2L)."""
        L = self.n_levels
        return (L - 1) / (2.0 * L)

    @property
    def uniform_var(self) -> float:
        """Exact variance of ``uniform()`` over its grid: (L^2 - 1)/(12 L^2)."""
        L = float(self.n_levels)
        return (L * L - 1.0) / (12.0 * L * L)


class LaggedFibonacciGenerator(_UniformSource):
    """Additive lagged-Fibonacci generator ``F_n = (F_{n-j} + F_{n-k}) mod m`` (seed 6.2.3).

    The default lags ``(j, k) = (24, 55)`` and modulus ``m = 2**32`` are the classic
    choice (Mitchell and Moore, Knuth TAOCP vol. 2, 3.2.2): ``x^55 + x^24 + 1`` is
    primitive modulo 2, so with a power-of-two modulus ``m = 2^e`` and at least
    one odd word in the state the period is ``2^(e-1) (2^k - 1)``, about 2^86.

    Seeding fills the k-word state with independent uniform words from
    ``numpy.random.default_rng(rng)`` (and makes the first word odd if none is).

    Parameters
    ----------
    rng : int, numpy.random.Generator or None
        Seed source for the state; ignored when ``state`` is given.
    lags : (int, int)
        ``(j, k)`` with ``0 < j < k``.
    modulus : int
        ``m``, 2 <= m <= 2^62.
    state : array_like of int, shape (k,), optional
        Explicit initial words ``F_{-k}, .., F_{-1}`` (oldest first), each in [0, m).

    Attributes
    ----------
    lags : (int, int)
    modulus : int
    n_levels : int
        Number of values of ``integers`` (= m); ``uniform`` is ``F/m``.
    """

    def __init__(
        self,
        rng: Any = None,
        *,
        lags: tuple[int, int] = (24, 55),
        modulus: int = 2**32,
        state: Any = None,
    ) -> None:
        j, k = (int(v) for v in lags)
        if not 0 < j < k:
            raise TendonarmError(f"lags (j, k) need 0 < j < k, got {lags}")
        modulus = int(modulus)
        if not 2 <= modulus <= 2**62:
            raise TendonarmError(f"modulus must lie in 2..2**62, got {modulus}")
        if state is None:
            gen = np.random.default_rng(rng)
            buf = gen.integers(0, modulus, size=k, dtype=np.int64)
            if modulus % 2 == 0 and not np.any(buf % 2):
                buf[0] |= 1  # all-even state would stay even: the period collapses
        else:
            buf = np.array(state, dtype=np.int64).ravel()
            if buf.size != k:
                raise TendonarmError(f"state must hold k = {k} words, got {buf.size}")
            if np.any(buf < 0) or np.any(buf >= modulus):
                raise TendonarmError(f"state words must lie in [0, {modulus})")
            if modulus % 2 == 0 and not np.any(buf % 2):
                raise TendonarmError(
                    "state needs at least one odd word for an even modulus, else the "
                    "low bits stay zero and the period collapses"
                )
        self.lags = (j, k)
        self.modulus = modulus
        self.n_levels = modulus
        self._buf = buf
        self._pos = 0

    @property
    def state(self) -> np.ndarray:
        """Copy of the last k words, oldest first, shape (k,), int64."""
        return np.roll(self._buf, -self._pos).copy()

    def integers(self, n: int) -> np.ndarray:
        """The next ``n`` words ``F_n`` in [0, m), shape (n,), int64.

        Parameters
        ----------
        n : int
            How many, >= 0.

        Returns
        -------
        ndarray of int64, shape (n,)
        """
        out = np.empty(check_count(n), dtype=np.int64)
        j, k = self.lags
        self._pos = int(_lfg_fill(self._buf, self._pos, j, k, self.modulus, out))
        return out

    def __repr__(self) -> str:
        return f"LaggedFibonacciGenerator(lags={self.lags}, modulus={self.modulus})"


class CRandLCG(_UniformSource):
    """C-library ``rand()``: the linear congruential generator of the ANSI C standard.

    ``next = next * 1103515245 + 12345 (mod 2^31)``, ``rand() = (next / 65536) % 32768``,
    ``RAND_MAX = 32767``, ``srand(seed)`` sets ``next = seed`` (the example of the C
    standard, 7.20.2; also K&R 2nd ed.).  The C code keeps ``next`` in an unsigned
    long (mod 2^32 or 2^64), but output bits 16-30 depend only on ``next mod 2^31``.
    With this faithful output, ``srand(1)`` gives 16838, 5758, 10113, 17515, ...

    The output keeps only the *high* bits of the state, and that matters: with a
    power-of-two modulus, bit b of the state has period 2^(b+1) (bit 0 alternates
    0, 1, 0, 1, ...).  ``lowbits=b`` reproduces the naive use that exposes them:
    the output is ``next & (2^b - 1)``, which is exactly what ``rand() % 2**b``
    returns from a C library whose ``rand()`` hands out the whole state (glibc's
    TYPE_0 generator, selected by ``initstate`` with an 8-byte state; many
    embedded libcs), and with ``lowbits=31`` it *is* glibc's TYPE_0 ``random()``.
    Its period is 2^b: ``lowbits=1`` alternates, small b gives a short saw-tooth
    cycle that Bartlett's test rejects at once.  (glibc's default ``rand()``,
    TYPE_3, is not an LCG at all but an additive lagged-Fibonacci generator with
    lags (3, 31).)

    Parameters
    ----------
    seed : int or numpy.random.Generator
        ``srand`` argument, taken mod 2^32 like a C ``unsigned int``; a Generator
        draws one.
    lowbits : bool or int
        False: faithful ``rand()``.  An int b in 1..31: the low b bits of the state.
        True means b = 4 (``rand() % 16``, period 16).

    Attributes
    ----------
    rand_max : int
        Largest output: 32767, or 2^b - 1.
    n_levels : int
        ``rand_max + 1``; ``uniform`` is ``rand() / (RAND_MAX + 1.0)``, the C idiom.
    """

    MULTIPLIER = 1103515245
    INCREMENT = 12345
    MODULUS = 2**31
    #: Bits kept by ``lowbits=True``.
    DEFAULT_LOWBITS = 4

    def __init__(self, seed: Any = 1, *, lowbits: bool | int = False) -> None:
        if isinstance(lowbits, bool):
            bits = self.DEFAULT_LOWBITS if lowbits else 0
        elif isinstance(lowbits, int | np.integer) and 1 <= int(lowbits) <= 31:
            bits = int(lowbits)
        else:
            raise TendonarmError(
                f"lowbits must be False, True or an int in 1..31, got {lowbits!r}"
            )
        self.lowbits = bits
        if bits:
            self._shift, self.rand_max = 0, (1 << bits) - 1
        else:
            self._shift, self.rand_max = 16, 32767
        self.n_levels = self.rand_max + 1
        self.srand(seed)

    def srand(self, seed: Any) -> None:
        """Reset the state, as C ``srand(seed)``.

        Parameters
        ----------
        seed : int or numpy.random.Generator
            Taken modulo 2**32; a Generator draws one.
        """
        if isinstance(seed, np.random.Generator):
            seed = int(seed.integers(0, 2**32))
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise TendonarmError(f"seed must be an integer or a numpy Generator, got {seed!r}")
        self.seed = int(seed) % 2**32
        self._state = self.seed % self.MODULUS

    @property
    def state(self) -> int:
        """The LCG state ``next mod 2^31``."""
        return self._state

    def integers(self, n: int) -> np.ndarray:
        """The next ``n`` values of ``rand()`` in [0, rand_max], shape (n,), int64.

        Parameters
        ----------
        n : int
            How many, >= 0.

        Returns
        -------
        ndarray of int64, shape (n,)
        """
        out = np.empty(check_count(n), dtype=np.int64)
        self._state = int(
            _lcg_fill(
                self._state,
                self.MULTIPLIER,
                self.INCREMENT,
                self.MODULUS - 1,
                self._shift,
                self.rand_max,
                out,
            )
        )
        return out

    def rand(self) -> int:
        """One call of C ``rand()``.

        Returns
        -------
        int
            In [0, rand_max].
        """
        return int(self.integers(1)[0])

    def __repr__(self) -> str:
        extra = f", lowbits={self.lowbits}" if self.lowbits else ""
        return f"CRandLCG(seed={self.seed}{extra})"
