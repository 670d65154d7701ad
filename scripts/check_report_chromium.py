#!/usr/bin/env python3
"""Open a tendonarm report in headless Chromium: screenshot it, check its images and animations.

Usage::

    python scripts/check_report_chromium.py tendonarm-report/report.html \
        [--screenshot shot.png] [--width 1280] [--height 6000] [--chromium PATH]

Three Chromium runs:

1. ``--dump-dom`` on a copy of the page with a small script injected that, once
   the page has loaded, writes for every ``<img>`` whether it is complete with a
   non-zero natural size into a ``<pre id="img-check">`` element; the dumped DOM
   is parsed for it. A data-URI image that failed to decode, or a missing file,
   has ``naturalWidth == 0``.
2. ``--dump-dom`` on a copy with a script that presses every animation's play
   button and, a second of virtual time later, records its frame and end point:
   an animation whose frame did not advance fails.
3. ``--screenshot`` of the original page (look at it).

Exit code 0 when every image loaded (and there is at least one) and every
animation advances, 1 otherwise,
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


#: clicks every animation's play button once the page has loaded, then after a second of
#: (virtual) time writes, per animation, the slider and the end point before and after
_ANIM_PROBE = """
<script>
window.addEventListener("load", function () {
  var figs = document.querySelectorAll("figure.anim"), before = [];
  function state(f) {
    var links = f.querySelectorAll(".link"), last = links[links.length - 1];
    return {id: f.id, frame: +f.querySelector("input").value,
            x: +last.getAttribute("x2"), y: +last.getAttribute("y2"),
            label: f.querySelector(".anim-time").textContent,
            button: f.querySelector("button").textContent};
  }
  for (var i = 0; i < figs.length; i++) {
    before.push(state(figs[i]));
    figs[i].querySelector("button").click();
  }
  setTimeout(function () {
    var out = [];
    for (var i = 0; i < figs.length; i++) out.push({before: before[i], after: state(figs[i])});
    var pre = document.createElement("pre");
    pre.id = "anim-check";
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }, 1000);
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
    return _probe(page, browser, _PROBE, "img-check", timeout)


def check_animations(page: Path, browser: str, timeout: float = 120.0) -> list[dict]:
    """Press play on every animation of ``page``; one dict per animation: before, after.

    Each of ``before`` and ``after`` (one second of virtual time apart) holds the
    slider's frame, the end point's (x, y) in the SVG, the time label and the
    button's text.
    """
    return _probe(page, browser, _ANIM_PROBE, "anim-check", timeout)


def _probe(page: Path, browser: str, script: str, pre_id: str, timeout: float) -> list[dict]:
    """Load ``page`` with ``script`` injected; parse the JSON it writes into <pre id=pre_id>."""
    text = page.read_text(encoding="utf-8")
    probed = text.replace("</body>", script + "</body>", 1)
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
    m = re.search(rf'<pre id="{pre_id}"[^>]*>(.*?)</pre>', dom, re.S)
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
    anims = check_animations(args.page, browser)
    still = [a for a in anims if a["after"]["frame"] <= a["before"]["frame"]]
    for a in anims:
        b, c = a["before"], a["after"]
        ok = "ok " if a not in still else "BAD"
        print(f"{ok} animation {b['id']}: frame {b['frame']} -> {c['frame']}, {c['label']}")
    shot = args.screenshot or args.page.with_name("report_screenshot.png")
    screenshot(args.page, browser, shot, args.width, args.height)
    print(
        f"{len(images) - len(bad)}/{len(images)} images loaded, "
        f"{len(anims) - len(still)}/{len(anims)} animations advance; screenshot {shot}"
    )
    return 0 if images and not bad and not still else 1


if __name__ == "__main__":
    sys.exit(main())
