"""Sphinx configuration of the ridelab documentation site.

Build (warnings are errors; tutorials and the validation checks run during the build)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

The generated parts come from the code, never from hand lists: the API pages from
``__all__`` (``_ext/ridelab_api.py``, written to ``api/generated/``), the CLI page from the
argparse parser (``_ext/ridelab_cli.py``), the config tables from the schema
(``_ext/ridelab_config.py``), the metrics reference from ``ridelab.metrics.METRIC_KEYS``
(``_ext/ridelab_metrics.py``) and the validation page from the numbers the tests record
(``_ext/ridelab_validation.py``, which runs them; ``validation.json`` beside the output).
The executed tutorials go to ``generated/tutorials/``. Both folders are ignored by git.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

# Tutorials and the validation run must not touch the user's design cache, and matplotlib
# must not look for a display.
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("RIDELAB_CACHE_DIR", str(DOCS / "_build" / "design-cache"))

import ridelab  # noqa: E402

project = "ridelab"
author = "the ridelab authors"
copyright = "the ridelab authors"
release = version = ridelab.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_design",
    "sphinx_gallery.gen_gallery",
    "ridelab_api",
    "ridelab_cli",
    "ridelab_config",
    "ridelab_metrics",
    "ridelab_validation",
    "ridelab_formats",
    "ridelab_landing",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**/README.md", "tutorials/README.txt", "Thumbs.db", ".DS_Store"]
html_static_path = ["_static"]

# -- warnings: every cross-reference to ridelab must resolve ------------------------------
# Types outside ridelab (numpy, the standard library, pandas...) cannot be resolved offline
# (no intersphinx inventories on a machine without internet), so only they are exempt.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(?!ridelab\b).*"),
]
# Docstrings that point at names outside the public API (a private helper, a module not in
# its package's __all__). Each one is a docstring to fix in the package, not a page to add.
nitpick_ignore: list[tuple[str, str]] = []

# -- autodoc / numpydoc -------------------------------------------------------------------
autodoc_typehints = "none"  # numpydoc renders the docstrings' own types and units
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# Commands are copied from the pages: "--road" must not become an en dash ("–road"), nor
# quotes curly, in help texts, tables or prose.
smartquotes = False

# -- MyST ---------------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath", "substitution"]
myst_substitutions = {"version": release}
myst_heading_anchors = 3

# -- tutorials (sphinx-gallery: executed in the build, a failing one fails the build) -----
sphinx_gallery_conf = {
    "examples_dirs": ["tutorials"],
    "gallery_dirs": ["generated/tutorials"],
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    "min_reported_time": 1,
    "write_computation_times": False,
    "run_stale_examples": True,  # a tutorial runs on every build, against the code as it is
}

# -- HTML ---------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"ridelab {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
    "header_links_before_dropdown": 8,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_css_files = ["ridelab.css"]
# Single pages have no section navigation: give their width to the content.
html_sidebars = {
    "*": [],
    "validation/*": [],
    "api/cli": [],
    "api/config": [],
    "api/metrics": [],
    "api/changelog": [],
    "api/study-file": [],
    "api/suite-file": [],
    "api/scorecard": [],
    "api/roads": [],
}
html_show_sourcelink = False
html_copy_source = False

# -- link check (a separate command: needs the internet) ----------------------------------
linkcheck_timeout = 10
linkcheck_anchors = True
