"""Where the generated kernels live, and how a second process finds them without sympy.

The generated source of a configuration is written once to
``<cache dir>/kernels_<config>_<key>.py`` and numba caches its compiled
machine code beside it (``__pycache__``), so a later process neither derives
the equations nor compiles them again.  The key hashes everything the source
depends on: the text of the modules that derive the equations and print the
kernel, the versions of sympy, scipy, numba and numpy, and the configuration;
a change of any of them gives a new file, never a stale kernel.

The cache folder is ``$GANTRYLAB_CACHE_DIR/fast`` if that variable is set,
else ``$XDG_CACHE_HOME/gantrylab/fast`` (default ``~/.cache/gantrylab/fast``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from gantrylab import _checks
from gantrylab.errors import OutputError
from gantrylab.io import atomic_path

__all__ = ["cache_dir", "kernel_key", "load_kernels", "CONFIGS"]

#: Configurations the kernel is generated for.
CONFIGS = ("forced", "full")

_LOADED: dict[str, ModuleType] = {}


def cache_dir() -> Path:
    """The folder of generated kernels (see the module docstring)."""
    root = os.environ.get("GANTRYLAB_CACHE_DIR")
    if root:
        return Path(root) / "fast"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "gantrylab" / "fast"


def kernel_key(config: str) -> str:
    """Hash of every input of the generated source of ``config`` (no sympy needed)."""
    import numba
    import numpy
    import scipy
    import sympy

    here = Path(__file__).resolve().parent
    pkg = here.parent
    h = hashlib.sha256()
    for f in (here / "codegen.py", pkg / "model" / "crane.py", pkg / "model" / "lagrange.py", pkg / "params.py"):
        h.update(f.read_bytes())
    h.update(f"{config}|{sympy.__version__}|{scipy.__version__}|{numba.__version__}|{numpy.__version__}".encode())
    return h.hexdigest()[:16]


def _write_atomic(path: Path, text: str) -> None:
    try:
        with atomic_path(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OutputError as exc:
        raise OutputError(f"kernel cache: {exc}; set GANTRYLAB_CACHE_DIR to a writable folder") from None


def load_kernels(config: str = "forced") -> ModuleType:
    """The compiled kernels of a configuration, generating the source on first use.

    Parameters
    ----------
    config : {"forced", "full"}
        ``forced``: no spring (the paper's Section 5); ``full``: with the spring.

    Returns
    -------
    module
        With ``run_dop853`` and ``run_rk4`` (numba functions, compiled on first
        call and cached on disk).

    Raises
    ------
    OptionError
        On an unknown configuration.
    OutputError
        If the cache folder cannot be written.
    """
    _checks.choice("config", config, CONFIGS)
    if config in _LOADED:
        return _LOADED[config]
    key = kernel_key(config)
    path = cache_dir() / f"kernels_{config}_{key}.py"
    if not path.exists():
        from gantrylab.fast.codegen import kernel_source

        _write_atomic(path, kernel_source(config))
    name = f"_gantrylab_fast_{config}_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _LOADED[config] = module
    return module
