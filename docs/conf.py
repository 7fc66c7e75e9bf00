"""Sphinx configuration of condyle's documentation (``make docs``).

The API reference, the command line and "the paper reproduced" are generated
at build time (``_ext/condyle_docs.py``), so they follow the code: a new module
or sub-command appears without editing a list here.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import condyle  # noqa: E402

project = "condyle"
author = "the condyle developers"
# The footer's line (Sphinx prints "Copyright" with nothing after it without this).
copyright = f"2026, {author}"
release = condyle.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinxarg.ext",
    "condyle_docs",
    # The sidebar's tree, drawn once for every page it is the same for.
    "condyle_sidebar",
]

templates_path = ["_templates"]
# Help texts and docstrings write options as --degrees and names as `theta`: keep both as
# written (no en dashes, single backticks as code).
smartquotes = False
default_role = "literal"
# cli_flags.rst is a part of cli.rst (its include), written by cli_table.py: not a page.
exclude_patterns = ["_build", "_ext", "_templates", "cli_flags.rst"]
root_doc = "index"

# The API reference: one page per public module, one per member of its __all__.
autosummary_generate = True
autosummary_ignore_module_all = False
autosummary_imported_members = False
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"
# A method without a docstring of its own is shown bare, not with its base class's (say,
# the standard library's Executor.submit, whose text is not numpydoc).
autodoc_inherit_docstrings = False
# numpydoc renders the docstrings; autosummary makes the member pages, so numpydoc
# lists no members itself (it would repeat them and warn about the toctree).
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "furo"
html_title = f"condyle {release}"
html_static_path = []

# One object exported at several paths (condyle.Hand, condyle.hand.Hand,
# condyle.hand.model.Hand) is indexed once, at its home; the templates in
# _templates/autosummary show the others with :no-index: and a link home.
from condyle_docs import api_homes  # noqa: E402

autosummary_context = {"homes": api_homes()}
