"""The report writer on cheap results (T1, E4): files, JSON, escaping, embedded images.

The headless-Chromium check (scripts/check_report_chromium.py) runs when a
Chromium is installed (Debian: ``apt-get install chromium``).
"""

from __future__ import annotations

import base64
import importlib.util
import json
import math
import re
import shutil
from pathlib import Path

import pytest

from tendonarm.experiments import run_e4, run_t1
from tendonarm.experiments._common import ExperimentResult, Table
from tendonarm.report import default_meta, render_html, results_json, write_report

ROOT = Path(__file__).resolve().parents[2]


class _Fake(ExperimentResult):
    id = "X1"
    title = "A <b>bold</b> & risky title"
    thesis_ref = "nowhere"

    def to_dict(self):
        return {"value": float("nan"), "arr": [1, 2], "inf": math.inf}

    def figures(self):
        return {}

    def tables(self):
        return {"t": Table("t", "T <1>", ("a", "b"), (("x & y", 1.5),), "note <i>")}

    def summary(self):
        return "a < b and c > d"

    def checks(self):
        return {"fails on purpose": False}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    results = [run_t1(), run_e4()]
    meta = default_meta(quick=True, rng=0, wall_time_s={"T1": 0.01, "E4": 0.2})
    page = write_report(out, results, meta, dpi=60)
    return out, page, results


def test_files_and_json(report):
    out, page, _results = report
    assert page == out / "report.html"
    data = json.loads((out / "results.json").read_text())
    assert data["T1"]["beta"]["1"] == pytest.approx(math.exp(-0.001))
    assert data["E4"]["lcg"]["passed"] is False and data["E4"]["lfg"]["passed"] is True
    assert data["meta"]["wall_time_s"] == {"T1": 0.01, "E4": 0.2}
    figs = {p.stem for p in (out / "figures").glob("*.png")}
    assert figs == {"t1_forgetting_weights", "fig_6_8_bartlett", "e4_excitation_samples"}


def test_page_embeds_every_figure(report):
    out, page, _ = report
    text = page.read_text()
    blobs = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    assert len(blobs) == 3
    on_disk = {p.read_bytes() for p in (out / "figures").glob("*.png")}
    assert {base64.b64decode(b) for b in blobs} == on_disk
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert 'id="table_5_1"' in text and "≈ 0.9999" in text


def test_escaping_and_non_finite_numbers():
    fake = _Fake()
    page = render_html([fake], {}, {"quick": False, "rng": 1})
    assert "<b>bold</b>" not in page and "&lt;b&gt;bold&lt;/b&gt;" in page
    assert "x &amp; y" in page and "a &lt; b" in page
    assert 'class="fail"' in page and "✗" in page
    data = json.loads(results_json([fake], {"quick": False}))
    assert data["X1"]["value"] is None and data["X1"]["inf"] is None
    assert data["X1"]["checks"] == {"fails on purpose": False}


@pytest.mark.skipif(
    shutil.which("chromium") is None and shutil.which("chromium-browser") is None,
    reason="no chromium installed (Debian package 'chromium')",
)
def test_report_renders_in_headless_chromium(report, tmp_path):
    spec = importlib.util.spec_from_file_location(
        "check_report_chromium", ROOT / "scripts" / "check_report_chromium.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    _, page, _ = report
    browser = mod.find_chromium()
    images = mod.check_images(page, browser)
    assert len(images) == 3 and all(im["ok"] and im["w"] > 100 for im in images), images
    shot = mod.screenshot(page, browser, tmp_path / "shot.png", 1000, 1400)
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(page.parent.glob("tmp*.html"))  # the probe copy is gone
