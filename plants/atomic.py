"""Atomic outputs: a file or folder appears complete under its name, or not at all.

Everything is first written to a temporary sibling in the destination's folder and then renamed
over the destination (a rename within one file system is atomic), so an interrupted or failed
run never leaves a half-written FMU, ONNX file or report.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from .base import ConfigurationError


def _writable_parent(path: Path) -> Path:
    parent = path.resolve().parent
    if not parent.is_dir():
        raise ConfigurationError(f"cannot write {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigurationError(f"cannot write {path}: folder {parent} is not writable")
    if path.is_dir() and path.suffix:
        raise ConfigurationError(f"cannot write {path}: a folder of that name exists")
    return parent


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike):
    """Yield a temporary path; on success it is renamed to ``path``, on failure removed."""
    path = Path(path)
    parent = _writable_parent(path)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=parent)
    os.close(handle)
    try:
        yield Path(temporary)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_file(path) as temporary:
        temporary.write_bytes(data)
    return Path(path)


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike):
    """Yield a temporary folder; on success it replaces ``path`` (an older one is removed)."""
    path = Path(path)
    parent = _writable_parent(path)
    if path.exists() and not path.is_dir():
        raise ConfigurationError(f"cannot write output folder {path}: a file of that name exists")
    temporary = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=parent))
    try:
        yield temporary
        os.chmod(temporary, 0o755)
        if path.exists():
            previous = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=parent))
            os.replace(path, previous / path.name)
            os.replace(temporary, path)
            shutil.rmtree(previous)
        else:
            os.replace(temporary, path)
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
