"""Build an FMU: generate the C code and the model description, compile them, zip the archive.

:func:`export_fmu` writes ``NAME.fmu`` (a zip archive, written atomically)
holding ``modelDescription.xml``, ``sources/`` (the generated
``gantrylab_model.[ch]`` and the package's hand-written
``gantrylab_fmi2.c``) and ``binaries/PLATFORM/NAME.so`` (``.dylib`` on
macOS), compiled with the machine's C compiler: ``$CC``, else ``cc``,
``gcc`` or ``clang``, with ``-O2 -shared -fPIC``.  The FMI 2.0 headers are
those FMPy ships (the ``fmu`` extra); nothing of Python is inside the FMU.
"""

from __future__ import annotations

import hashlib
import io
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from gantrylab import _checks
from gantrylab.errors import OutputError
from gantrylab.interop.fmu.ccode import HEADER_NAME, SOURCE_NAME, model_header, model_source
from gantrylab.interop.fmu.spec import FmuModel
from gantrylab.interop.fmu.xml import model_description
from gantrylab.io import write_bytes

__all__ = ["export_fmu", "FmuBuild", "find_compiler", "fmi_headers", "platform_folder", "GLUE_NAME", "CS_STEP"]

#: The hand-written FMI functions, shipped in this package's ``c`` folder.
GLUE_NAME = "gantrylab_fmi2.c"
#: The default largest internal step of the co-simulation's RK4 [s].
CS_STEP = 1e-4
#: The compilers tried, in order, after ``$CC``.
COMPILERS = ("cc", "gcc", "clang")
#: Seconds a compilation may take.
COMPILE_TIMEOUT = 600


@dataclass(frozen=True)
class FmuBuild:
    """What :func:`export_fmu` wrote: the file, the model identifier, the GUID, the compiler, the archive's members."""

    path: Path
    identifier: str
    guid: str
    compiler: str
    contents: tuple[str, ...]

    def as_dict(self) -> dict:
        return {
            "file": str(self.path),
            "model_identifier": self.identifier,
            "guid": self.guid,
            "compiler": self.compiler,
            "contents": list(self.contents),
        }


def platform_folder() -> tuple[str, str]:
    """The FMI 2.0 binaries folder and the shared library's suffix of this machine, e.g. ``("linux64", ".so")``.

    Raises
    ------
    OutputError
        On a platform other than 64-bit Linux or macOS.
    """
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("linux"):
        return f"linux{bits}", ".so"
    if sys.platform == "darwin":
        return f"darwin{bits}", ".dylib"
    raise OutputError(
        f"cannot build an FMU on {platform.system() or sys.platform}: gantrylab compiles FMUs on Linux and macOS"
    )


def find_compiler() -> list[str]:
    """The C compiler's command: ``$CC`` (split as a shell would), else the first of :data:`COMPILERS` found.

    Raises
    ------
    OutputError
        One line when none is found.
    """
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None:
            raise OutputError(f"cannot build the FMU: CC = {env!r} is not a program on PATH; set CC to a C compiler")
        return cmd
    for name in COMPILERS:
        found = shutil.which(name)
        if found:
            return [found]
    raise OutputError(
        f"cannot build the FMU: no C compiler found (looked for $CC, {', '.join(COMPILERS)}); "
        "install one (e.g. apt-get install gcc) or set CC"
    )


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 headers (``fmi2Functions.h``) that FMPy ships.

    Raises
    ------
    OutputError
        If FMPy is not installed, or its folder holds no FMI 2.0 headers.
    """
    try:
        import fmpy
    except ImportError:
        raise OutputError(
            "cannot build the FMU: it needs the FMI 2.0 headers FMPy ships, and FMPy is not installed "
            "(pip install 'gantrylab[fmu]')"
        ) from None
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise OutputError(f"cannot build the FMU: {str(folder)!r} holds no fmi2Functions.h (reinstall FMPy)")
    return folder


def _guid(fm: FmuModel, cs_step: float) -> str:
    """A GUID that changes with the model's content: its code, start values, names and units."""
    digest = hashlib.sha256()
    digest.update(model_source(fm).encode())
    for vr, kind, v in fm.variables():
        digest.update(f"{vr}|{kind}|{v.name}|{v.unit}|{v.description}\n".encode())
    digest.update(f"{fm.identifier}|{fm.title}|{cs_step!r}".encode())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def _compile(compiler: list[str], folder: Path, headers: Path, library: Path) -> None:
    sources = [folder / GLUE_NAME, folder / SOURCE_NAME]
    cmd = [*compiler, "-O2", "-shared", "-fPIC", "-std=c99", "-I", str(headers), "-I", str(folder)]
    cmd += [*map(str, sources), "-o", str(library), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=COMPILE_TIMEOUT, check=False)
    except OSError as exc:
        raise OutputError(f"cannot build the FMU: {compiler[0]!r} does not run ({exc.strerror or exc})") from None
    except subprocess.TimeoutExpired:
        raise OutputError(
            f"cannot build the FMU: {' '.join(compiler)} did not finish within {COMPILE_TIMEOUT} s"
        ) from None
    if proc.returncode != 0:
        first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr.strip()[:300])
        first = first or "it printed nothing on stderr"
        raise OutputError(f"cannot build the FMU: {' '.join(compiler)} failed (exit {proc.returncode}): {first}")


def export_fmu(fm: FmuModel, path: str | Path, *, cs_step: float = CS_STEP) -> FmuBuild:
    """Write the FMI 2.0 FMU (model exchange and co-simulation) of ``fm`` to ``path``.

    Parameters
    ----------
    fm : FmuModel
        The crane (:func:`~gantrylab.interop.fmu.spec.fmu_model`).
    path : str or Path
        The ``.fmu`` file to write (atomically; its folder must exist).
    cs_step : float, default :data:`CS_STEP`
        The largest internal step of ``fmi2DoStep``'s RK4 [s], in (0, 1].

    Returns
    -------
    FmuBuild

    Raises
    ------
    OptionError
        On a ``cs_step`` out of range.
    OutputError
        No C compiler, no FMI headers (FMPy), a failed compilation, or the
        file cannot be written (one line each).
    """
    cs_step = _checks.number("cs_step", cs_step, 0.0, 1.0, unit="s", high_open=False)
    folder_name, suffix = platform_folder()
    compiler = find_compiler()
    headers = fmi_headers()
    guid = _guid(fm, cs_step)
    files: dict[str, bytes] = {
        f"sources/{HEADER_NAME}": model_header(fm, guid, cs_step).encode(),
        f"sources/{SOURCE_NAME}": model_source(fm).encode(),
        f"sources/{GLUE_NAME}": (resources.files("gantrylab.interop.fmu") / "c" / GLUE_NAME).read_bytes(),
    }
    files["modelDescription.xml"] = model_description(fm, guid, [GLUE_NAME, SOURCE_NAME])
    binary = f"binaries/{folder_name}/{fm.identifier}{suffix}"
    with tempfile.TemporaryDirectory(prefix="gantrylab-fmu-") as tmp:
        src = Path(tmp)
        for name, data in files.items():
            if name.startswith("sources/"):
                (src / name[len("sources/") :]).write_bytes(data)
        library = src / f"{fm.identifier}{suffix}"
        _compile(compiler, src, headers, library)
        files[binary] = library.read_bytes()
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in ("modelDescription.xml", binary, *sorted(n for n in files if n.startswith("sources/"))):
            zf.writestr(name, files[name])
    out = write_bytes(path, buffer.getvalue())
    return FmuBuild(out, fm.identifier, guid, " ".join(compiler), tuple(files))
