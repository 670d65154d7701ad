"""The repository stands alone: its references point at things that exist inside it.

- every ``design.md section N`` cited in the code and tests is a section of docs/design.md;
- nothing cites the project's shared folder but the real-log tests (../shared/real);
- every Sphinx cross-reference to ``tendonarm.*`` in a docstring resolves;
- every relative link in README.md and docs/*.md names a file of the repository;
- every repository path named in the code, the tests and the docs exists;
- every Python example of README.md runs (unless a comment above it says why not).
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = sorted(
    p
    for folder in ("src", "tests", "scripts", "benchmarks")
    for p in (ROOT / folder).rglob("*.py")
    if ".venv" not in p.parts
)


def _design_sections() -> set[str]:
    text = (ROOT / "docs" / "design.md").read_text()
    top = set(re.findall(r"^## (\d+)\. ", text, re.MULTILINE))
    sub = set(re.findall(r"^(\d+\.\d+)\. \*\*", text, re.MULTILINE))
    return top | sub


def test_design_md_citations_name_existing_sections():
    sections = _design_sections()
    assert {"1", "2", "5", "5.2", "9"} <= sections  # the parser sees the page
    cited = []
    for path in SOURCES:
        text = path.read_text()
        # "design.md section 5", "docs/design.md, section 5.2", wrapped over a line break
        for m in re.finditer(r"design\.md,?\s+section\s+(\d+(?:\.\d+)?)", text):
            cited.append((path.relative_to(ROOT).as_posix(), m[1]))
    assert cited, "no citation found: the pattern is wrong"
    missing = [(p, n) for p, n in cited if n not in sections]
    assert not missing, f"cited sections that docs/design.md does not have: {missing}"


def test_only_the_real_log_tests_reach_outside_the_repository():
    outside = re.compile(r"shared/(?!real\b)|\.\./shared(?!/real|\"\s*/\s*\"real)")
    offenders = []
    for path in SOURCES:
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if outside.search(line) and path.name != "test_docs.py":
                offenders.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


_XREF = re.compile(r":(?:mod|func|class|meth|attr|data):`~?(tendonarm(?:\.\w+)+)`")


def _resolve(dotted: str) -> bool:
    # the documentation site resolves its cross-references the same way (docs/_ext)
    ext = _site_extension()
    return ext.lookup(dotted) is not ext.MISSING


@functools.cache
def _site_extension():
    spec = importlib.util.spec_from_file_location(
        "tendonarm_docs", ROOT / "docs" / "_ext" / "tendonarm_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_docstring_cross_references_resolve():
    refs = {
        (m[1], path.relative_to(ROOT).as_posix())
        for path in (ROOT / "src").rglob("*.py")
        for m in _XREF.finditer(path.read_text())
    }
    assert len(refs) > 20
    broken = sorted((ref, where) for ref, where in refs if not _resolve(ref))
    assert not broken, f"cross-references to nothing: {broken}"


_LINK = re.compile(r"\]\((?!https?:|#|mailto:)([^)#\s]+)")


@pytest.mark.parametrize(
    "page", [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))], ids=lambda p: p.name
)
def test_relative_links_name_existing_files(page):
    missing = [
        link for link in _LINK.findall(page.read_text()) if not (page.parent / link).exists()
    ]
    assert not missing, f"{page.name} links to files that do not exist: {missing}"


_REPO_PATH = re.compile(
    r"\b(?:tests|docs|scripts|src|notes|bench|benchmarks)/[\w./-]+\.(?:py|md|json|m|toml|csv)\b"
)


def test_paths_named_in_code_and_docs_exist():
    texts = [*SOURCES, ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    named = {
        (m[0], path.relative_to(ROOT).as_posix())
        for path in texts
        for m in _REPO_PATH.finditer(path.read_text())
    }
    assert any(p == "tests/data/reference/seed_setup.json" for p, _ in named)
    missing = sorted(
        (p, where)
        for p, where in named
        if not (ROOT / p).exists() and not (ROOT / "src" / "tendonarm" / p).exists()
    )
    assert not missing, f"files named that do not exist: {missing}"


_SKIP_MARK = re.compile(r"<!--\s*skip-test:\s*(.+?)\s*-->\s*$")


def _readme_python_blocks() -> list:
    """Every ```python block of README.md: (first line, source, reason to skip or None)."""
    lines = (ROOT / "README.md").read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            start = i + 1
            end = lines.index("```", start)
            above = next((ln for ln in reversed(lines[:i]) if ln.strip()), "")
            skip = _SKIP_MARK.search(above)
            blocks.append((start + 1, "\n".join(lines[start:end]), skip[1] if skip else None))
            i = end
        i += 1
    return blocks


@pytest.mark.parametrize(
    "source, skip",
    [
        pytest.param(src, skip, id=f"README.md:{line}")
        for line, src, skip in _readme_python_blocks()
    ],
)
def test_readme_python_examples_run(source, skip, tmp_path, monkeypatch, request):
    """Each README Python block runs as written, in a fresh namespace and an empty folder;
    a block that cannot (it reads a folder a shell command above wrote, or runs a whole
    sweep) says why in a ``<!-- skip-test: ... -->`` comment above it."""
    where = request.node.callspec.id
    if skip:
        pytest.skip(f"{where}: {skip}")
    monkeypatch.chdir(tmp_path)
    exec(compile(source, where, "exec"), {"__name__": "__readme__"})


def test_readme_has_runnable_python_examples():
    blocks = _readme_python_blocks()
    assert len(blocks) >= 3 and sum(skip is None for *_, skip in blocks) >= 2
