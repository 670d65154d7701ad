"""No function in src/tendonarm has more than 120 statements, the compiled kernels included.

Statements are counted with :mod:`ast`: every statement in the function's body and in the
bodies of its compound statements (``if``, ``for``, ``with``, ``try`` ...), each ``elif``
as the ``if`` it is; the docstring, comments and blank lines are not statements, and a
nested function or class counts as one statement of its own (its body is counted as its
own function). Nothing is exempt: a longer kernel is split into inline helpers
(``tendonarm._jit.jit_hot_inline``), as ``control.stack.controller_step`` is by layer.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src" / "tendonarm"
LIMIT = 120


def statements(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """The statements of ``fn``: its body's, nested, without the docstring."""
    body = list(fn.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        if isinstance(body[0].value.value, str):
            body = body[1:]
    n = 0
    stack = body
    while stack:
        node = stack.pop()
        n += 1
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            continue
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.stmt):
                stack.append(child)
            elif isinstance(child, ast.excepthandler | ast.match_case):
                stack.extend(child.body)
    return n


def _counts():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield (rel, node.name, node.lineno), statements(node)


def test_no_function_has_more_than_120_statements():
    too_long = {key: n for key, n in _counts() if n > LIMIT}
    assert not too_long, f"functions over {LIMIT} statements: {too_long}"


def test_statements_are_counted_without_docstrings_or_comments():
    src = '''
def f(x):
    """A docstring
    of three lines.
    """
    # a comment
    if x:
        y = 1
    elif x > 2:
        y = 2
    else:
        for i in range(3):
            y = i
    try:
        pass
    except ValueError:
        y = 0

    def g():
        return 1
    return y
'''
    fn = ast.parse(src).body[0]
    # if, y=1, (elif) if, y=2, for, y=i, try, pass, y=0, def g, return
    assert statements(fn) == 11
