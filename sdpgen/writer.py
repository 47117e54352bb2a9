"""The one writer: generated C (both files or neither) and CSV traces."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np

from .errors import OutputError

__all__ = ["SourceFiles", "write_sources", "write_csv", "write_text", "write_bytes"]


class SourceFiles(Protocol):
    """What :func:`write_sources` writes: a header and a source, by name (the codegen stage's output)."""

    header_name: str
    header: str
    source_name: str
    source: str


def _file_mode() -> int:
    """What a plain open() would give: 0o666 less the umask (mkstemp makes 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_sources(sources: SourceFiles, directory: str | Path) -> tuple[Path, Path]:
    """Write ``NAME.h`` and ``NAME.c`` into ``directory`` (created if missing).

    Both files are first written to temporary files in the same directory and
    then renamed into place, so a failure leaves neither a half-written file
    nor one new file beside one old one.

    Returns
    -------
    tuple of pathlib.Path
        The header and source paths.

    Raises
    ------
    OutputError
        If the directory cannot be created or the files cannot be written.
    """
    folder = Path(directory)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create the output directory ({exc.strerror or exc})") from None
    targets = [(folder / sources.header_name, sources.header), (folder / sources.source_name, sources.source)]
    for target, _ in targets:
        if target.exists() and not target.is_file():
            raise OutputError(f"{target}: cannot write the generated file (exists and is not a regular file)")
    temporaries: list[Path] = []
    replaced: list[tuple[Path, Path | None]] = []  # (target, backup of what it held)
    try:
        for target, text in targets:
            handle, name = tempfile.mkstemp(prefix=f".{target.name}.", dir=folder)
            temporaries.append(Path(name))
            with os.fdopen(handle, "w", encoding="utf-8", newline="\n") as stream:
                stream.write(text)
            os.chmod(name, _file_mode())
        for (target, _), temporary in zip(targets, temporaries):
            backup = None
            if target.exists():
                backup = Path(tempfile.mkstemp(prefix=f".{target.name}.old.", dir=folder)[1])
                os.replace(target, backup)
            replaced.append((target, backup))
            os.replace(temporary, target)
    except OSError as exc:
        # Roll back: the old files return, so it is both new files or neither.
        for target, backup in reversed(replaced):
            if backup is not None:
                os.replace(backup, target)
            elif target.exists():
                target.unlink()
        raise OutputError(f"{folder}: cannot write the generated files ({exc.strerror or exc})") from None
    finally:
        for temporary in temporaries:
            if temporary.exists():
                temporary.unlink()
    for _, backup in replaced:
        if backup is not None and backup.exists():
            backup.unlink()
    return targets[0][0], targets[1][0]


def write_csv(path: str | Path, names: Sequence[str], rows: np.ndarray) -> Path:
    """Write a header row and ``rows`` as CSV (17 significant digits), atomically.

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    lines = [",".join(names)]
    lines += [",".join(f"{value:.17g}" for value in row) for row in np.asarray(rows, dtype=float)]
    return write_text(path, "\n".join(lines) + "\n")


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file atomically (a CSV trace, a model file from ``sdpgen linearize``).

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    return write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write a file atomically (text, or a PNG figure).

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    target = Path(path)
    temporary = None
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent if str(target.parent) else ".")
        temporary = Path(name)
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.chmod(temporary, _file_mode())
        os.replace(temporary, target)
    except OSError as exc:
        raise OutputError(f"{target}: cannot write the file ({exc.strerror or exc})") from None
    finally:
        if temporary is not None and temporary.exists():
            temporary.unlink()
    return target
