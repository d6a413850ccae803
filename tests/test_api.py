"""Meta-tests of the public API (after python-control): documented, strict, light to import."""

import inspect
import subprocess
import sys

import pytest

import gantrylab


def public_callables():
    for name in gantrylab.__all__:
        obj = getattr(gantrylab, name)
        if inspect.isfunction(obj) or inspect.isclass(obj) and not issubclass(obj, Exception):
            yield name, obj


@pytest.mark.parametrize("name,obj", list(public_callables()), ids=lambda v: v if isinstance(v, str) else "")
def test_documented(name, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    target = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and obj.__init__ is object.__init__:
        return
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return
    params = [
        p
        for p in sig.parameters.values()
        if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    for p in params:
        assert f"{p.name} :" in doc or f"{p.name}," in doc or f", {p.name} :" in doc, (
            f"{name}: parameter {p.name!r} is not documented"
        )


def test_unknown_keywords_rejected(free_model):
    with pytest.raises(TypeError):
        gantrylab.simulate(free_model, (0, 1), free_model.state(), rtoll=1e-9)
    with pytest.raises(TypeError):
        gantrylab.crane_model(free_model.params, configuration="free")
    with pytest.raises(TypeError):
        gantrylab.CraneParams(**free_model.params.as_dict(), mass=1.0)


def test_import_does_not_import_matplotlib():
    code = "import sys, gantrylab; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _public_methods():
    from gantrylab.control.base import Controller
    from gantrylab.control.law import TwoLoopGains
    from gantrylab.control.path import TanhPath
    from gantrylab.control.pid import PID

    for cls in (
        gantrylab.NumericModel,
        gantrylab.SimResult,
        gantrylab.CraneParams,
        PID,
        TwoLoopGains,
        TanhPath,
        Controller,
    ):
        for name, fn in inspect.getmembers(cls, inspect.isfunction):
            if not name.startswith("_") and fn.__qualname__.startswith(cls.__name__):
                yield f"{cls.__name__}.{name}", fn


@pytest.mark.parametrize("name,fn", list(_public_methods()), ids=lambda v: v if isinstance(v, str) else "")
def test_methods_documented(name, fn):
    """Every parameter of every public method is named in its docstring (numpydoc style)."""
    doc = inspect.getdoc(fn) or ""
    assert doc, f"{name} has no docstring"
    for p in inspect.signature(fn).parameters.values():
        if p.name in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        assert f"{p.name} :" in doc or f"{p.name}," in doc or f", {p.name}" in doc, (
            f"{name}: parameter {p.name!r} is not documented"
        )
