"""Docstring rules on the curated public API, as python-control's docstrings_test.py has them.

The public API is what ``tendonarm.__all__`` and the ``__all__`` of its subpackages
name, with the public methods and properties of the classes among them. Every
such object has a docstring (a class its own, not the one ``dataclasses``
writes; a method that overrides a documented one may inherit it). A
function or method that takes arguments has a numpydoc ``Parameters`` section
naming each of them; one that returns something (its return annotation is not
``None``) has a ``Returns`` or ``Yields`` section. A class documents the
arguments of its constructor the same way, in ``Parameters`` or, for a
dataclass, ``Attributes``. docs/develop.md states the rules.

Run ``python tests/test_docstrings.py`` to list every violation at once.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from collections.abc import Iterator

import pytest

PACKAGES = (
    "tendonarm",
    "tendonarm.analysis",
    "tendonarm.bench",
    "tendonarm.experiments",
    "tendonarm.ident",
    "tendonarm.report",
    "tendonarm.rig",
    "tendonarm.sim",
)

# Violations waiting for the rewrite of their module on another branch (issue #14, items
# 1-3, branch issue14-spec): documenting them here would collide with that rewrite. Each
# is an expected failure until then; remove the entry once its docstring complies.
PENDING: dict[str, str] = {}  # public names allowed to lag, with the reason (none now)

# numpydoc section headers: a title line underlined with dashes
_SECTION = re.compile(r"^(?P<title>[A-Z][A-Za-z ]+)\n-{3,}\s*$", re.MULTILINE)
# one documented name per line, "name : type" or "name" alone (also "a, b : float")
_ENTRY = re.compile(r"^(?P<names>\*{0,2}[A-Za-z_][\w, *]*?)\s*(:.*)?$")


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of ``doc``: title -> the names its entries document."""
    out: dict[str, list[str]] = {}
    matches = list(_SECTION.finditer(doc))
    for i, m in enumerate(matches):
        end = matches[i + 1].start() if i + 1 < len(matches) else len(doc)
        names: list[str] = []
        for line in doc[m.end() : end].splitlines():
            if not line.strip() or line.startswith((" ", "\t")):
                continue  # a description line, indented under its entry
            e = _ENTRY.match(line.strip())
            if e:
                names += [n.strip().lstrip("*") for n in e["names"].split(",") if n.strip()]
        out[m["title"]] = names
    return out


def _own_doc(obj) -> str | None:
    if not inspect.isclass(obj):
        # a method that overrides a documented one inherits its docstring, as Sphinx shows it
        return inspect.getdoc(obj.fget if isinstance(obj, property) else obj)
    doc = obj.__doc__
    if doc is None:
        return None
    if dataclasses.is_dataclass(obj) and doc.startswith(obj.__name__ + "("):
        return None  # the signature dataclasses writes when there is no docstring
    return inspect.cleandoc(doc)


def _arguments(func) -> list[str]:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [
        n
        for n, p in sig.parameters.items()
        if n not in ("self", "cls")
        and not n.startswith("_")
        and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


def _returns_something(func) -> bool:
    ann = inspect.signature(func).return_annotation
    return ann not in (None, "None", inspect.Signature.empty)


def public_objects() -> Iterator[tuple[str, object]]:
    """(qualified name, object) for every public function, class, method and property."""
    seen: set[int] = set()
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or id(obj) in seen:
                continue
            seen.add(id(obj))
            yield f"{pkg_name}.{name}", obj
            if inspect.isclass(obj) and not issubclass(obj, BaseException):
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    if isinstance(member, property):
                        yield f"{pkg_name}.{name}.{attr}", member
                    elif isinstance(member, staticmethod | classmethod):
                        yield f"{pkg_name}.{name}.{attr}", member.__func__
                    elif inspect.isfunction(member):
                        yield f"{pkg_name}.{name}.{attr}", member


def violations(qualname: str, obj) -> list[str]:
    """What the docstring of ``obj`` lacks, one sentence each (empty when it complies)."""
    doc = _own_doc(obj)
    if not doc:
        return [f"{qualname}: no docstring"]
    if isinstance(obj, property):
        return []  # a property documents what it is; it has no arguments
    found = sections(doc)
    problems = []
    if inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return []
        if dataclasses.is_dataclass(obj):
            args = [f.name for f in dataclasses.fields(obj) if f.init and f.name[0] != "_"]
            documented = found.get("Parameters", []) + found.get("Attributes", [])
        else:
            init = obj.__dict__.get("__init__")
            args = _arguments(init) if init is not None else []
            documented = found.get("Parameters", [])
        missing = [a for a in args if a not in documented]
        if missing:
            problems.append(f"{qualname}: Parameters/Attributes do not document {missing}")
        return problems
    args = _arguments(obj)
    missing = [a for a in args if a not in found.get("Parameters", [])]
    if missing:
        problems.append(f"{qualname}: Parameters does not document {missing}")
    if _returns_something(obj) and not ({"Returns", "Yields"} & set(found)):
        problems.append(f"{qualname}: no Returns section")
    return problems


def test_the_public_api_is_found():
    names = dict(public_objects())
    # a sample from each kind: top-level function, class, method, subpackage function
    for name in (
        "tendonarm.simulate",
        "tendonarm.SystemParams",
        "tendonarm.RecursiveLeastSquares.update",
        "tendonarm.ident.white_noise",
    ):
        assert name in names, name
    assert len(names) > 100


_PUBLIC = list(public_objects())


@pytest.mark.parametrize("qualname, obj", _PUBLIC, ids=[q for q, _ in _PUBLIC])
def test_public_docstring(qualname, obj):
    problems = violations(qualname, obj)
    if problems and qualname in PENDING:
        pytest.xfail(f"{PENDING[qualname]}: " + "; ".join(problems))
    assert not problems, "\n".join(problems)


def test_the_checker_finds_what_is_missing():
    def documented(a: int, b: float = 1.0) -> float:
        """Add.

        Parameters
        ----------
        a : int
            First.
        b : float, optional
            Second.

        Returns
        -------
        float
        """
        return a + b

    def undocumented_b(a: int, b: float) -> float:
        """Add.

        Parameters
        ----------
        a : int

        Returns
        -------
        float
        """
        return a + b

    def no_returns(a: int) -> int:
        """Identity.

        Parameters
        ----------
        a : int
        """
        return a

    assert violations("x.documented", documented) == []
    assert violations("x.undocumented_b", undocumented_b) == [
        "x.undocumented_b: Parameters does not document ['b']"
    ]
    assert violations("x.no_returns", no_returns) == ["x.no_returns: no Returns section"]
    assert violations("x.none", lambda: None) == ["x.none: no docstring"]
    assert sections("Parameters\n----------\nx, y : float\n    The point.\n") == {
        "Parameters": ["x", "y"]
    }


if __name__ == "__main__":
    bad = [p for q, o in public_objects() for p in violations(q, o) if q not in PENDING]
    print("\n".join(bad))
    print(f"{len(bad)} violations in {len(list(public_objects()))} public objects")
