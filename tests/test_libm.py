"""tendonarm._libm: the kernels' exp and log, glibc's own kernels called without the wrapper."""

from __future__ import annotations

import math
import platform

import numpy as np
import pytest

from tendonarm._jit import jit
from tendonarm._libm import libm_exp, libm_log, uses_glibc_kernel


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's compat symbols only")
def test_on_glibc_both_compile_to_its_kernel():
    assert uses_glibc_kernel("exp") and uses_glibc_kernel("log")


def test_libm_exp_and_log_compiled_equal_math_to_the_bit():
    """The kernels' exp and log (glibc's own kernels where found, without the errno
    wrapper) give math.exp's and math.log's bits, underflow, infinities and nan included."""

    @jit
    def both(x, e, g):
        for i in range(x.shape[0]):
            e[i] = libm_exp(x[i])
            g[i] = libm_log(x[i]) if x[i] > 0.0 else 0.0

    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-40.0, 40.0, 20000), rng.uniform(0.0, 2.0, 5000),
                        [0.0, -0.0, 709.7, -746.0, 1e-310, np.inf, -np.inf, np.nan]])  # fmt: skip
    e, g = np.empty_like(x), np.empty_like(x)
    both(x, e, g)
    want_e = np.array([math.exp(v) for v in x])
    want_g = np.array([math.log(v) if v > 0.0 else 0.0 for v in x])
    assert e.tobytes() == want_e.tobytes()
    assert g.tobytes() == want_g.tobytes()
    assert libm_exp(1.5) == math.exp(1.5) and libm_log(1.5) == math.log(1.5)
