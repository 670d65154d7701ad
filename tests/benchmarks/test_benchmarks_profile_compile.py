"""benchmarks/profile_compile.py: numba's compile events, nested ones apart."""

from __future__ import annotations

import numba
from numba.core import event

from benchmarks.profile_compile import CompileRecorder, _table


def test_a_nested_compile_is_its_own_row_and_not_its_callers_self_time():
    @numba.njit
    def inner(x):
        return x * 2.0

    @numba.njit
    def outer(x):
        return inner(x) + 1.0

    recorder = CompileRecorder()
    recorder.phase = "P"
    with event.install_listener("numba:compile", recorder):
        assert outer(1.5) == 4.0
    by_name = {c.name.rsplit(".", 1)[-1]: c for c in recorder.done}
    assert {"inner", "outer"} <= set(by_name)
    o, i = by_name["outer"], by_name["inner"]
    assert "float64" in o.signature and o.phase == "P"
    assert o.total_s >= i.total_s > 0.0
    assert abs(o.self_s - (o.total_s - o.children_s)) < 1e-12
    assert o.children_s >= i.total_s  # inner started inside outer's compilation
    assert "compilations of" in _table(recorder.done)
