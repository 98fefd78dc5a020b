"""Safe outputs: a file or folder appears complete under its name, or not at all, and nothing
vesselfmu did not write is ever removed or overwritten unless the user says so (``force``).

Everything is first written to a temporary sibling in the destination's folder and then renamed
into place (a rename within one file system is atomic), so a failed or interrupted run leaves no
half-written FMU, ONNX file or report. Before any work starts, :func:`check_output` says whether
a destination may be written:

* the parent must be a writable folder; a file needs its kind's suffix (``.fmu``, ``.onnx``);
* an existing device, FIFO or socket is never written, whatever ``force`` says;
* an existing file is replaced only when it is a vesselfmu output of the same kind (its
  :attr:`OutputKind.is_ours` says so) or with ``force``;
* an existing folder is replaced only when it is empty or a vesselfmu output folder of the same
  kind (its manifest :data:`MANIFEST` names the kind and the entries we wrote); with ``force``
  we write into any folder. Entries of such a folder that the manifest does not list (a user's
  notes) are kept: only our own earlier entries are replaced or removed.

Commits and the removal of temporaries run with SIGINT and SIGTERM held back, so an
interruption cannot split one or leave a temporary behind.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import stat
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .base import ConfigurationError

MANIFEST = ".vesselfmu-output.json"
FORCE_HINT = "--force"


def _never(_path: Path) -> bool:
    return False


@dataclass(frozen=True)
class OutputKind:
    """What a command writes: ``label`` for messages; a file kind has the ``suffix`` its name
    must end in and ``is_ours(path)`` recognising an existing file of this kind written by
    vesselfmu; a folder kind has ``folder`` set to the kind its manifest records."""

    label: str
    suffix: str | None = None
    is_ours: Callable[[Path], bool] = _never
    folder: str | None = None


def _kind_of_existing(path: Path) -> str | None:
    """None for a regular file or folder; else what the existing entry is."""
    mode = os.stat(path).st_mode
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) or stat.S_ISDIR(mode) else "not a regular file"


def _writable_parent(path: Path) -> Path:
    parent = path.parent
    if not parent.exists():
        raise ConfigurationError(f"cannot write {path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise ConfigurationError(f"cannot write {path}: {parent} is a file, not a folder")
    try:  # the one reliable test (e.g. /proc, read-only mounts): create and remove a file
        handle, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=parent)
    except OSError as error:
        raise ConfigurationError(f"cannot write {path}: folder {parent} does not take new "
                                 f"files ({error.strerror or error})") from None
    os.close(handle)
    os.unlink(probe)
    return parent


def read_manifest(folder: Path) -> dict | None:
    """The manifest of a vesselfmu output folder ({"kind", "entries"}), or None."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (isinstance(manifest, dict) and isinstance(manifest.get("kind"), str)
            and isinstance(manifest.get("entries"), list)):
        return None
    return manifest


def _our_entries(folder: Path, kind: OutputKind) -> set[str] | None:
    """Names in ``folder`` that vesselfmu wrote as an output of ``kind`` (None: not ours)."""
    manifest = read_manifest(folder)
    if manifest is None or manifest["kind"] != kind.folder:
        return None
    return {str(name) for name in manifest["entries"]} | {MANIFEST}


def _listing(names) -> str:
    names = sorted(names)
    shown = ", ".join(names[:5])
    return shown + (f" and {len(names) - 5} more" if len(names) > 5 else "")


def check_output(path: str | os.PathLike, kind: OutputKind, force: bool = False) -> Path:
    """Raise :class:`ConfigurationError` unless ``path`` may be written as ``kind`` (see the
    module docstring); returns the path. Call it before any work starts."""
    path = Path(os.path.abspath(path))
    if not path.name or path.name in (".", ".."):
        raise ConfigurationError(f"cannot write {path}: give a file or folder name")
    if path.is_symlink() and not path.exists():
        raise ConfigurationError(f"cannot write {path}: it is a broken symbolic link")
    special = _kind_of_existing(path) if path.exists() else None
    if special:
        raise ConfigurationError(f"cannot write {path}: it is {special}; vesselfmu writes only "
                                 "regular files and folders")
    if kind.folder is None and path.is_dir():
        raise ConfigurationError(f"cannot write {path}: a folder of that name exists; give "
                                 f"a file name ending in {kind.suffix}")
    if kind.folder is not None and path.exists() and not path.is_dir():
        raise ConfigurationError(f"cannot write output folder {path}: a file of that name exists")
    if kind.suffix and path.suffix != kind.suffix:
        raise ConfigurationError(f"cannot write {path}: {kind.label} file names must end in "
                                 f"{kind.suffix}")
    _writable_parent(path)
    if not path.exists():
        return path
    if kind.folder is None:
        if not (force or kind.is_ours(path)):
            raise ConfigurationError(f"cannot write {path}: it exists and is not a vesselfmu "
                                     f"{kind.label}; choose another name or give {FORCE_HINT} "
                                     "to replace it")
        return path
    present = set(os.listdir(path))
    if present and _our_entries(path, kind) is None and not force:
        raise ConfigurationError(
            f"cannot write output folder {path}: it exists and is not a vesselfmu {kind.label} "
            f"(it holds {_listing(present)}); choose another folder or give {FORCE_HINT} to "
            "write into it (entries of other names are kept)")
    return path


@contextlib.contextmanager
def signals_held():
    """SIGINT and SIGTERM are held back (delivered on leaving) while a commit runs."""
    hold = threading.current_thread() is threading.main_thread()
    if hold:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        if hold:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _target(path: Path) -> Path:
    """Where to write: a symbolic link's target (the link stays), else the path itself."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike, kind: OutputKind, force: bool = False):
    """Yield a temporary path; on success it is renamed to ``path``, on failure removed."""
    path = check_output(path, kind, force)
    target = _target(path)
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial",
                                             dir=target.parent)
    except OSError as error:
        raise ConfigurationError(f"cannot write {path}: {error.strerror or error}") from None
    os.close(handle)
    try:
        yield Path(temporary)
        os.chmod(temporary, 0o644)
        with signals_held():
            check_output(path, kind, force)  # nothing else appeared there meanwhile
            os.replace(temporary, target)
    except BaseException:
        with signals_held(), contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise


def write_bytes(path: str | os.PathLike, data: bytes, kind: OutputKind,
                force: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_file`)."""
    with atomic_file(path, kind, force) as temporary:
        temporary.write_bytes(data)
    return Path(path)


def _remove(entry: Path) -> None:
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry)
    else:
        entry.unlink()


def _commit_folder(temporary: Path, target: Path, kind: OutputKind, force: bool) -> None:
    """Move the finished ``temporary`` folder to ``target`` (see the module docstring)."""
    if not target.exists():
        os.replace(temporary, target)
        return
    ours = _our_entries(target, kind) or set()
    present = set(os.listdir(target))
    foreign = present - ours
    if not foreign:  # a previous output of ours (or an empty folder): swap it whole
        aside = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old",
                                      dir=target.parent))
        os.replace(target, aside / target.name)
        os.replace(temporary, target)
        shutil.rmtree(aside)
        return
    new = set(os.listdir(temporary))
    clashes = sorted(name for name in foreign & new
                     if not force or (target / name).is_dir() != (temporary / name).is_dir())
    if clashes:
        raise ConfigurationError(f"cannot write output folder {target}: it holds "
                                 f"{_listing(clashes)}, which vesselfmu did not write; move "
                                 "them or choose another folder")
    # Write into the folder: our new entries replace our old ones (and, forced, files of the
    # same name); the user's other entries stay where they are. The manifest goes last.
    for name in sorted(new - {MANIFEST}):
        destination = target / name
        if (temporary / name).is_dir() and destination.exists():
            _remove(destination)
        os.replace(temporary / name, destination)
    for name in sorted((ours - new) & present):
        _remove(target / name)
    os.replace(temporary / MANIFEST, target / MANIFEST)
    temporary.rmdir()


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike, kind: OutputKind, force: bool = False):
    """Yield a temporary folder; on success its entries become the output folder ``path``
    (with a manifest listing them), on failure it is removed."""
    path = check_output(path, kind, force)
    target = _target(path)
    try:
        temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial",
                                          dir=target.parent))
    except OSError as error:
        raise ConfigurationError(f"cannot write {path}: {error.strerror or error}") from None
    try:
        yield temporary
        entries = sorted(os.listdir(temporary))
        (temporary / MANIFEST).write_text(json.dumps({"kind": kind.folder, "entries": entries},
                                                     indent=1) + "\n", encoding="utf-8")
        os.chmod(temporary, 0o755)
        with signals_held():
            check_output(path, kind, force)
            _commit_folder(temporary, target, kind, force)
    except BaseException:
        with signals_held():
            shutil.rmtree(temporary, ignore_errors=True)
        raise
