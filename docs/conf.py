"""Sphinx configuration of pyjam's documentation site.

Build (from the repository root, with pyjam installed and the ``docs`` extra):

    python -m pip install ".[docs]"
    sphinx-build -W --keep-going -n -b html docs build/docs

The API reference is generated from ``__all__`` at build time (``_ext/pyjam_docs.py``), so it follows the
code; the figure gallery shows the committed reference pictures of ``docs/results`` (nothing is recomputed);
the getting-started notebook (``examples/getting_started.ipynb``) is executed during the build.
"""
import os
import sys

# pyjam itself is imported from the installed package (never from the source tree: it has no compiled
# core); only the documentation's own extension is put on the path.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "_ext"))

import pyjam  # noqa: E402

project = "pyjam"
author = "the pyjam authors"
copyright = "pyjam authors, MIT licence"
release = pyjam.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
    "sphinx_copybutton",
    "pyjam_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
# results/fig*.md: tables written by the figure scripts next to their pictures (the pictures and the
# reading are in gallery.md and results/README.md)
exclude_patterns = ["_build", "_ext", "_templates", "**.ipynb_checkpoints", "jupyter_execute", "results/fig*.md"]
templates_path = ["_templates"]

# -- MyST / notebooks -------------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
nb_execution_mode = "force"            # the notebook runs in every build (CI): it cannot rot
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# -- API reference ----------------------------------------------------------------------------------------
autodoc_typehints = "signature"
# shown as written (the modules use `from __future__ import annotations`), not as numpy's expanded union
autodoc_type_aliases = {"ArrayLike": "numpy.typing.ArrayLike"}
autodoc_member_order = "bysource"
autosummary_generate = False           # the pages are written by pyjam_docs from __all__
numpydoc_show_class_members = False    # autodoc's :members: lists them once
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True
# Sphinx warns about what numpydoc finds: a missing docstring (GL08) and sections that do not parse.
numpydoc_validation_checks = {"GL08"}
numpydoc_validation_exclude = {r"\.__init__$", r"\.__post_init__$", r"\.__new__$"}

# Modules still being moved in a wave of refactoring: the members they lack docstrings for (and constants
# without a '#:' comment) are not failed until they land, e.g. ["pyjam.figures"] together with
# numpydoc_validation_exclude |= {r"^pyjam\.figures\."}. Empty: everything is checked.
pyjam_docs_in_motion: list[str] = []

# Nitpicky: every cross-reference must resolve. Targets outside pyjam cannot be (the build runs offline,
# without intersphinx inventories), so references into these libraries are left unlinked; a broken
# reference to pyjam's own API still fails the build.
nitpicky = True
nitpick_ignore_regex = [
    ("py:.*", r"(numpy|np|scipy|h5py|matplotlib|gsd|freud|dask|distributed|tqdm|collections|typing|types"
              r"|concurrent|os|pathlib|json|datetime|enum|dataclasses|warnings)(\..*)?"),
    # numpy.typing.ArrayLike as the signatures name it (autodoc_type_aliases; Sphinx's wrapper class of such
    # an alias shows up as a target too)
    ("py:class", r"ArrayLike|TypeAliasForwardRef"),
    # private helpers named in type hints (documented nowhere by design)
    ("py:.*", r"pyjam(\.\w+)*\._\w+"),
]

# options such as --full stay two hyphens, quotes stay straight (commands are copied from the pages)
smartquotes = False

# -- HTML -------------------------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"pyjam {release}"
html_static_path = []
html_show_sourcelink = False
