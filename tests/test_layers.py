"""The package's layers point down only: a parse of every import of every module.

Each module belongs to a layer; it may import its own layer and the layers
before it in :data:`LAYERS`, never one after it, also not inside a function.
``plotting`` takes results and labels as arguments and imports nothing after
``sim``.  Deprecated alias modules (they call ``gantrylab._moved.warn_moved``)
are outside the layers: they hold only imports, and nothing imports them.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import gantrylab

ROOT = Path(gantrylab.__file__).parent

#: The layers in order, each with the module prefixes it holds.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    (
        "base",
        (
            "gantrylab._version",
            "gantrylab._moved",
            "gantrylab.errors",
            "gantrylab._checks",
            "gantrylab.io",
            "gantrylab._procs",
            "gantrylab.params",
        ),
    ),
    ("model", ("gantrylab.model",)),
    ("control", ("gantrylab.control",)),
    ("sim", ("gantrylab.sim",)),
    ("fast", ("gantrylab.fast",)),
    ("studies", ("gantrylab.studies",)),
    ("plotting", ("gantrylab.plotting",)),
    # adapters to users' own tools (Gymnasium, python-control, FMI): they may use every layer below the app
    ("interop", ("gantrylab.interop", "gantrylab.gym")),
    ("app", ("gantrylab.app", "gantrylab.__main__", "gantrylab.sweep.__main__")),
]
#: Layers a layer may import beyond the rule "itself and those before it" allows, as a narrower set.
ONLY = {"plotting": ("base", "model", "control", "sim", "plotting")}
RANK = {name: i for i, (name, _) in enumerate(LAYERS)}
#: The package's front (``gantrylab/__init__.py``) re-exports the layers up to this one.
FRONT = "sim"
#: Modules that may execute code they generated themselves (the model's numeric functions, the kernels),
#: and give that code its builtins.
EXECUTES_GENERATED_CODE = {"gantrylab.model.codegen", "gantrylab.fast.cache"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def all_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


MODULES = all_modules()


def layer_of(module: str) -> str | None:
    best = None
    for name, prefixes in LAYERS:
        for pre in prefixes:
            if module == pre or module.startswith(pre + "."):
                if best is None or len(pre) > len(best[1]):
                    best = (name, pre)
    return best[0] if best else None


def imports_of(path: Path) -> list[tuple[int, str]]:
    """Every gantrylab module ``path`` imports, anywhere in it (line, module)."""
    mod = module_name(path)
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:  # "from gantrylab.model import paper" imports the module gantrylab.model.paper
                sub = f"{target}.{a.name}"
                found.append((node.lineno, sub if sub in MODULES else target))
    return [(line, m) for line, m in found if m == "gantrylab" or m.startswith("gantrylab.")]


def is_alias(path: Path) -> bool:
    """A deprecated alias: a module-level call of ``warn_moved``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return any(
        isinstance(n, ast.Expr) and isinstance(n.value, ast.Call) and getattr(n.value.func, "id", None) == "warn_moved"
        for n in tree.body
    )


ALIASES = {m for m, p in MODULES.items() if is_alias(p)}


def upward_imports(modules: dict[str, Path]) -> list[str]:
    """Every import that breaks the layer rule, as ``module:line -> target (why)``."""
    bad = []
    for mod, path in modules.items():
        if mod in ALIASES:
            continue
        layer = FRONT if mod == "gantrylab" else layer_of(mod)
        if layer is None:
            bad.append(f"{mod}: in no layer")
            continue
        for line, target in imports_of(path):
            if target == "gantrylab":
                bad.append(f"{mod}:{line} -> gantrylab (the package's front: import from the module itself)")
                continue
            if target in ALIASES:
                bad.append(f"{mod}:{line} -> {target} (a deprecated alias)")
                continue
            tl = layer_of(target)
            if tl is None:
                bad.append(f"{mod}:{line} -> {target} (in no layer)")
            elif tl not in ONLY.get(layer, [n for n, _ in LAYERS[: RANK[layer] + 1]]):
                bad.append(f"{mod}:{line} -> {target} ({layer} may not import {tl})")
    return bad


def test_every_module_is_in_a_layer_or_an_alias():
    loose = [m for m in MODULES if m not in ALIASES and m != "gantrylab" and layer_of(m) is None]
    assert not loose, loose


def test_imports_point_down():
    assert upward_imports(MODULES) == []


def test_an_upward_import_is_caught(tmp_path, monkeypatch):
    """The check fails on an upward import, also one hidden inside a function."""
    probe = ROOT / "model" / "numeric.py"
    text = probe.read_text(encoding="utf-8") + "\n\ndef _probe():\n    from gantrylab.sim import simulate\n"
    fake = tmp_path / "gantrylab" / "model" / "numeric.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(text, encoding="utf-8")
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path / "gantrylab")
    bad = upward_imports({"gantrylab.model.numeric": fake})
    assert any(b.startswith("gantrylab.model.numeric:") and "(model may not import sim)" in b for b in bad), bad


def test_plotting_imports_nothing_after_sim():
    for mod, path in MODULES.items():
        if layer_of(mod) == "plotting":
            for line, target in imports_of(path):
                assert layer_of(target) in ONLY["plotting"], f"{mod}:{line} -> {target}"


@pytest.mark.parametrize("mod", sorted(ALIASES))
def test_aliases_hold_only_imports(mod):
    tree = ast.parse(MODULES[mod].read_text(encoding="utf-8"))
    for node in tree.body:
        ok = (
            isinstance(node, (ast.Import, ast.ImportFrom))
            or isinstance(node, ast.Expr)
            and isinstance(node.value, (ast.Constant, ast.Call))
            or isinstance(node, ast.Assign)
            and [getattr(t, "id", None) for t in node.targets] == ["__all__"]
        )
        assert ok, f"{mod}:{node.lineno}: an alias module holds only imports, warn_moved() and __all__"


def dynamic_imports(mod: str, path: Path) -> list[str]:
    """Every mention of a dynamic import (also one not called at once) or of exec/eval, as ``module:line: name``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        name = node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else None
        if name in ("import_module", "find_spec"):
            found.append(f"{mod}:{node.lineno}: {name}")
        elif name in ("__import__", "exec", "eval", "spec_from_file_location") and mod not in EXECUTES_GENERATED_CODE:
            found.append(f"{mod}:{node.lineno}: {name}")
    return found


def test_no_dynamic_import_of_gantrylab_modules():
    assert [f for mod, path in MODULES.items() for f in dynamic_imports(mod, path)] == []


def test_a_hidden_dynamic_import_is_caught(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import importlib\nim = importlib.import_module\n\ndef f():\n    return im('gantrylab.app')\n")
    assert dynamic_imports("gantrylab.sim.probe", probe) == ["gantrylab.sim.probe:2: import_module"]


def test_the_package_front_imports_nothing_after_sim(tmp_path, monkeypatch):
    front = (ROOT / "__init__.py").read_text(encoding="utf-8")
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path / "gantrylab")
    fake = tmp_path / "gantrylab" / "__init__.py"
    fake.parent.mkdir()
    fake.write_text(front + "\nfrom gantrylab.app.cli import main\n")
    bad = upward_imports({"gantrylab": fake})
    assert any("(sim may not import app)" in b for b in bad), bad
