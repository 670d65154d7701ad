"""The documentation site: its API pages follow ``__all__``, and the built site renders.

- The API pages' autosummary lists are parsed and compared with the packages'
  ``__all__`` (docs/_ext/tendonarm_docs.py, which the Sphinx build runs too), and the
  comparison is shown to catch a missing and a surplus entry.
- The built site (``sphinx-build -W --keep-going -b html docs docs/_build/html``, which
  .ci/run runs before the tests) is opened in headless Chromium by
  scripts/check_docs_chromium.py: the API page of ``identify_contact`` shows its
  signature, Parameters and Returns, and the gallery page of the contact identification
  shows its figures, every one loaded. Skips, saying why, without a built site or a
  Chromium.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SITE = ROOT / "docs" / "_build" / "html"


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ext = _load("tendonarm_docs", ROOT / "docs" / "_ext" / "tendonarm_docs.py")


def test_api_pages_list_exactly_the_public_names():
    assert ext.api_problems(ROOT / "docs" / "api") == []
    listed = ext.listed_entries((ROOT / "docs" / "api" / "tendonarm.rst").read_text())
    assert "simulate" in listed["tendonarm"] and "SystemParams" in listed["tendonarm"]


def test_the_api_check_names_what_to_add_and_to_remove(tmp_path):
    for page in (ROOT / "docs" / "api").glob("*.rst"):
        (tmp_path / page.name).write_text(page.read_text())
    sim = tmp_path / "sim.rst"
    text = sim.read_text().replace("   state_names\n", "   simulate\n")
    sim.write_text(text)
    problems = ext.api_problems(tmp_path)
    assert len(problems) == 2, problems
    assert "tendonarm.sim.__all__ has ['state_names']" in problems[0]
    assert "lists ['simulate']" in problems[1] and "remove" in problems[1]


def test_validation_exclusions_follow_the_docstring_test_rules():
    excluded = ext.validation_exclusions()
    assert r"^tendonarm\.NumericalError$" in excluded  # exceptions
    assert r"^tendonarm\.experiments\.E1Result\.summary$" in excluded  # inherited doc
    assert not any("simulate" in e for e in excluded)


@pytest.mark.skipif(
    shutil.which("chromium") is None and shutil.which("chromium-browser") is None,
    reason="no chromium installed (Debian package 'chromium')",
)
@pytest.mark.skipif(
    not (SITE / "index.html").exists(),
    reason="no built site: sphinx-build -W --keep-going -b html docs docs/_build/html",
)
def test_built_site_shows_identify_contact_and_a_gallery_figure(tmp_path):
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "check_docs_chromium.py"), str(SITE),
         "--screenshots", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    assert "identify_contact.html: ok" in run.stdout
    n_figures = int(run.stdout.split(" gallery figures")[0].rsplit(" ", 1)[1])
    assert n_figures >= 2
    assert {p.name for p in tmp_path.glob("*.png")} == {"index.png", "api.png", "gallery.png"}


def test_the_chromium_check_fails_on_a_page_without_the_function():
    chk = _load("check_docs_chromium", ROOT / "scripts" / "check_docs_chromium.py")
    dom = '<html data-theme="light"><body><dl class="field-list">Parameters</dl></body></html>'
    problems = chk.api_problems(dom)
    assert any("no signature" in p for p in problems)
    assert any("Returns" in p for p in problems)
    assert chk.gallery_problems([]) == ["no figure of the example on its gallery page"]
    bad = {"src": "../_images/sphx_glr_plot_identify_contact_001.png", "ok": False, "w": 0, "h": 0}
    assert chk.gallery_problems([bad])[0].startswith("figure ../_images/")
