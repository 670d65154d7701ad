"""benchmarks/profile_layout.py re-places the kernels' arrays where it says, values unchanged."""

from __future__ import annotations

import numpy as np

import tendonarm
from benchmarks.profile_layout import LINE, PAGE, place
from tendonarm.sim.simulator import prepare_run


def test_every_array_lands_at_its_offset_with_its_values():
    run = prepare_run(tendonarm.make("arm1x2").replace(duration=0.01))
    bundles = {"P": run.P, "C": run.C, "B": run.B, "Z": run.Z}
    placed, keep = place(bundles, lambda i: LINE * i)
    assert keep
    i = 0
    for name, bundle in bundles.items():
        for before, after in zip(bundle, placed[name], strict=True):
            if isinstance(before, np.ndarray) and before.nbytes > 0:
                assert after is not before and after.dtype == before.dtype
                np.testing.assert_array_equal(after, before)
                assert after.ctypes.data % PAGE == (LINE * i) % (PAGE - LINE)
                i += 1
            else:
                assert after is before or after == before
    assert i > 10
