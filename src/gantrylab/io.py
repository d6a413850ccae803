"""Atomic file output: every file and output folder gantrylab writes goes through here.

A file is written to a temporary file in its target's folder
(``.NAME.XXXXXXXX.tmp.EXT``), given the usual mode, flushed to disk and renamed
onto its name (``os.replace``), so a file under its final name is always
complete and a previous version stays intact when writing fails.  A process
killed mid-write leaves only a temporary file, which :data:`TEMP_NAME` matches.

An output folder is created by :func:`make_folder`, which names the folder and
the reason in one line when it cannot be (a read-only parent, a file in the
way, a dangling symbolic link).  A folder built whole before it takes its
name (``gantrylab reproduce``) is built in :func:`build_folder` beside it, under
a lock its process holds, and takes its name with :func:`swap_build`;
:func:`remove_stale_builds` deletes those whose lock nobody holds any more.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: builds are told live by their pid alone
    fcntl = None

from gantrylab._procs import pid_alive
from gantrylab.errors import ConfigFileError, OutputError

__all__ = [
    "check_folder",
    "make_folder",
    "build_folder",
    "swap_build",
    "release_build",
    "remove_stale_builds",
    "BUILD_NAME",
    "LOCK_NAME",
    "atomic_path",
    "write_bytes",
    "write_text",
    "write_json",
    "json_text",
    "finite_json",
    "note_key",
    "sidecar_path",
    "write_sidecar",
    "read_sidecar",
    "write_csv",
    "write_table",
    "table_text",
    "FILE_MODE",
    "TEMP_NAME",
]

_UMASK = os.umask(0)
os.umask(_UMASK)
#: Mode of a finished output file: what ``open(path, "w")`` gives (mkstemp makes its file 0600).
FILE_MODE = 0o666 & ~_UMASK
#: The name of a temporary file :func:`atomic_path` makes (group ``target``: the file it is for).
TEMP_NAME = re.compile(r"^\.(?P<target>.+)\.[A-Za-z0-9_]+\.tmp(\.[A-Za-z0-9]+)?$")
#: The name of a folder built beside its target (:func:`build_folder`: ``partial``; the previous
#: version while the new one takes its place: ``old``), with the token of the build: the pid of the
#: process that owns it, and a number when another process with that pid has a build there too.
BUILD_NAME = re.compile(r"^\.(?P<target>.+)\.(?P<kind>partial|old)-(?P<token>(?P<pid>[0-9]+)(?:-[0-9]+)?)$")
#: The lock file of a build (:func:`build_folder`): held, with ``flock``, while the build is live.
LOCK_NAME = re.compile(r"^\.(?P<target>.+)\.lock-(?P<token>(?P<pid>[0-9]+)(?:-[0-9]+)?)$")


def _label(path: Path, option: str | None) -> str:
    return f"cannot write in {option} {str(path)!r}" if option else f"cannot write in the folder {str(path)!r}"


def _obstacle(path: Path, label: str) -> None:
    """Raise if a dangling symbolic link or a file stands where ``path`` or one of its parents goes."""
    for p in (path, *path.parents):
        if p.is_symlink() and not p.exists():
            try:
                target = os.readlink(p)
            except OSError:  # pragma: no cover - removed meanwhile
                target = "?"
            which = "it" if p == path else repr(str(p))
            raise OutputError(
                f"{label}: {which} is a dangling symbolic link (to {target!r}, which does not exist); "
                "remove the link or create its target"
            )
    for p in (path, *path.parents):
        if p.exists() and not p.is_dir():
            which = "it" if p == path else repr(str(p))
            raise OutputError(f"{label}: {which} is a file, not a folder")


def check_folder(path: str | Path, *, option: str | None = "--out") -> Path:
    """Check, without creating anything, that :func:`make_folder` can make ``path`` and files can go in it.

    Parameters
    ----------
    path : str or Path
        The folder.
    option : str, optional
        As :func:`make_folder`.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        What :func:`make_folder` would raise, and if ``path`` (or the
        nearest of its parents that exists) is not writable by this user.
    """
    path = Path(path)
    label = _label(path, option)
    try:
        _obstacle(path, label)
        nearest = next((p for p in (path, *path.parents) if p.exists()), None)
    except OutputError:  # an OSError too, already naming the folder
        raise
    except OSError as exc:  # a name too long, a loop of links, ...
        raise OutputError(f"{label}: {exc.strerror or exc}") from None
    if nearest is not None and not os.access(nearest, os.W_OK | os.X_OK):
        which = "it is not writable" if nearest == path else f"{str(nearest)!r} is not writable"
        raise OutputError(f"{label}: {which} (permission denied)")
    return path


def make_folder(path: str | Path, *, option: str | None = "--out") -> Path:
    """Create the folder ``path`` and its parents unless it exists; return it.

    Parameters
    ----------
    path : str or Path
        The folder.
    option : str, optional
        The option that named it, for the message (default ``"--out"``;
        ``None``: "the folder ...").

    Returns
    -------
    Path
        ``path``, an existing folder.

    Raises
    ------
    OutputError
        One line naming the folder and the reason: it or one of its parents is
        a dangling symbolic link (with its target), or a file, or a parent
        cannot be written (with the parent), or another ``OSError``.
    """
    path = Path(path)
    label = _label(path, option)
    _obstacle(path, label)
    if path.is_dir():
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parent = next((p for p in path.parents if p.exists()), None)
        if isinstance(exc, PermissionError) and parent is not None:
            raise OutputError(
                f"{label}: cannot create it, {str(parent)!r} is not writable ({exc.strerror or exc})"
            ) from None
        raise OutputError(f"{label}: cannot create it ({exc.strerror or exc})") from None
    return path


def _lock_path(target: Path, token: str) -> Path:
    return target.with_name(f".{target.name}.lock-{token}")


def _take_lock(lock: Path, *, create: bool) -> tuple[int | None, str]:
    """Try to take an exclusive ``flock`` on ``lock``: ``(descriptor, "taken")``, or ``(None, why)``.

    ``why`` is ``"held"`` (another open description holds it: its owner lives), ``"gone"`` (the
    file is missing, or the name no longer leads to the file locked: another process removed or
    replaced it meanwhile), ``"unsupported"`` (the file system has no such locks) or ``"open"``
    (the file cannot be opened or created).
    """
    flags = os.O_RDWR | getattr(os, "O_CLOEXEC", 0) | (os.O_CREAT if create else 0)
    try:
        fd = os.open(lock, flags, 0o600)
    except FileNotFoundError:
        return None, "gone" if not create else "open"
    except OSError:
        return None, "open"
    why = "taken"
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        why = "held"
    except OSError:  # ENOLCK, EOPNOTSUPP, EBADF: no flock here
        why = "unsupported"
    if why == "taken":
        try:
            if os.fstat(fd).st_ino != os.stat(lock, follow_symlinks=False).st_ino:
                why = "gone"
        except OSError:
            why = "gone"
    if why != "taken":
        os.close(fd)
        return None, why
    return fd, why


def _release(fd: int, lock: Path) -> None:
    """Drop a lock :func:`_take_lock` gave: its file first (still held, so nobody takes it by that name)."""
    with contextlib.suppress(OSError):
        lock.unlink()
    with contextlib.suppress(OSError):
        os.close(fd)


#: Build folders this process holds: the folder -> (the descriptor holding its lock, the lock file).
_HELD: dict[str, tuple[int, Path]] = {}


def build_folder(target: str | Path, *, option: str | None = "--out") -> Path:
    """A new, empty folder beside ``target`` to build it in: ``.NAME.partial-PID`` (see :data:`BUILD_NAME`).

    The parent of ``target`` is created if needed (:func:`make_folder`), and
    the stale build folders of ``target`` are removed first
    (:func:`remove_stale_builds`).  The build is live while this process holds an
    exclusive ``flock`` on the lock file ``.NAME.lock-PID`` beside it (the kernel
    drops the lock when the process dies, whatever kills it); when that name is
    held by another live process (one with the same pid in another container), the
    build is ``.NAME.partial-PID-2`` (then ``-3``, ...).  The caller ends the build
    with :func:`swap_build` (onto ``target``), or moves or removes the folder and
    then calls :func:`release_build`.

    Raises
    ------
    OutputError
        If the parent cannot be created or written (one line naming it).
    """
    target = Path(target)
    try:
        make_folder(target.parent, option=None)
    except OutputError as exc:
        if option is None:
            raise
        raise OutputError(f"{option} {str(target)!r}: {exc}") from None
    remove_stale_builds(target)
    pid = os.getpid()
    locks = fcntl is not None
    for n in range(1, 1000):
        token = str(pid) if n == 1 else f"{pid}-{n}"
        lock = _lock_path(target, token)
        fd = None
        if locks:
            fd, why = _take_lock(lock, create=True)
            if why == "unsupported":  # builds here are told live by their pid alone
                with contextlib.suppress(OSError):
                    lock.unlink()
                locks = False
            elif why == "open":
                raise OutputError(
                    f"{_label(target, option)}: cannot create the lock file {lock.name!r} in {str(target.parent)!r}"
                )
            elif fd is None:  # another process's build (the same pid in another pid namespace)
                continue
        _clear(target, token)  # what a dead owner of this name left (its lock is ours now)
        build = target.with_name(f".{target.name}.partial-{token}")
        try:
            build.mkdir()
        except OSError as exc:
            if fd is not None:
                _release(fd, lock)
            raise OutputError(
                f"{_label(target, option)}: cannot create {build.name!r} in {str(target.parent)!r} "
                f"({exc.strerror or exc})"
            ) from None
        if fd is not None:
            _HELD[str(build)] = (fd, lock)
        return build
    raise OutputError(f"{_label(target, option)}: 999 builds of it are live in {str(target.parent)!r}")


def release_build(build: str | Path) -> None:
    """End a build of :func:`build_folder` whose folder was moved or removed: drop its lock (and lock file)."""
    held = _HELD.pop(str(build), None)
    if held is not None:
        _release(*held)


def swap_build(build: str | Path, target: str | Path) -> None:
    """Put the finished ``build`` in place of ``target``, then drop its lock.

    An existing ``target`` is renamed aside to ``.NAME.old-TOKEN`` (the build's
    token), the build renamed onto ``target``, and only then the old version
    removed: a process killed between the two renames leaves the old version,
    which the next :func:`remove_stale_builds` puts back.

    Raises
    ------
    OSError
        If a rename fails (the old version is then back in place).
    """
    build, target = Path(build), Path(target)
    m = BUILD_NAME.match(build.name)
    token = m["token"] if m else str(os.getpid())
    old = None
    if os.path.lexists(target):
        old = target.with_name(f".{target.name}.old-{token}")
        if os.path.lexists(old):  # cannot be a live one: the token's lock is this build's
            _remove_tree(old)
        os.replace(target, old)
    try:
        os.replace(build, target)
    except OSError:
        if old is not None:
            os.replace(old, target)
        raise
    if old is not None:
        _remove_tree(old)
    release_build(build)


def _remove_tree(p: Path) -> None:
    import shutil

    if p.is_symlink() or not p.is_dir():
        with contextlib.suppress(OSError):
            p.unlink()
    else:
        shutil.rmtree(p, ignore_errors=True)


def _clear(target: Path, token: str) -> list[Path]:
    """Remove (or put back) the build folders of ``token``, whose owner is known dead; what was removed."""
    removed = []
    for kind in ("old", "partial"):  # the previous version first: it goes back if target is missing
        p = target.with_name(f".{target.name}.{kind}-{token}")
        if p.is_symlink() or not p.is_dir():
            continue
        if kind == "old" and not os.path.lexists(target):
            with contextlib.suppress(OSError):
                os.replace(p, target)
                continue
        _remove_tree(p)
        if not os.path.lexists(p):
            removed.append(p)
    return removed


def _legacy_live(token: str) -> bool:
    """Whether a build without a lock file is live: its pid is another process that is alive."""
    pid = int(token.split("-")[0])
    return pid != os.getpid() and pid_alive(pid)


def remove_stale_builds(target: str | Path) -> list[Path]:
    """Delete the build folders of ``target`` whose process has died; return what was removed.

    A build folder (``.NAME.partial-TOKEN``, or ``.NAME.old-TOKEN``: the previous
    version, moved aside while the new one took its place) is live while its
    owner holds the lock file ``.NAME.lock-TOKEN`` (:func:`build_folder`), and
    stale when that lock can be taken: the owner died, whatever its pid (a pid
    says nothing across containers, and a later process may have the dead one's,
    this one's included).  A build without a lock file (made by hand, or by a
    version without locks) is live while its pid is another live process.  A stale
    ``partial`` folder is deleted; a stale ``old`` one is put back as ``target``
    when ``target`` is missing (the process died between the two renames), and
    deleted otherwise.  The lock files of dead owners are deleted too.
    """
    target = Path(target)
    removed: list[Path] = []
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return removed
    tokens: dict[str, bool] = {}  # token -> has a lock file
    for p in sorted(entries):
        m = BUILD_NAME.match(p.name)
        if m and m["target"] == target.name and not p.is_symlink() and p.is_dir():
            tokens.setdefault(m["token"], False)
        m = LOCK_NAME.match(p.name)
        if m and m["target"] == target.name and not p.is_symlink():
            tokens[m["token"]] = True
    for token, locked in sorted(tokens.items()):
        lock = _lock_path(target, token)
        if not locked or fcntl is None:
            if not _legacy_live(token):
                removed += _clear(target, token)
            continue
        fd, why = _take_lock(lock, create=False)
        if why == "unsupported":
            if not _legacy_live(token):
                removed += _clear(target, token)
                with contextlib.suppress(OSError):
                    lock.unlink()
            continue
        if fd is None:  # its owner is alive (or the lock file just went: the next run sees)
            continue
        try:
            removed += _clear(target, token)
        finally:
            _release(fd, lock)
    return removed


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None, *, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success.

    Parameters
    ----------
    path : str or Path
        The target; its folder is created if needed.
    suffix : str, optional
        Extension of the temporary file (default: the target's, so that a
        writer that picks its format by extension picks the right one).
    fsync : bool, default True
        Flush the file and its folder to disk (durable across a power loss,
        not only across a killed process).

    Raises
    ------
    OutputError
        If the folder or the file cannot be written (names the path and why),
        also when the block itself fails to write (an ``OSError`` inside it: a
        full disk, a file-size limit, an I/O error).  The command then exits 2,
        as for a folder it cannot write: the output cannot go where it was asked
        to, and the user can free space or choose another ``--out``.

    Notes
    -----
    If the block raises, the temporary file is removed and ``path`` is left as
    it was.
    """
    target = Path(path)
    ext = suffix if suffix is not None else target.suffix
    make_folder(target.parent, option=None)
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=f".tmp{ext}")
    except OSError as exc:
        raise OutputError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        try:
            yield tmp_path
        except OutputError:
            raise
        except OSError as exc:  # the writer failed mid-file: ENOSPC, EFBIG, EIO
            raise OutputError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
        try:
            os.chmod(tmp_path, FILE_MODE)
            if fsync:
                fd = os.open(tmp_path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            os.replace(tmp_path, target)
        except OSError as exc:
            raise OutputError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
        if fsync:
            _fsync_dir(target.parent)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def write_bytes(path: str | Path, data: bytes, *, fsync: bool = True) -> Path:
    """Write bytes atomically and return the path.

    Parameters
    ----------
    path : str or Path
        The target.
    data : bytes
        The content.
    fsync : bool, default True
        As :func:`atomic_path`.
    """
    with atomic_path(path, fsync=fsync) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | Path, text: str, *, fsync: bool = True) -> Path:
    """Write text atomically (UTF-8) and return the path.

    Parameters
    ----------
    path : str or Path
        The target.
    text : str
        The content.
    fsync : bool, default True
        As :func:`atomic_path`.
    """
    return write_bytes(path, text.encode("utf-8"), fsync=fsync)


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


#: Unit suffixes a key of a JSON record may end in (``settling_time_s``): its note drops them.
_UNIT_SUFFIX = re.compile(r"_(s|m|deg|rad|rad_s|1_s|m_s|hz|N|J|N2s|percent)$")


def note_key(key: str) -> str:
    """The key of the note beside ``key`` in a JSON record: the key without its unit, plus ``_note``.

    Examples
    --------
    >>> note_key("settling_time_s"), note_key("relative_difference")
    ('settling_time_note', 'relative_difference_note')
    """
    return _UNIT_SUFFIX.sub("", key) + "_note"


def _not_finite(v) -> bool:
    return isinstance(v, (float, np.floating)) and not math.isfinite(float(v))


def finite_json(data: Any) -> Any:
    """``data`` with every NaN and infinity replaced by ``None`` and the reason beside it.

    A non-finite value of a dict's key ``k`` becomes ``None`` with a note
    ``note_key(k)`` (:func:`note_key`) beside it, unless the record already
    has one (the producer's own reason); a non-finite item of a list under
    ``k`` becomes ``None`` and the note names the items.  Numpy scalars and
    arrays, tuples and paths become their JSON counterparts.  Producers put
    their own reasons in (e.g. ``settling_time_note``: "never settles within
    the run"); this is the rule for any value that reaches a writer without one.

    Parameters
    ----------
    data : object
        A record (dicts, lists, numbers, strings, ``None``).

    Returns
    -------
    object
        The record, with only finite numbers: strict JSON.
    """

    def item(v):
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if isinstance(v, np.generic):
            v = v.item()
        return v

    def walk(v):
        v = item(v)
        if isinstance(v, dict):
            out = {}
            for k, w in v.items():
                w = item(w)
                note = None
                if _not_finite(w):
                    note = f"not a finite number ({float(w)!r})"
                elif isinstance(w, (list, tuple)) and any(_not_finite(item(x)) for x in w):
                    bad = [f"{i} ({float(item(x))!r})" for i, x in enumerate(w) if _not_finite(item(x))]
                    note = "not a finite number: item " + ", ".join(bad)
                out[k] = walk(w)
                nk = note_key(str(k))
                if note is not None and nk not in v:  # the producer's own reason, when it gave one, stays
                    out[nk] = note
            return out
        if isinstance(v, (list, tuple)):
            return [walk(w) for w in v]
        if _not_finite(v):
            return None
        return v

    return walk(data)


def json_text(data: Any) -> str:
    """Indented strict JSON of ``data`` (numpy numbers and arrays and paths converted), with a final newline.

    Every JSON gantrylab writes or prints is strict (RFC 8259: no ``NaN``,
    no ``Infinity``): a non-finite number becomes ``null`` with the reason
    beside it (:func:`finite_json`).

    Parameters
    ----------
    data : object
        Anything :func:`json.dumps` takes, plus numpy scalars, arrays and paths.
    """
    return json.dumps(finite_json(data), indent=2, default=_json_default, allow_nan=False) + "\n"


def write_json(path: str | Path, data: Any, *, fsync: bool = True) -> Path:
    """Write strict JSON atomically (indented, UTF-8) and return the path.

    Parameters
    ----------
    path : str or Path
        The target.
    data : object
        As :func:`json_text` (a non-finite number is written as ``null`` with its reason).
    fsync : bool, default True
        As :func:`atomic_path`.
    """
    return write_text(path, json_text(data), fsync=fsync)


def write_csv(path: str | Path, header: Sequence[str], columns: Sequence, *, fsync: bool = True) -> Path:
    """Write numeric columns as CSV atomically, every value to full precision (``%.17g``).

    Parameters
    ----------
    path : str or Path
        The target.
    header : sequence of str
        One name per column, with its unit, e.g. ``"theta [rad]"``.
    columns : sequence of array_like
        The columns, each of shape (N,).
    fsync : bool, default True
        As :func:`atomic_path`.

    Raises
    ------
    ValueError
        If the header and the columns differ in number, or the columns in length.
    """
    cols = [np.asarray(c, dtype=float).reshape(-1) for c in columns]
    if len(cols) != len(header) or len({c.size for c in cols}) > 1:
        raise ValueError(
            f"write_csv: {len(header)} header names for {len(cols)} columns of lengths {sorted({c.size for c in cols})}"
        )
    with atomic_path(path, fsync=fsync) as tmp:
        np.savetxt(tmp, np.column_stack(cols), delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return Path(path)


def table_text(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    """Rows of mixed values (text, numbers, flags, empty) as CSV text.

    Parameters
    ----------
    header : sequence of str
        Column names, with units.
    rows : sequence of sequences
        One value per column: ``None`` is an empty field, ``True``/``False``
        are ``true``/``false``, floats are written to full precision (``repr``).
    """
    import csv
    import io

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, (bool, np.bool_)):
            return "true" if v else "false"
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        return v

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(header))
    for row in rows:
        w.writerow([cell(v) for v in row])
    return buf.getvalue()


def write_table(path: str | Path, header: Sequence[str], rows: Sequence[Sequence], *, fsync: bool = True) -> Path:
    """Write :func:`table_text` of ``header`` and ``rows`` atomically and return the path.

    Parameters
    ----------
    path : str or Path
        The target.
    header : sequence of str
        Column names, with units.
    rows : sequence of sequences
        As :func:`table_text`.
    fsync : bool, default True
        As :func:`atomic_path`.
    """
    return write_text(path, table_text(header, rows), fsync=fsync)


def sidecar_path(path: str | Path, kind: str) -> Path:
    """The sidecar of a file: ``run.csv`` with ``kind="params"`` -> ``run.params.json`` beside it."""
    p = Path(path)
    return p.with_name(f"{p.stem}.{kind}.json")


def _sha256(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_sidecar(path: str | Path, kind: str, data: dict, *, fsync: bool = True) -> Path:
    """Write what describes a finished file as JSON beside it (:func:`sidecar_path`), atomically.

    The sidecar holds ``data`` with the file's name (``file``) and SHA-256
    (``sha256``), so that :func:`read_sidecar` tells a sidecar of this very
    file from one left by an earlier version of it.

    Parameters
    ----------
    path : str or Path
        The file described (already written).
    kind : str
        What the sidecar holds, part of its name (``"params"``).
    data : dict
        JSON-ready content.
    fsync : bool, default True
        As :func:`atomic_path`.

    Returns
    -------
    Path
        The sidecar.
    """
    target = Path(path)
    record = {"file": target.name, "sha256": _sha256(target), **data}
    return write_json(sidecar_path(target, kind), record, fsync=fsync)


def read_sidecar(path: str | Path, kind: str) -> dict | None:
    """The sidecar :func:`write_sidecar` wrote for ``path``, or None if there is none.

    Raises
    ------
    ConfigFileError
        If the sidecar is not JSON, or was written for another version of the
        file (its SHA-256 differs): one line naming both files.
    """
    target = Path(path)
    side = sidecar_path(target, kind)
    try:
        text = side.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigFileError(f"sidecar {str(side)!r} cannot be read: {exc}") from None
    try:
        record = json.loads(text)
    except ValueError as exc:
        raise ConfigFileError(f"sidecar {str(side)!r} is not valid JSON: {exc}") from None
    if not isinstance(record, dict) or not isinstance(record.get("sha256"), str):
        raise ConfigFileError(f"sidecar {str(side)!r} is not a gantrylab sidecar (no sha256)")
    try:
        digest = _sha256(target)
    except OSError as exc:
        raise ConfigFileError(f"{str(target)!r} cannot be read: {exc.strerror or exc}") from None
    if record["sha256"] != digest:
        raise ConfigFileError(
            f"sidecar {str(side)!r} was written for another version of {str(target)!r} (SHA-256 differs); "
            "remove it, or write the run again"
        )
    return record
