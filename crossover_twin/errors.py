"""Errors raised by crossover_twin.

Every error that reaches a user is a ``TwinError``: one line that names the file (when there
is one), the field, the offending value and what is allowed. Library code raises; only the
command-line entry points turn errors into an exit status.
"""

from __future__ import annotations

import reprlib

VALUE_CHARS = 80
"""At most this many characters of an offending value appear in an error line."""

_REPR = reprlib.Repr()
_REPR.maxlevel = 2
_REPR.maxlist = _REPR.maxtuple = _REPR.maxset = _REPR.maxfrozenset = _REPR.maxdeque = 6
_REPR.maxdict = 4
_REPR.maxstring = _REPR.maxlong = _REPR.maxother = VALUE_CHARS


def shown(value: object, limit: int = VALUE_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, on one line, without building the
    repr of a whole nested document (a list of a million items costs what its first few do).

    >>> shown("x" * 200)[:12], len(shown("x" * 200)) <= 80
    ("'xxxxxxxxxxx", True)
    >>> shown([[1, 2, 3, 4, 5, 6, 7, 8]] * 100)
    '[[1, 2, 3, 4, 5, 6, ...], [1, 2, 3, 4, 5, 6, ...], [1, 2, 3, 4, 5, 6, ...], [...'
    """
    try:
        text = _REPR.repr(value)
    except Exception:  # a broken __repr__ must not hide the error being reported
        text = f"<{type(value).__name__}>"
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class TwinError(Exception):
    """Base class of every error the project raises on purpose."""


class ConfigError(TwinError, ValueError):
    """A configuration, layout or degradation input is invalid.

    Build it with :func:`config_error` so the message has the standard shape.
    """


class BagError(TwinError):
    """A bag (rosbag2 directory, MCAP file, sensors.yaml) cannot be read or written."""


class OutputError(TwinError, OSError):
    """An output file or directory cannot be written (still an ``OSError`` for old callers)."""


class SolverError(TwinError, RuntimeError):
    """A numerical solve failed (no convergence, singular system, non-finite state)."""


def config_error(field: str, value: object, allowed: str, source: str | None = None) -> ConfigError:
    """Make a one-line :class:`ConfigError`.

    >>> str(config_error("voids[0].side", "left", "one of cess, 6ft", "deg.yaml"))
    "deg.yaml: voids[0].side = 'left' is not allowed (allowed: one of cess, 6ft)"
    """
    # Names taken from a document (keys) may hold newlines or control characters: keep one line.
    field = str(field)
    field = field if field.isprintable() else repr(field)
    if source and not source.isprintable():
        source = repr(source)
    where = f"{source}: " if source else ""
    return ConfigError(f"{where}{field} = {shown(value)} is not allowed (allowed: {allowed})")
