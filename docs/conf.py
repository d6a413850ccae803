"""Sphinx configuration of the gantrylab documentation.

Build with ``make docs`` (HTML in ``docs/_build/html``, then the doctests).
The documentation is built from the sources beside it: ``src/`` comes first on
``sys.path``, so the pages describe this tree, installed or not.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

import gantrylab  # noqa: E402

project = "gantrylab"
author = "gantrylab developers"
copyright = "gantrylab developers"
version = release = gantrylab.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinxarg.ext",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
root_doc = "index"

# autodoc: the members in each module's __all__ (every module has one), in
# source order, type hints in the signature only (numpydoc's sections carry
# the types).
autodoc_default_options = {"members": True, "undoc-members": True, "member-order": "bysource"}
autodoc_typehints = "signature"
autosummary_generate = False

# numpydoc: no per-class member tables (the members are documented in place).
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

# doctest: the ``.. doctest::`` examples of the pages run with
# ``sphinx-build -b doctest`` (``make docs``).  The ``>>>`` examples of the
# docstrings need their module's namespace: tests/test_docs.py runs them.
doctest_test_doctest_blocks = ""
doctest_global_setup = """
import os
os.environ.setdefault("MPLBACKEND", "Agg")
"""

myst_heading_anchors = 3

html_theme = "pydata_sphinx_theme"
html_title = f"gantrylab {release}"
html_static_path = ["_static"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_context = {"default_mode": "light"}
html_show_sourcelink = False


# ---------------------------------------------------------------------------
# The CLI page: argparse help texts are plain text (what ``--help`` prints),
# not reStructuredText, so sphinx-argparse gets them as text paragraphs.  A
# help such as "force limit |F| [N]" would otherwise read as a substitution.

import sphinxarg.ext  # noqa: E402
from docutils import nodes  # noqa: E402

_render_list = sphinxarg.ext.render_list


def _render_plain(items, markdown_help, settings=None):
    out = []
    for item in items:
        if isinstance(item, str):
            out += [nodes.paragraph(text=p.strip()) for p in item.split("\n\n") if p.strip()]
        else:
            out += _render_list([item], markdown_help, settings)
    return out


sphinxarg.ext.render_list = _render_plain


# ---------------------------------------------------------------------------
# Re-exported names: a reference to ``gantrylab.simulate`` or
# ``gantrylab.fast.simulate_batch`` links to the page of the module that
# defines the object (the API pages document every object there once).

def _resolve_alias(app, env, node, contnode):
    import importlib

    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.startswith("gantrylab."):
        return None
    modname, _, attr = target.rpartition(".")
    try:
        obj = getattr(importlib.import_module(modname), attr)
    except (ImportError, AttributeError):
        return None
    domain = env.get_domain("py")
    names = []
    if getattr(obj, "__module__", None) and getattr(obj, "__qualname__", None):
        names.append(f"{obj.__module__}.{obj.__qualname__}")
    names += [name for name in domain.objects if name.endswith("." + attr) and name != target]
    for name in names:
        if name not in domain.objects:
            continue
        mod, _, a = name.rpartition(".")
        try:
            if getattr(importlib.import_module(mod), a) is not obj:
                continue
        except (ImportError, AttributeError):
            continue
        new = node.deepcopy()
        new["reftarget"] = name
        return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], name, new, contnode)
    return None


def setup(app):
    app.connect("missing-reference", _resolve_alias)
