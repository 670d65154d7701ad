#!/usr/bin/env python3
"""Open a tendonarm report in headless Chromium: screenshot it and check that every image loaded.

Usage::

    python scripts/check_report_chromium.py tendonarm-report/report.html \
        [--screenshot shot.png] [--width 1280] [--height 6000] [--chromium PATH]

Two Chromium runs:

1. ``--dump-dom`` on a copy of the page with a small script injected that, once
   the page has loaded, writes for every ``<img>`` whether it is complete with a
   non-zero natural size into a ``<pre id="img-check">`` element; the dumped DOM
   is parsed for it. A data-URI image that failed to decode, or a missing file,
   has ``naturalWidth == 0``.
2. ``--screenshot`` of the original page (look at it).

Exit code 0 when every image loaded (and there is at least one), 1 otherwise,
2 when Chromium is not found. Needs Debian's ``chromium`` package (or any
Chrome/Chromium on PATH).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

_PROBE = """
<script>
window.addEventListener("load", function () {
  var out = [];
  var imgs = document.getElementsByTagName("img");
  for (var i = 0; i < imgs.length; i++) {
    var im = imgs[i];
    out.push({alt: im.alt, src: im.getAttribute("src") || "",
              ok: im.complete && im.naturalWidth > 0,
              w: im.naturalWidth, h: im.naturalHeight});
  }
  var pre = document.createElement("pre");
  pre.id = "img-check";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def find_chromium(explicit: str | None = None) -> str | None:
    """Path of a Chromium-like browser, or None."""
    if explicit:
        return explicit if shutil.which(explicit) or Path(explicit).exists() else None
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _base_args(browser: str) -> list[str]:
    return [
        browser,
        "--headless",
        "--disable-gpu",
        "--no-sandbox",
        "--hide-scrollbars",
        "--disable-dev-shm-usage",
        "--allow-file-access-from-files",
        "--virtual-time-budget=10000",
    ]


def check_images(page: Path, browser: str, timeout: float = 120.0) -> list[dict]:
    """Load ``page`` with the probe injected; return one dict per <img>: alt, src, ok, w, h."""
    text = page.read_text(encoding="utf-8")
    probed = text.replace("</body>", _PROBE + "</body>", 1)
    # the copy sits beside the page so that relative image paths resolve the same way
    with tempfile.NamedTemporaryFile(
        "w", suffix=".html", dir=page.parent, delete=False, encoding="utf-8"
    ) as fh:
        fh.write(probed)
        probe_path = Path(fh.name)
    try:
        dom, stderr = dump_dom(probe_path, browser, timeout)
    finally:
        probe_path.unlink(missing_ok=True)
    # a page's own scripts may add attributes (pydata-sphinx-theme adds tabindex)
    m = re.search(r'<pre id="img-check"[^>]*>(.*?)</pre>', dom, re.S)
    if not m:
        raise RuntimeError("the probe did not run; chromium said: " + stderr[-2000:])
    raw = m.group(1).replace("&quot;", '"').replace("&amp;", "&").replace("&lt;", "<")
    return json.loads(raw.replace("&gt;", ">"))


def dump_dom(page: Path, browser: str, timeout: float = 120.0) -> tuple[str, str]:
    """The DOM of ``page`` once Chromium has loaded it and run its scripts.

    Returns
    -------
    (str, str)
        The serialized DOM (Chromium's ``--dump-dom``) and Chromium's stderr.
    """
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            *_base_args(browser),
            f"--user-data-dir={profile}",
            "--dump-dom",
            page.resolve().as_uri(),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    return proc.stdout, proc.stderr


def screenshot(
    page: Path, browser: str, out: Path, width: int, height: int, timeout: float = 120.0
) -> Path:
    """Save a PNG screenshot of ``page`` (``width`` x ``height`` pixels)."""
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            *_base_args(browser),
            f"--user-data-dir={profile}",
            f"--window-size={width},{height}",
            f"--screenshot={out.resolve()}",
            page.resolve().as_uri(),
        ]
        subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    if not out.exists():
        raise RuntimeError(f"chromium wrote no screenshot {out}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path, help="report.html")
    ap.add_argument(
        "--screenshot",
        type=Path,
        default=None,
        help="PNG to write (default: report_screenshot.png beside the page)",
    )
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=6000)
    ap.add_argument("--chromium", default=None, help="browser executable")
    args = ap.parse_args(argv)
    if not args.page.is_file():
        print(f"error: no such page {args.page}", file=sys.stderr)
        return 2
    browser = find_chromium(args.chromium)
    if browser is None:
        print("error: no chromium found (Debian: apt-get install chromium)", file=sys.stderr)
        return 2
    images = check_images(args.page, browser)
    bad = [im for im in images if not im["ok"]]
    for im in images:
        print(f"{'ok ' if im['ok'] else 'BAD'} {im['w']:5d} x {im['h']:5d}  {im['alt']}")
    shot = args.screenshot or args.page.with_name("report_screenshot.png")
    screenshot(args.page, browser, shot, args.width, args.height)
    print(f"{len(images) - len(bad)}/{len(images)} images loaded; screenshot {shot}")
    return 0 if images and not bad else 1


if __name__ == "__main__":
    sys.exit(main())
