"""Reading and writing a file's bytes, every failure an :class:`InputError` naming it."""

from __future__ import annotations

import os
from pathlib import Path

from skelgrasp.errors import InputError

PathLike = str | os.PathLike[str]
"""A file's path: a string or a :class:`~pathlib.Path`."""


def read_bytes(path: PathLike, what: str) -> bytes:
    """The bytes of the ``what`` file (depth, intrinsics, cloud, ...) at ``path``."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{what} file {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} file {path} is a folder, not a file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} file {path}: {exc.strerror}") from None


def write_bytes(path: PathLike, data: bytes) -> None:
    """Write ``data`` to ``path``, replacing what was there."""
    try:
        Path(path).write_bytes(data)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None


def brief(exc: BaseException) -> str:
    """An exception's message on one line (pydantic's validation errors summarised)."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            parts = [f"header {'.'.join(str(x) for x in e['loc']).upper()}: {e['msg']}"
                     for e in errors()]
        except (TypeError, KeyError):
            parts = []
        if parts:
            return "; ".join(parts)
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."
