"""Reading the user's files: regular files only, never blocking, never more than a stated size.

A FIFO or a device (``/dev/zero``) as a model or table file would hang or
grow without end: the file is opened without blocking, checked to be a
regular file, and read up to its limit plus one byte, whole
(:func:`read_limited`) or in chunks by a streaming reader (:func:`limited_chunks`).
"""

from __future__ import annotations

import os
import stat
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["FileRefused", "read_limited", "limited_chunks", "contained_path", "CHUNK"]

CHUNK = 1 << 20  # bytes a streaming reader takes at a time
NUL_IN_NAME = "not a valid file name (expected a name without NUL characters, got one with \\x00)"


class FileRefused(Exception):
    """Why a file cannot be read (the reason only; the caller says which file)."""


def read_limited(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Raises
    ------
    FileRefused
        Not found, not a regular file, not readable, or larger than ``limit`` bytes.
    """
    with limited_chunks(path, limit) as chunks:
        return b"".join(chunks)


@contextmanager
def limited_chunks(path: Path, limit: int, size: int = CHUNK) -> Iterator[Iterator[bytes]]:
    """The regular file ``path`` as an iterator of chunks of at most ``size`` bytes, ``limit`` bytes in all.

    What a streaming reader takes: the file is checked and opened on entry
    (refused at once when its size is over the limit), closed on exit, and
    the iterator raises ``FileRefused`` when the file grows past the limit
    while it is read.

    Raises
    ------
    FileRefused
        Not found, not a regular file, not readable, or larger than ``limit`` bytes.
    """
    descriptor = _open_regular(path)
    try:
        if os.fstat(descriptor).st_size > limit:
            raise FileRefused(_too_large(limit))
        yield _chunks(descriptor, limit, size)
    finally:
        os.close(descriptor)


def _open_regular(path: Path) -> int:
    """A descriptor of ``path`` opened without blocking, after checking that it is a regular file."""
    try:
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise FileRefused("not found") from None
    except ValueError:  # a NUL character in the name
        raise FileRefused(NUL_IN_NAME) from None
    except OSError as exc:
        raise FileRefused(f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    try:
        regular = stat.S_ISREG(os.fstat(descriptor).st_mode)
    except OSError as exc:
        os.close(descriptor)
        raise FileRefused(f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    if not regular:
        os.close(descriptor)
        raise FileRefused("not a regular file (expected a file, got a directory, device, FIFO or socket)")
    return descriptor


def _chunks(descriptor: int, limit: int, size: int) -> Iterator[bytes]:
    total = 0
    while True:
        try:
            chunk = os.read(descriptor, min(size, limit + 1 - total))
        except OSError as exc:
            raise FileRefused(f"cannot be read ({exc.strerror or type(exc).__name__})") from None
        if not chunk:
            return
        total += len(chunk)
        if total > limit:
            raise FileRefused(_too_large(limit))
        yield chunk


def _too_large(limit: int) -> str:
    return f"too large (expected at most {limit} bytes, got more)"


def contained_path(folder: Path, name: str) -> Path:
    """``folder / name``, refusing absolute names and any path (symlinks resolved) outside ``folder``."""
    if "\0" in name:
        raise FileRefused(NUL_IN_NAME)
    if not name:
        raise FileRefused("an empty file name (expected the name of a CSV file in the model file's folder or below, got '')")
    if os.path.isabs(name) or Path(name).is_absolute() or Path(name).drive:
        raise FileRefused("outside the model file's folder (expected a relative path in the model file's folder or below, got an absolute path)")
    path = folder / name
    try:
        inside = path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a symlink loop
        raise FileRefused("cannot be resolved (a symlink loop?)") from None
    if not inside:
        raise FileRefused("outside the model file's folder (expected a path in the model file's folder or below, symlinks resolved)")
    return path
