"""Seeded excitation signals for identification (seed 6.2.3).

- :class:`LaggedFibonacciGenerator`: the additive lagged-Fibonacci generator
  ``F_n = (F_{n-j} + F_{n-k}) mod m`` that the thesis used for its white noise.
- :class:`CRandLCG`: a faithful C-library ``rand()`` (the ANSI C example LCG), plus
  the "low-order bits" misuse that makes an LCG excitation non-white.
- :func:`white_noise`, :func:`prbs` (maximal-length LFSR), :func:`multisine`.

Randomness enters only through ``rng=`` (int seed or ``numpy.random.Generator``,
passed to ``numpy.random.default_rng``) or, for the integer generators that mimic
C, through ``seed=``.  The hot loops are ``@jit`` kernels written as plain numeric
Python, so they also run uncompiled under ``NUMBA_DISABLE_JIT=1``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.signals.generators import (
    CRandLCG,
    LaggedFibonacciGenerator,
    check_count,
    lfsr_fill,
)

__all__ = ["PRBS_TAPS", "multisine", "prbs", "white_noise"]


_GENERATORS = ("lfg", "lcg", "lcg_lowbits", "numpy")


def white_noise(
    n: int,
    kind: str = "uniform",
    generator: Any = "lfg",
    *,
    std: float = 1.0,
    rng: Any = None,
) -> np.ndarray:
    """Zero-mean white noise of standard deviation ``std`` from a chosen generator.

    Parameters
    ----------
    n : int
        Number of samples.
    kind : {"uniform", "gaussian"}
        "uniform": the generator's uniforms, centred and scaled by the exact mean
        and variance of their grid (so mean 0, variance ``std^2`` exactly in
        distribution).  "gaussian": Box-Muller normals from the same uniforms
        (numpy: ``standard_normal``).
    generator : {"lfg", "lcg", "lcg_lowbits", "numpy"} or generator object
        "lfg": :class:`LaggedFibonacciGenerator` (24, 55, 2^32) seeded from ``rng``;
        "lcg": faithful C ``rand()`` (:class:`CRandLCG`); "lcg_lowbits": its
        low-order-bits misuse ``CRandLCG(lowbits=True)``; "numpy": numpy's PCG64.
        An object with ``uniform(n)``, ``normal(n)`` (and ``n_levels``) is used
        as is and advanced, e.g. a ``LaggedFibonacciGenerator`` you keep.
    std : float
        Standard deviation [unit of the signal], > 0.
    rng : int, numpy.random.Generator or None
        Seed.  For the C generators an int is the ``srand`` argument itself (so
        ``rng=1`` reproduces ``srand(1)``); a Generator draws one.

    Returns
    -------
    ndarray, shape (n,)
    """
    n = check_count(n)
    if not (np.isfinite(std) and std > 0):
        raise TendonarmError(f"std must be positive and finite, got {std}")
    if kind not in ("uniform", "gaussian"):
        raise TendonarmError(f"kind must be 'uniform' or 'gaussian', got {kind!r}")
    if isinstance(generator, str):
        if generator not in _GENERATORS:
            raise TendonarmError(f"generator must be one of {_GENERATORS}, got {generator!r}")
        if generator == "numpy":
            gen = np.random.default_rng(rng)
            if kind == "gaussian":
                return std * gen.standard_normal(n)
            return std * np.sqrt(12.0) * (gen.random(n) - 0.5)
        if generator == "lfg":
            src: Any = LaggedFibonacciGenerator(rng)
        else:
            seed = np.random.default_rng().integers(0, 2**32) if rng is None else rng
            src = CRandLCG(seed, lowbits=generator == "lcg_lowbits")
    else:
        src = generator
        if not (hasattr(src, "uniform") and hasattr(src, "normal")):
            raise TendonarmError("generator object needs uniform(n) and normal(n) methods")
    if kind == "gaussian":
        return std * np.asarray(src.normal(n), dtype=float)
    u = np.asarray(src.uniform(n), dtype=float)
    if hasattr(src, "uniform_mean"):
        mean, var = src.uniform_mean, src.uniform_var
    else:
        mean, var = 0.5, 1.0 / 12.0
    return std * (u - mean) / np.sqrt(var)


#: Feedback taps of maximal-length Fibonacci LFSRs, order -> exponents of the
#: primitive polynomial x^order + sum x^t + 1 (Xilinx XAPP 052 / Wikipedia's table).
PRBS_TAPS: dict[int, tuple[int, ...]] = {
    2: (2, 1),
    3: (3, 2),
    4: (4, 3),
    5: (5, 3),
    6: (6, 5),
    7: (7, 6),
    8: (8, 6, 5, 4),
    9: (9, 5),
    10: (10, 7),
    11: (11, 9),
    12: (12, 11, 10, 4),
    13: (13, 12, 11, 8),
    14: (14, 13, 12, 2),
    15: (15, 14),
    16: (16, 15, 13, 4),
    17: (17, 14),
    18: (18, 11),
    19: (19, 18, 17, 14),
    20: (20, 17),
    21: (21, 19),
    22: (22, 21),
    23: (23, 18),
    24: (24, 23, 22, 17),
    25: (25, 22),
    26: (26, 6, 2, 1),
    27: (27, 5, 2, 1),
    28: (28, 25),
    29: (29, 27),
    30: (30, 6, 4, 1),
    31: (31, 28),
    32: (32, 22, 2, 1),
}


def prbs(
    n: int,
    order: int = 10,
    *,
    amplitude: float = 1.0,
    hold: int = 1,
    rng: Any = None,
    state: int | None = None,
) -> np.ndarray:
    """Pseudo-random binary sequence from a maximal-length LFSR (an m-sequence).

    One period is ``P = 2^order - 1`` bits, with ``2^(order-1)`` ones and one zero
    less; bit 1 maps to ``+amplitude``, bit 0 to ``-amplitude``, so the periodic
    mean is ``amplitude / P`` and the circular autocorrelation is ``P`` at lag 0
    and ``-1`` elsewhere (times ``amplitude^2``).  Each bit is held ``hold``
    samples, which moves the spectrum's first null to ``1/hold`` cycles/sample.

    Parameters
    ----------
    n : int
        Number of samples returned.
    order : int
        Register length, 2..32 (taps in :data:`PRBS_TAPS`).
    amplitude : float
        Output level [unit of the signal].
    hold : int
        Samples per bit, >= 1.
    rng : int, numpy.random.Generator or None
        Draws the non-zero initial register (ignored when ``state`` is given).
    state : int, optional
        Explicit initial register in 1..2^order - 1.

    Returns
    -------
    ndarray, shape (n,)
    """
    n = check_count(n)
    hold = check_count(hold, "hold")
    if hold < 1:
        raise TendonarmError("hold must be at least 1 sample per bit")
    if order not in PRBS_TAPS:
        raise TendonarmError(f"order must lie in 2..32, got {order!r}")
    if state is None:
        state = int(np.random.default_rng(rng).integers(1, 2**order))
    elif not 1 <= int(state) < 2**order:
        raise TendonarmError(f"state must lie in 1..{2**order - 1}, got {state}")
    tap_mask = 0
    for t in PRBS_TAPS[order]:
        tap_mask |= 1 << (order - t)
    bits = np.empty(-(-n // hold), dtype=np.int64)
    lfsr_fill(int(state), int(order), tap_mask, bits)
    return (amplitude * (2.0 * np.repeat(bits, hold)[:n] - 1.0)).astype(float)


def multisine(
    n: int,
    T: float,
    frequencies: Any,
    *,
    amplitudes: Any = 1.0,
    phases: Any = "random",
    rms: float | None = None,
    rng: Any = None,
) -> np.ndarray:
    """Sum of cosines ``u(t) = sum_i A_i cos(2 pi f_i t T + phi_i)``, t = 0..n-1.

    Parameters
    ----------
    n : int
        Number of samples.
    T : float
        Sample time [s].
    frequencies : array_like, shape (K,)
        Frequencies f_i [Hz], 0 < f_i < 1/(2T).  Choose ``f_i = k_i / (n T)`` for a
        leakage-free spectrum over the n samples.
    amplitudes : float or array_like, shape (K,)
        A_i [unit of the signal].
    phases : {"random", "schroeder", "zero"} or array_like, shape (K,)
        "random": uniform in [0, 2 pi) from ``rng``; "schroeder": Schroeder's
        low-crest-factor phases ``phi_i = -pi i (i - 1)/K``, i = 1..K (for flat
        amplitudes on a harmonic grid); "zero": all 0 (worst crest factor,
        sqrt(2K)); or given phases [rad].
    rms : float, optional
        Rescale the result to this RMS [unit of the signal].
    rng : int, numpy.random.Generator or None
        Seed of the random phases.

    Returns
    -------
    ndarray, shape (n,)
    """
    n = check_count(n)
    if not (np.isfinite(T) and T > 0):
        raise TendonarmError(f"sample time T must be positive, got {T}")
    f = np.atleast_1d(np.asarray(frequencies, dtype=float))
    if f.ndim != 1 or f.size == 0:
        raise TendonarmError("frequencies must be a non-empty 1-D list [Hz]")
    if np.any(~np.isfinite(f)) or np.any(f <= 0) or np.any(f >= 0.5 / T):
        raise TendonarmError(f"frequencies must lie in (0, {0.5 / T:g}) Hz (Nyquist 1/(2T))")
    K = f.size
    A = np.broadcast_to(np.asarray(amplitudes, dtype=float), (K,))
    if isinstance(phases, str):
        if phases == "random":
            phi = np.random.default_rng(rng).uniform(0.0, 2.0 * np.pi, K)
        elif phases == "schroeder":
            i = np.arange(1, K + 1)
            phi = -np.pi * i * (i - 1) / K
        elif phases == "zero":
            phi = np.zeros(K)
        else:
            raise TendonarmError(
                f"phases must be 'random', 'schroeder', 'zero' or values: {phases!r}"
            )
    else:
        phi = np.broadcast_to(np.asarray(phases, dtype=float), (K,))
    t = np.arange(n) * T
    u = np.zeros(n)
    for fi, Ai, phii in zip(f, A, phi, strict=True):  # one row at a time: no (n, K) matrix
        u += Ai * np.cos(2.0 * np.pi * fi * t + phii)
    if rms is not None:
        r = np.sqrt(np.mean(u**2)) if n else 0.0
        if not r > 0:
            raise TendonarmError("cannot rescale a zero signal to the requested rms")
        u = u * (rms / r)
    return u
