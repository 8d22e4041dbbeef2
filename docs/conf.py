"""Sphinx configuration of the flatcert documentation (``make docs``)."""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the package, as checked out
sys.path.insert(0, str(DOCS / "_ext"))

import verify  # noqa: E402

project = "flatcert"
author = "the flatcert authors"
copyright = "2026, the flatcert authors"
release = verify.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
    "flatcert_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "schema/make_schema.py", "Thumbs.db", ".DS_Store"]

# MyST: ``$...$`` maths and anchors on headings (links such as ``install.md#from-a-checkout``)
myst_enable_extensions = ["dollarmath", "deflist", "colon_fence"]
myst_heading_anchors = 3

# the docstrings are numpy style
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
# "Attributes" sections as :ivar: fields: the dataclass fields and properties autodoc documents
# as members would otherwise be described twice
napoleon_use_ivar = True
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
autosummary_generate = False

# packages of the API reference (docs/api/): their lazily imported names are documented too
flatcert_api_packages = [
    "verify.api", "verify.model", "verify.network", "verify.bounds", "verify.regions", "verify.encoding",
    "verify.gains", "verify.epsilon", "verify.level", "verify.certify", "verify.check", "verify.control",
    "verify.parallel", "verify.errors",
]

html_theme = "furo"
html_title = f"flatcert {release}"
html_extra_path = ["schema/certificate.schema.json"]  # served at the site's root
