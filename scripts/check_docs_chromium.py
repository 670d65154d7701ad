#!/usr/bin/env python3
"""Open the built documentation site in headless Chromium and check what a reader sees.

Usage::

    sphinx-build -W --keep-going -b html docs docs/_build/html
    python scripts/check_docs_chromium.py docs/_build/html [--screenshots DIR] [--chromium PATH]

Checks, each on the DOM as Chromium has it after loading the page and running its
scripts (``--dump-dom``):

1. the API page of ``identify_contact`` (``api/generated/tendonarm*.identify_contact.html``,
   whichever package documents it) holds its signature, its numpydoc Parameters and
   Returns, and the theme's scripts ran (pydata-sphinx-theme sets ``data-theme`` on
   ``<html>``);
2. the gallery page of the contact identification holds figures made by the example,
   and every one of them loaded with a non-zero size (as
   ``scripts/check_report_chromium.py`` checks the report's images).

With ``--screenshots DIR`` it also saves index.png, api.png and gallery.png (look at
them). Exit code 0 when every check passes, 1 when one fails (each failure printed on a
line), 2 when the site or Chromium is missing.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location(
    "check_report_chromium", _HERE / "check_report_chromium.py"
)
chromium = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(chromium)

GALLERY_PAGE = "auto_examples/plot_identify_contact.html"


def api_page(site: Path, name: str = "identify_contact") -> Path:
    """The one API page that documents ``name``.

    Parameters
    ----------
    site : pathlib.Path
        The built HTML folder.
    name : str
        The function's name.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileNotFoundError
        No page, or more than one, documents ``name``.
    """
    pages = sorted((site / "api" / "generated").glob(f"tendonarm*.{name}.html"))
    if len(pages) != 1:
        raise FileNotFoundError(
            f"expected one API page of {name} in {site / 'api' / 'generated'}, found "
            f"{[p.name for p in pages]}"
        )
    return pages[0]


def api_problems(dom: str, name: str = "identify_contact") -> list[str]:
    """What the rendered API page of ``name`` lacks, one sentence each.

    Parameters
    ----------
    dom : str
        The page's DOM after Chromium ran its scripts.
    name : str
        The function's name.

    Returns
    -------
    list of str
        Empty when the page shows the signature, Parameters, Returns and the theme.
    """
    problems = []
    sig = re.search(rf'<dt class="sig[^"]*" id="(tendonarm[\w.]*\.{name})"', dom)
    if not sig:
        problems.append(f"no signature of {name} (a <dt class='sig ...' id='tendonarm...'>)")
    for section in ("Parameters", "Returns"):
        if not re.search(rf'<dl class="field-list[^"]*">.*?{section}', dom, re.S):
            problems.append(f"no numpydoc {section} field list")
    if not re.search(r"<html[^>]*\bdata-theme=", dom):
        problems.append("the theme's scripts did not run (no data-theme on <html>)")
    return problems


def gallery_problems(images: list[dict]) -> list[str]:
    """What the gallery page's figures lack, one sentence each.

    Parameters
    ----------
    images : list of dict
        :func:`check_report_chromium.check_images` of the page.

    Returns
    -------
    list of str
        Empty when the example's figures are there and all of them loaded.
    """
    figures = [im for im in images if "sphx_glr_plot_identify_contact" in im["src"]]
    if not figures:
        return ["no figure of the example on its gallery page"]
    return [
        f"figure {im['src']} did not load ({im['w']} x {im['h']})"
        for im in figures
        if not im["ok"]
    ]


def main(argv: list[str] | None = None) -> int:
    """Run the checks; see the module docstring.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("site", type=Path, help="the built HTML folder (docs/_build/html)")
    ap.add_argument("--screenshots", type=Path, default=None, help="folder for PNGs")
    ap.add_argument("--chromium", default=None, help="browser executable")
    args = ap.parse_args(argv)
    if not (args.site / "index.html").is_file():
        print(f"error: no built site in {args.site} (run sphinx-build first)", file=sys.stderr)
        return 2
    browser = chromium.find_chromium(args.chromium)
    if browser is None:
        print("error: no chromium found (Debian: apt-get install chromium)", file=sys.stderr)
        return 2
    try:
        api = api_page(args.site)
    except FileNotFoundError as err:
        print(f"FAIL {err}")
        return 1
    gallery = args.site / GALLERY_PAGE
    problems = [f"{api.name}: {p}" for p in api_problems(chromium.dump_dom(api, browser)[0])]
    images = chromium.check_images(gallery, browser) if gallery.is_file() else []
    problems += [f"{GALLERY_PAGE}: {p}" for p in gallery_problems(images)]
    if args.screenshots:
        args.screenshots.mkdir(parents=True, exist_ok=True)
        for page, png in ((args.site / "index.html", "index.png"), (api, "api.png"),
                          (gallery, "gallery.png")):  # fmt: skip
            chromium.screenshot(page, browser, args.screenshots / png, 1280, 1600)
    for p in problems:
        print(f"FAIL {p}")
    n_fig = sum("sphx_glr_plot_identify_contact" in im["src"] for im in images)
    print(f"{api.relative_to(args.site)}: {'ok' if not problems else 'see above'}; "
          f"{n_fig} gallery figures on {GALLERY_PAGE}")  # fmt: skip
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
