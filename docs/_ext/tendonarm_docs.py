"""Sphinx extension of the tendonarm site: the API pages' check and the gallery's scraper.

- The API pages (``docs/api/*.rst``) list the curated public API by hand, in
  ``autosummary`` blocks under ``.. currentmodule::``. At ``builder-inited`` the lists
  are compared with the packages' ``__all__``: a name exported and not listed, or
  listed and not exported, is a warning (an error under ``-W``) that says which line
  to add or remove. A name of a subpackage that ``tendonarm`` also exports is
  documented once, at the top level (``docs/api/tendonarm.rst``).
- A cross-reference to a name the site documents under another one (the docstrings
  write :func:`tendonarm.sim.simulate`, the site documents ``tendonarm.simulate``, the
  same object) links to that page; one to something that exists in the package or its
  dependencies but has no page of its own (a module, a private helper) is set as code;
  one to nothing stays a warning. So ``-W`` catches the See Also entry or ``:func:`` that
  names nothing, as tests/test_docs.py does for ``tendonarm.*`` references.
- tendonarm's plotting functions build ``matplotlib.figure.Figure`` objects without
  pyplot (they take ``ax=None`` and return the figure), which sphinx-gallery's
  matplotlib scraper does not see. :func:`figure_scraper` saves every such Figure
  an example binds to a name, then hands pyplot's figures to the usual scraper.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
import sys
from pathlib import Path
from typing import Any

# the packages whose __all__ the site documents, and the page of each
PAGES = {
    "tendonarm": "tendonarm.rst",
    "tendonarm.ident": "ident.rst",
    "tendonarm.sim": "sim.rst",
    "tendonarm.analysis": "analysis.rst",
    "tendonarm.experiments": "experiments.rst",
    "tendonarm.report": "report.rst",
    "tendonarm.sweeps": "sweeps.rst",
    "tendonarm.bench": "bench.rst",
}

_CURRENT = re.compile(r"^\.\. currentmodule:: (\S+)\s*$")
_AUTOSUMMARY = re.compile(r"^\.\. autosummary::\s*$")
_ENTRY = re.compile(r"^ {3}(~?[\w.]+)\s*$")


def listed_entries(text: str) -> dict[str, list[str]]:
    """Module -> the names the autosummary blocks of an API page list under it.

    Parameters
    ----------
    text : str
        The reStructuredText of the page.

    Returns
    -------
    dict of str to list of str
        For each ``.. currentmodule::`` the entries of the autosummary blocks that
        follow it, in order.
    """
    out: dict[str, list[str]] = {}
    module, inside = None, False
    for line in text.splitlines():
        if m := _CURRENT.match(line):
            module, inside = m[1], False
            out.setdefault(module, [])
        elif _AUTOSUMMARY.match(line):
            inside = True
        elif inside and line.strip() and not line.startswith(" "):
            inside = False
        elif inside and (m := _ENTRY.match(line)) and module is not None:
            out[module].append(m[1].lstrip("~"))
    return out


def expected_entries(package: str) -> list[str]:
    """The public names the API page of ``package`` must list.

    Parameters
    ----------
    package : str
        A key of :data:`PAGES`.

    Returns
    -------
    list of str
        ``package.__all__`` without dunder names and, for a subpackage, without the
        names that ``tendonarm`` exports as the same object (documented at the top).
    """
    mod = importlib.import_module(package)
    top = importlib.import_module("tendonarm")
    names = [n for n in mod.__all__ if not n.startswith("__")]
    if package == "tendonarm":
        return names
    return [n for n in names if not (n in top.__all__ and getattr(top, n) is getattr(mod, n))]


def api_problems(api_dir: Path) -> list[str]:
    """Where the API pages and the packages' ``__all__`` disagree, one sentence each.

    Parameters
    ----------
    api_dir : pathlib.Path
        The folder of the API pages (``docs/api``).

    Returns
    -------
    list of str
        Empty when every page lists exactly its package's public names.
    """
    problems = []
    for package, page in PAGES.items():
        path = api_dir / page
        if not path.exists():
            problems.append(f"docs/api/{page} is missing: it documents {package}.__all__")
            continue
        listed = listed_entries(path.read_text(encoding="utf-8")).get(package, [])
        expected = expected_entries(package)
        missing = [n for n in expected if n not in listed]
        extra = [n for n in listed if n not in expected]
        if missing:
            problems.append(
                f"docs/api/{page}: {package}.__all__ has {missing}, which the page does "
                "not list; add each as a line of an autosummary block under "
                f"'.. currentmodule:: {package}'"
            )
        top = [n for n in extra if package != "tendonarm" and n in expected_entries("tendonarm")]
        gone = [n for n in extra if n not in top]
        if top:
            problems.append(
                f"docs/api/{page} lists {top} under {package}, which tendonarm exports too: "
                "remove those lines (docs/api/tendonarm.rst documents them once)"
            )
        if gone:
            problems.append(
                f"docs/api/{page} lists {gone} under {package}, which {package}.__all__ "
                "does not export; remove those lines"
            )
    return problems


def validation_exclusions() -> set[str]:
    """Objects numpydoc's validation skips, as the project's docstring test skips them.

    tests/test_docstrings.py lets a method that overrides a documented one inherit its
    docstring (as Sphinx shows it), exempts exceptions, and checks the packages of its
    ``PACKAGES``, which do not include ``tendonarm.sweeps`` yet.

    Returns
    -------
    set of str
        Regular expressions of qualified names, for ``numpydoc_validation_exclude``.
    """
    out = {r"^tendonarm\.sweeps\."}
    for package in PAGES:
        mod = importlib.import_module(package)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                # data and type aliases (EXPERIMENTS, Progress): documented by a comment
                out.add(rf"^{re.escape(package)}\.{name}$")
                continue
            if not inspect.isclass(obj):
                continue
            if issubclass(obj, BaseException):
                out.add(rf"^{re.escape(package)}\.{name}$")
                continue
            for attr, member in vars(obj).items():
                if attr.startswith("_") or not inspect.isfunction(member) or member.__doc__:
                    continue
                if inspect.getdoc(member):  # inherited from a documented base method
                    out.add(rf"^{re.escape(package)}\.{name}\.{attr}$")
    return out


def _check_api_pages(app: Any) -> None:
    from sphinx.util import logging

    logger = logging.getLogger(__name__)
    for problem in api_problems(Path(app.srcdir) / "api"):
        logger.warning(problem, type="tendonarm", subtype="api")


# -- cross-references ----------------------------------------------------------------------

MISSING = object()  # what lookup returns for a path that names nothing


def lookup(dotted: str) -> object:
    """The object a dotted path names (a module, then attributes), or ``MISSING``.

    Parameters
    ----------
    dotted : str
        ``"tendonarm.sim.simulate"``, ``"scipy.optimize.least_squares"``.

    Returns
    -------
    object
    """
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            owner, obj = obj, getattr(obj, attr, MISSING)
            if obj is MISSING and dataclasses.is_dataclass(owner):
                # a dataclass field without a default is no class attribute
                names = {f.name for f in dataclasses.fields(owner)}
                obj = owner if attr in names else MISSING
            if obj is MISSING:
                return MISSING
        return obj
    return MISSING


def _candidates(target: str, module: str | None) -> list[str]:
    """Where an unresolved target may live: itself, then inside the context's packages."""
    out = [target]
    if module:
        parts = module.split(".")
        out += [".".join(parts[:i]) + "." + target for i in range(len(parts), 0, -1)]
        # a docstring's name in its defining module, documented from its package
        out += [f"{m}.{target}" for m in sorted(sys.modules) if m.startswith(module + ".")]
    return out


def _documented(env: Any) -> dict[int, str]:
    """id(object) -> the name under which the site documents it (functions, classes)."""
    cache = getattr(env, "_tendonarm_documented", None)
    if cache is None:
        cache = {}
        domain = env.get_domain("py")
        for name, *_ in domain.get_objects():
            obj = lookup(name)
            if callable(obj) or isinstance(obj, property):
                cache.setdefault(id(obj), name)
        env._tendonarm_documented = cache
    return cache


def _resolve_alias(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    module = node.get("py:module")
    for dotted in _candidates(target, module):
        obj = lookup(dotted)
        if obj is MISSING:
            continue
        name = _documented(env).get(id(obj))
        if name is not None and name != target:
            domain = env.get_domain("py")
            return domain.resolve_xref(
                env, node["refdoc"], app.builder, "obj", name, node, contnode
            )
        return contnode  # it exists, without a page of its own: plain code
    return None


# -- gallery -------------------------------------------------------------------------------

_SCRAPED: list[Any] = []  # the Figures already saved for the running example


def _figures_in(value: Any) -> list[Any]:
    from matplotlib.figure import Figure

    if isinstance(value, Figure):
        return [value]
    if isinstance(value, list | tuple):
        return [v for v in value if isinstance(v, Figure)]
    if isinstance(value, dict):
        return [v for v in value.values() if isinstance(v, Figure)]
    return []


def figure_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
    """Save the Figures an example block made, as sphinx-gallery's image scrapers do.

    Parameters
    ----------
    block : tuple
        The code block that ran (label, content, line number).
    block_vars : dict
        sphinx-gallery's block variables: ``example_globals``, ``image_path_iterator``.
    gallery_conf : dict
        The gallery's configuration.

    Returns
    -------
    str
        reStructuredText of the saved images, pyplot's figures after the others.
    """
    from sphinx_gallery.scrapers import figure_rst, matplotlib_scraper

    seen = {id(f) for f in _SCRAPED}
    new = []
    for value in block_vars["example_globals"].values():
        for fig in _figures_in(value):
            # a Figure made by pyplot has a manager; the usual scraper takes those
            if id(fig) not in seen and fig.canvas.manager is None:
                seen.add(id(fig))
                new.append(fig)
    rst = []
    for fig, path in zip(new, block_vars["image_path_iterator"], strict=False):
        fig.savefig(path)
        _SCRAPED.append(fig)
        rst.append(figure_rst([path], gallery_conf["src_dir"]))
    rst.append(matplotlib_scraper(block, block_vars, gallery_conf))
    return "".join(rst)


def reset_figures(gallery_conf: dict[str, Any], fname: Any) -> None:
    """Forget the Figures of the previous example; reset matplotlib's settings.

    Parameters
    ----------
    gallery_conf : dict
        The gallery's configuration.
    fname : str or None
        The example about to run.
    """
    import matplotlib

    _SCRAPED.clear()
    matplotlib.rcdefaults()


def setup(app: Any) -> dict[str, Any]:
    """Register the API check and the cross-reference resolver with Sphinx.

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The application.

    Returns
    -------
    dict
        The extension's metadata.
    """
    app.connect("builder-inited", _check_api_pages)
    app.connect("missing-reference", _resolve_alias)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
