"""Sphinx configuration of the tendonarm documentation site.

Build it (from the repository's root, with ``pip install -e ".[docs]"``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

``-W`` turns every warning into an error: a broken cross-reference, a docstring that
numpydoc cannot parse, a gallery example that raises, an API page out of step with the
package's ``__all__`` (see ``_ext/tendonarm_docs.py``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import tendonarm

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

from tendonarm_docs import validation_exclusions  # noqa: E402 (on the path just above)

project = "tendonarm"
author = "tendonarm developers"
copyright = "tendonarm developers"
release = tendonarm.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "tendonarm_docs",
]

# design.md and develop.md are Markdown (they are read on GitHub too); myst-parser reads them
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_heading_anchors = 3  # develop.md links to its own sections (#the-kernel-cache)

exclude_patterns = ["_build", "**/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]
templates_path = ["_templates"]

# -- API reference -----------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = True
# the docstrings state types, shapes and units; signatures stay readable without annotations
autodoc_typehints = "none"
autodoc_member_order = "bysource"
add_module_names = False
# a See Also entry or a :func: reference that resolves to nothing is an error
nitpicky = True
nitpick_ignore_regex = [
    # types named in prose and in numpydoc's type fields, not documented on this site
    ("py:class", r"(numpy|np|matplotlib|pandas|pyarrow|dask|scipy|control)\..*"),
    ("py:class", r"(ndarray|array_like|callable|optional|Figure|Axes|Path|Generator)"),
]

numpydoc_show_class_members = False  # the class template lists members once, with autodoc
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False
# what tests/test_docstrings.py enforces on the curated public API: a docstring, every
# argument in Parameters, a Returns section when something is returned
numpydoc_validation_checks = {"GL08", "PR01", "RT01"}
# ... and as it does: a dataclass documents its fields under Attributes, a method that
# overrides a documented one inherits its docstring, exceptions and tendonarm.sweeps
# (not in its PACKAGES yet) are not checked
numpydoc_validation_overrides = {"PR01": [r"\nAttributes\n-{3,}\n"]}
numpydoc_validation_exclude = validation_exclusions()

# -- Gallery -----------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "../examples/gallery",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    # the package's plotting functions return matplotlib Figures made without pyplot;
    # this scraper saves every Figure an example binds to a name (and pyplot's too)
    "image_scrapers": ("tendonarm_docs.figure_scraper",),
    "reset_modules": ("tendonarm_docs.reset_figures",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "capture_repr": (),  # what an example prints is shown, not the repr of its last line
    "show_memory": False,
    "min_reported_time": 1,
    "doc_module": ("tendonarm",),
    "backreferences_dir": "api/generated/backreferences",
    "reference_url": {"tendonarm": None},
}

# -- HTML --------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"tendonarm {release}"
html_static_path = ["_static"]
html_css_files = ["tendonarm.css"]
html_theme_options = {
    "navbar_align": "left",
    "show_toc_level": 2,
    "navigation_with_keys": False,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version", "theme-version"],
}
html_sidebars = {"index": [], "references": []}
html_show_sourcelink = False
