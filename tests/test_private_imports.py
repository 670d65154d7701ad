"""No module of tendonarm uses another module's private ``_name``.

Two ways to reach one, both found with :mod:`ast` in every file of ``src/tendonarm``:

- ``from tendonarm.x import _y`` (or a relative ``from .x import _y``), where ``_y`` is
  a name defined in ``tendonarm.x``, not a private submodule of a package
  (``from tendonarm import _jit`` imports a module, which is allowed, as is
  ``from tendonarm._jit import jit``: a public name of a private module);
- ``m._y`` where ``m`` is a tendonarm module bound by ``import tendonarm.x as m`` or
  ``from tendonarm import x``.

A name shared by several modules belongs in a module where it is public. The test is
parametrised by subpackage, so that a failure names the package that still does it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "tendonarm"


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(dotted: str, root: Path) -> bool:
    rel = Path(*dotted.split(".")[1:])
    return (root / rel).with_suffix(".py").is_file() or (root / rel / "__init__.py").is_file()


def _absolute(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = here.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def offenders(path: Path, root: Path = SRC) -> list[str]:
    """Every use of another module's private name in one file under ``root``, as ``line: text``."""
    here = _module_name(path, root)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found, aliases = [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            source = _absolute(node, here, path.name == "__init__.py")
            if not source.startswith("tendonarm"):
                continue
            for a in node.names:
                if _is_module(f"{source}.{a.name}", root):
                    aliases[a.asname or a.name] = f"{source}.{a.name}"
                elif _private(a.name) and source != here:
                    found.append(f"{node.lineno}: from {source} import {a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("tendonarm") and a.asname:
                    aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and aliases[node.value.id] != here
            and _private(node.attr)
        ):
            found.append(f"{node.lineno}: {aliases[node.value.id]}.{node.attr}")
    return found


def _packages() -> list[str]:
    subs = sorted(p.name for p in SRC.iterdir() if (p / "__init__.py").is_file())
    return ["(top level)", *subs]


def _files(package: str) -> list[Path]:
    if package == "(top level)":
        return sorted(SRC.glob("*.py"))
    return sorted((SRC / package).rglob("*.py"))


@pytest.mark.parametrize("package", _packages())
def test_no_module_uses_another_modules_private_name(package):
    bad = {
        path.relative_to(SRC).as_posix(): found
        for path in _files(package)
        if (found := offenders(path))
    }
    assert not bad, f"private names used across modules in {package}: {bad}"


def test_the_checker_finds_both_forms(tmp_path):
    pkg = tmp_path / "tendonarm"
    (pkg / "a").mkdir(parents=True)
    for f in ("__init__.py", "a/__init__.py", "a/b.py", "_jit.py"):
        (pkg / f).write_text("")
    c = pkg / "a" / "c.py"
    c.write_text(
        "from tendonarm.a.b import _hidden, shown\n"
        "from .b import _also\n"
        "from tendonarm import _jit\n"
        "from tendonarm._jit import jit\n"
        "import tendonarm.a.b as bb\n"
        "from tendonarm.a import b\n"
        "x = bb._secret + b._other + b.public\n"
        "def _mine(): return _mine\n"
    )
    assert offenders(c, pkg) == [
        "1: from tendonarm.a.b import _hidden",
        "2: from tendonarm.a.b import _also",
        "7: tendonarm.a.b._secret",
        "7: tendonarm.a.b._other",
    ]
