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

import gantrylab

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
    "navbar_align": "left",
    "header_links_before_dropdown": 4,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_context = {"default_mode": "light"}
html_show_sourcelink = False
# pages without sub-pages have no section navigation: no left sidebar there
html_sidebars = {page: [] for page in ("index", "getting-started", "cli", "performance", "development", "changelog")}


# ---------------------------------------------------------------------------
# The CLI page: argparse help texts are plain text (what ``--help`` prints),
# not reStructuredText.  Their markup characters are escaped before
# sphinx-argparse parses them, so "force limit |F| [N]" reads as written
# instead of as a substitution.

import re

import sphinxarg.ext

_parse_parser = sphinxarg.ext.parse_parser
_TEXT_KEYS = ("help", "description", "epilog", "usage_help")


def _escape(text):
    return re.sub(r"([\\`*|_\[\]])", r"\\\1", text) if isinstance(text, str) else text


def _escaped(data):
    if isinstance(data, dict):
        return {k: (_escape(v) if k in _TEXT_KEYS else _escaped(v)) for k, v in data.items()}
    if isinstance(data, list):
        return [_escaped(v) for v in data]
    return data


def _parse_parser_plain(*args, **kwargs):
    return _escaped(_parse_parser(*args, **kwargs))


sphinxarg.ext.parse_parser = _parse_parser_plain


# ---------------------------------------------------------------------------
# numpydoc renders every docstring through its template, and builds a new
# template environment (and compiles the template) for each of the ~2,000
# objects.  The compiled template depends on the builder only: it is made
# once per builder here (installed by setup() below), and numpydoc's own
# rendering is otherwise unchanged.

import functools

import numpydoc.docscrape_sphinx as _npd_sphinx
import numpydoc.numpydoc as _npd


@functools.cache
def _numpydoc_template(builder):
    dirs = [os.path.join(os.path.dirname(_npd_sphinx.__file__), "templates")]
    if builder is not None:
        loader = _npd_sphinx.BuiltinTemplateLoader()
        loader.init(builder, dirs=dirs)
    else:
        loader = _npd_sphinx.FileSystemLoader(dirs)
    return _npd_sphinx.SandboxedEnvironment(loader=loader).get_template("numpydoc_docstring.rst")


def _get_doc_object(obj, what=None, doc=None, config=None, builder=None):
    config = {} if config is None else config
    config["template"] = _numpydoc_template(builder)
    return _npd_sphinx.get_doc_object_orig(
        obj,
        what=what,
        doc=doc,
        config=config,
        class_doc=_npd_sphinx.SphinxClassDoc,
        func_doc=_npd_sphinx.SphinxFunctionDoc,
        obj_doc=_npd_sphinx.SphinxObjDoc,
    )




# ---------------------------------------------------------------------------
# Re-exported names: a reference to ``gantrylab.simulate`` or
# ``gantrylab.fast.simulate_batch`` links to the page of the module that
# defines the object (the API pages document every object there once).


def _resolve_alias(app, env, node, contnode):
    import importlib

    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.startswith("gantrylab.") and (node.get("py:module") or "").startswith("gantrylab"):
        target = f"{node['py:module']}.{target}"  # a name relative to the current module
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


# ---------------------------------------------------------------------------
# Sphinx's "fuzzy" search for a Python name that is not found in the current
# module (every type in a numpydoc Parameters section takes it: float, str,
# ndarray, ...) tests every documented object's name for the suffix ".name",
# ~10,000 times a build.  The objects are indexed here by the last part of
# their name, in the domain's order, so that only those that can end with
# ".name" are tested; the matches, and their order, are Sphinx's.

from sphinx.domains.python import PythonDomain

_find_obj = PythonDomain.find_obj
_SUFFIX_INDEX = {}  # id(domain) -> (number of objects, {last part of a name: [names, in order]})


def _by_last_part(domain):
    held = _SUFFIX_INDEX.get(id(domain))
    if held is None or held[0] != len(domain.objects):
        index = {}
        for oname in domain.objects:
            index.setdefault(oname.rpartition(".")[2], []).append(oname)
        held = _SUFFIX_INDEX[id(domain)] = (len(domain.objects), index)
    return held[1]


def _find_obj_indexed(self, env, modname, classname, name, type, searchmode=0):
    if searchmode != 1:
        return _find_obj(self, env, modname, classname, name, type, searchmode)
    name = name.removesuffix("()")
    if not name:
        return []
    objtypes = list(self.object_types) if type is None else self.objtypes_for_role(type)
    if objtypes is None:
        return []
    candidates = []
    if modname and classname:
        candidates.append(f"{modname}.{classname}.{name}")
    if modname:
        candidates.append(f"{modname}.{name}")
    candidates.append(name)
    for full in candidates:  # the exact names first, as Sphinx tries them
        if full in self.objects and self.objects[full].objtype in objtypes:
            return [(full, self.objects[full])]
    searchname = f".{name}"
    return [
        (oname, self.objects[oname])
        for oname in _by_last_part(self).get(name.rpartition(".")[2], ())
        if oname.endswith(searchname) and self.objects[oname].objtype in objtypes
    ]


def _forget_index(app, env):
    _SUFFIX_INDEX.clear()


def setup(app):
    app.connect("missing-reference", _resolve_alias)
    app.connect("env-updated", _forget_index)
    _npd.get_doc_object = _get_doc_object  # after numpydoc's own setup, which sets it
    PythonDomain.find_obj = _find_obj_indexed
