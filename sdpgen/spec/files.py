"""Reading the user's files: regular files only, never blocking, never more than a stated size.

A FIFO or a device (``/dev/zero``) as a model or table file would hang or
grow without end: the file is opened without blocking, checked to be a
regular file, and read up to its limit plus one byte.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["FileRefused", "read_limited", "contained_path"]


class FileRefused(Exception):
    """Why a file cannot be read (the reason only; the caller says which file)."""


def read_limited(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Raises
    ------
    FileRefused
        Not found, not a regular file, not readable, or larger than ``limit`` bytes.
    """
    try:
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise FileRefused("not found") from None
    except OSError as exc:
        raise FileRefused(f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    try:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise FileRefused("not a regular file (expected a file, got a directory, device, FIFO or socket)")
        chunks: list[bytes] = []
        size = 0
        while size <= limit:
            chunk = os.read(descriptor, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise FileRefused(f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    finally:
        os.close(descriptor)
    if size > limit:
        raise FileRefused(f"too large (expected at most {limit} bytes, got more)")
    return b"".join(chunks)


def contained_path(folder: Path, name: str) -> Path:
    """``folder / name``, refusing absolute names and any path (symlinks resolved) outside ``folder``."""
    if not name or os.path.isabs(name) or Path(name).is_absolute() or Path(name).drive:
        raise FileRefused("outside the model file's folder (expected a relative path in the model file's folder or below, got an absolute path)")
    path = folder / name
    try:
        inside = path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a symlink loop
        raise FileRefused("cannot be resolved (a symlink loop?)") from None
    if not inside:
        raise FileRefused("outside the model file's folder (expected a path in the model file's folder or below, symlinks resolved)")
    return path
