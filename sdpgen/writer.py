"""The one writer: generated C (both files or neither), CSV traces, text and figures (and the one loader of matplotlib that draws them)."""

from __future__ import annotations

import io
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Any, Protocol, Sequence

import numpy as np

from .errors import OutputError, ToolMissingError

__all__ = ["SourceFiles", "write_sources", "write_csv", "write_text", "write_bytes", "figure_format", "write_figure", "FIGURE_FORMATS",
           "pyplot", "write_project", "write_new_files"]

#: The figure formats a plot's file suffix may name.
FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


class SourceFiles(Protocol):
    """What :func:`write_sources` writes: a header and a source, by name (the codegen stage's output)."""

    header_name: str
    header: str
    source_name: str
    source: str


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _file_mode() -> int:
    """What a plain open() would give: 0o666 less the umask (mkstemp makes 0o600)."""
    return 0o666 & ~_umask()


def write_sources(sources: SourceFiles, directory: str | Path) -> tuple[Path, Path]:
    """Write ``NAME.h`` and ``NAME.c`` into ``directory`` (created if missing).

    Both files are first written to temporary files of unique names in the
    same directory and then renamed into place, each rename atomic; an old
    file is kept as a hard link until both renames have succeeded, so a
    failure puts the old pair back: it is both new files or neither. A target
    is never missing for a moment, so writers running at the same time in
    one folder do not trip over each other, and no temporary file is left
    behind, whatever happens.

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
    backups: list[tuple[Path, Path | None]] = []  # (target, hard link to what it held)
    try:
        for target, text in targets:
            temporaries.append(_write_temporary(folder, target.name, text.encode("utf-8")))
        for (target, _), temporary in zip(targets, temporaries):
            backups.append((target, _link_backup(folder, target)))
            os.replace(temporary, target)
    except OSError as exc:
        # Roll back what was renamed: the old files return (a new target without one goes).
        for target, backup in reversed(backups[: len([t for t in temporaries if not t.exists()])]):
            if backup is not None:
                os.replace(backup, target)
            elif target.exists():
                target.unlink()
        raise OutputError(f"{folder}: cannot write the generated files ({exc.strerror or exc})") from None
    finally:
        for leftover in temporaries + [backup for _, backup in backups if backup is not None]:
            try:
                leftover.unlink()
            except FileNotFoundError:
                pass
    return targets[0][0], targets[1][0]


def _unique_name(folder: Path, stem: str, kind: str) -> Path:
    """A name in ``folder`` no other writer uses: the process and a random part."""
    return folder / f".{stem}.{kind}.{os.getpid()}.{uuid.uuid4().hex}"


def _write_temporary(folder: Path, stem: str, data: bytes) -> Path:
    """``data`` in a new file of a unique name in ``folder``, with ordinary permissions."""
    path = _unique_name(folder, stem, "new")
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, _file_mode())
    with os.fdopen(descriptor, "wb") as stream:
        stream.write(data)
    os.chmod(path, _file_mode())
    return path


def _link_backup(folder: Path, target: Path) -> Path | None:
    """A second name for what ``target`` holds now (None when it does not exist)."""
    backup = _unique_name(folder, target.name, "old")
    try:
        os.link(target, backup)
    except FileNotFoundError:
        return None
    except OSError:  # a file system without hard links: a copy serves as well
        try:
            data = target.read_bytes()
        except FileNotFoundError:
            return None
        return _write_temporary(folder, f"{target.name}.old", data)
    return backup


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


def figure_format(path: str | Path) -> str:
    """The matplotlib format ``path``'s suffix names; an unknown suffix is an OutputError."""
    suffix = Path(path).suffix.lower()
    if suffix not in FIGURE_FORMATS:
        raise OutputError(f"{path}: unsupported figure format (expected .png, .pdf or .svg, got {suffix!r})")
    return FIGURE_FORMATS[suffix]


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend: every plot of sdpgen draws through this.

    Agg renders to memory only (no display, no GUI toolkit), which is all
    :func:`write_figure` needs and works on a headless machine. matplotlib
    is imported here, on the first figure, not when sdpgen is imported.

    Raises
    ------
    ToolMissingError
        If matplotlib (a dependency of sdpgen) cannot be imported.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ToolMissingError(
            f"matplotlib: cannot be imported (expected matplotlib>=3.7, a dependency of sdpgen: pip install 'matplotlib>=3.7'; got {exc})"
        ) from None
    return plt


def write_figure(figure: Any, path: str | Path) -> Path:
    """Render a matplotlib figure in the format ``path``'s suffix names, in memory, then write it atomically.

    No creation date goes into PDF or SVG metadata: the same figure gives the same bytes.

    Raises
    ------
    OutputError
        An unknown suffix, or the file cannot be written.
    """
    kind = figure_format(path)
    metadata = {"CreationDate": None} if kind == "pdf" else {"Date": None} if kind == "svg" else {}
    buffer = io.BytesIO()
    figure.savefig(buffer, format=kind, dpi=110, metadata=metadata)
    return write_bytes(path, buffer.getvalue())


def write_project(directory: str | Path, files: dict[str, bytes]) -> list[Path]:
    """Create ``directory`` holding ``files`` (relative name -> content), all of them or nothing.

    The files are written into a new folder of a unique name beside
    ``directory``, which is then renamed into place: ``directory`` either
    appears complete or not at all. An existing empty directory is replaced;
    a non-empty one, or a file of that name, is refused.

    Returns
    -------
    list of pathlib.Path
        The written files, in the order given.

    Raises
    ------
    OutputError
        If ``directory`` exists and is not an empty directory, or it cannot be written.
    """
    target = Path(directory)
    if target.exists() and not (target.is_dir() and not any(target.iterdir())):
        what = "a directory that is not empty" if target.is_dir() else "a file"
        raise OutputError(f"{target}: cannot create the project (expected a new or empty directory, got {what})")
    parent = target.parent if str(target.parent) else Path(".")
    staging = None
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.new.", dir=parent))
        for name, data in files.items():
            path = staging / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            os.chmod(path, _file_mode())
        os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0o700; a plain mkdir would not
        os.replace(staging, target)  # atomic; replaces an empty directory, fails on a non-empty one
        staging = None
    except OSError as exc:
        raise OutputError(f"{target}: cannot create the project ({exc.strerror or exc})") from None
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
    return [target / name for name in files]


def write_new_files(directory: str | Path, files: dict[str, bytes]) -> list[Path]:
    """Write ``files`` (relative name -> content) into ``directory`` (created if missing), never over an existing file.

    Every target is checked before the first is written; each file is
    written atomically.

    Raises
    ------
    OutputError
        If a target exists already, or a file cannot be written.
    """
    folder = Path(directory)
    existing = [folder / name for name in files if (folder / name).exists() or (folder / name).is_symlink()]
    if existing:
        raise OutputError(f"{existing[0]}: cannot write the file (expected a new file, got one that exists; choose another -o directory)")
    try:
        for name in files:
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create the output directory ({exc.strerror or exc})") from None
    return [write_bytes(folder / name, data) for name, data in files.items()]
