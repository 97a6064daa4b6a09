"""Write files so that a reader never sees half of them: temporary file, then rename."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from crossover_twin.errors import OutputError


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (same-directory temp file + ``os.replace``)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or type(exc).__name__})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"{path}: cannot write ({exc.strerror or type(exc).__name__})") from None
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_creatable(path: Path, option: str, what: str) -> None:
    """The nearest existing ancestor of ``path`` must be a writable directory."""
    anc = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not anc.is_dir():
        raise OutputError(
            f"{path}: {option} cannot write ({anc} is a file; allowed: {what} whose parents are directories)"
        )
    why = _not_writable(anc)
    if why:
        raise OutputError(
            f"{path}: {option} cannot write ({anc} is not writable: {why}; allowed: {what} in a writable "
            "directory)"
        )


def _not_writable(d: Path) -> str:
    """Why a file cannot be created in the directory ``d`` ("" when it can): the permission bits,
    else a probe file created and removed at once (a read-only mount, or a root user, passes
    ``os.access`` and fails at the first write)."""
    if not os.access(d, os.W_OK | os.X_OK):
        return "permission denied"
    import tempfile

    try:
        fd, name = tempfile.mkstemp(prefix=".write-probe-", dir=d)
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:
        pass
    return ""


def check_output_file(path: str | os.PathLike[str], option: str) -> Path:
    """Refuse, before any work is done, an output file ``path`` (given as ``option``) that could
    not be written: an existing directory, or a parent that is a file or not writable. An existing
    regular file is allowed (it is replaced atomically at the end)."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{p}: {option} is an existing directory (allowed: a file path, new or existing)")
    if p.exists() and not p.is_file():
        raise OutputError(f"{p}: {option} is not a regular file (allowed: a file path, new or existing)")
    _check_creatable(p, option, "a file")
    return p


def check_output_dir(path: str | os.PathLike[str], option: str, *, new: bool = False) -> Path:
    """Refuse, before any work is done, an output directory ``path`` (given as ``option``) that
    could not be written: an existing file, an existing directory when ``new`` (a bag is always
    written to a new directory), or a parent that is a file or not writable."""
    p = Path(path)
    allowed = "a new directory" if new else "a directory, new or existing"
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: {option} is an existing file (allowed: {allowed})")
    if p.exists() and new:
        raise OutputError(f"{p}: {option} exists already (allowed: {allowed})")
    if p.is_dir():
        why = _not_writable(p)
        if why:
            raise OutputError(f"{p}: {option} cannot write (the directory is not writable: {why})")
        return p
    _check_creatable(p, option, "a directory")
    return p


def make_output_dir(path: str | os.PathLike[str]) -> Path:
    """``mkdir -p`` of an output directory; an OS error becomes a one-line :class:`OutputError`."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{p}: cannot write ({exc.strerror or type(exc).__name__})") from None
    return p
