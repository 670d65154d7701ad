"""No function in src/tendonarm longer than 120 lines, but the compiled step kernels."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src" / "tendonarm"
LIMIT = 120
# the compiled step: one control period of the controller, and the simulator's loop around it
# (plain numeric code numba compiles; split, it would pass arrays across calls it must inline)
COMPILED_STEP = {("control/stack.py", "controller_step"), ("sim/kernel.py", "run_loop_core")}
# longer functions in files other issues own and are reworking (issue #12: ident, #13: io);
# each entry must still be too long, so that the list shrinks as they are split
OWNED_ELSEWHERE = {
    ("ident/offline.py", "fit_output_error"): "issue #12",
    ("ident/offline.py", "fit_recursive"): "issue #12",
    # issue #12's contact pipeline (on main since its first round, met here by the merge)
    ("ident/contact_ident.py", "identify_contact"): "issue #12",
    ("ident/contact.py", "segment_contacts"): "issue #12",
    ("cli/identify.py", "identify"): "issue #12",
    ("io/logs.py", "read_log"): "issue #13",
}


def _lengths():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                # from ``def`` to the last line (decorators, e.g. click options, not counted)
                yield (rel, node.name), node.end_lineno - node.lineno + 1


def test_no_function_is_longer_than_120_lines():
    lengths = dict(_lengths())
    too_long = {
        key: n
        for key, n in lengths.items()
        if n > LIMIT and key not in COMPILED_STEP and key not in OWNED_ELSEWHERE
    }
    assert not too_long, f"functions over {LIMIT} lines: {too_long}"
    assert COMPILED_STEP <= set(lengths)
    fixed = {key for key in OWNED_ELSEWHERE if lengths.get(key, 0) <= LIMIT}
    assert not fixed, f"no longer too long, drop them from OWNED_ELSEWHERE: {fixed}"
