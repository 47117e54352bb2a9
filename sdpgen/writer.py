"""The one writer: every file sdpgen writes goes through :func:`write_files`, under one output rule (docs/cli.md, "Output files").

A target that exists must be a regular file or a symbolic link to one (the
file it names is replaced, the link stays); it is never a file the same run
reads (by resolved path and by device and inode); a group of files (``NAME.h``
and ``NAME.c``, a model file and its plot, a starter project) is checked whole
before the first byte is written, and written all or nothing: temporaries
beside the targets, then, under an exclusive ``flock`` on every target folder
(no lock file), the targets checked again and the temporaries renamed into
place, the old files kept as hard links until the last rename succeeded. Two
writers of one group in one folder serialise on the lock, so the folder ends
with one writer's complete group. Inside :func:`output_group` every write is
held back until the block ends (and dropped when it ends with an error). The
module also holds ``pyplot()``, the one loader of matplotlib (Agg backend).
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import os
import stat
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Protocol, Sequence

import numpy as np

from .errors import OutputError, ToolMissingError, located

try:  # POSIX: the folder locks; elsewhere the renames alone (atomic each, not as a group against other writers)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["SourceFiles", "write_files", "output_group", "write_sources", "write_csv", "write_text", "write_bytes",
           "figure_format", "write_figure", "FIGURE_FORMATS", "pyplot", "write_project", "write_new_files"]

#: The figure formats a plot's file suffix may name.
FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

#: How long a writer waits for another one's lock on a folder (a commit holds it for a few renames).
LOCK_TIMEOUT_SECONDS = 60.0

PathLike = str | os.PathLike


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


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    """What a file that is not a regular file is, for a message."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


@dataclass(frozen=True)
class _Inputs:
    """The files this run reads: resolved paths and (device, inode) -> the name the caller gave."""

    paths: dict[str, str] = field(default_factory=dict)
    ids: dict[tuple[int, int], str] = field(default_factory=dict)

    def add(self, paths: Iterable[PathLike | None]) -> None:
        for path in paths:
            if path is None:
                continue
            try:
                self.paths.setdefault(os.path.realpath(path), str(path))
                status = os.stat(path)
            except (OSError, ValueError):  # a file the run did not manage to read has nothing to protect
                continue
            self.ids.setdefault((status.st_dev, status.st_ino), str(path))

    def named(self, real: str, status: os.stat_result | None) -> str | None:
        """The input a target would overwrite, or None."""
        if status is not None and (status.st_dev, status.st_ino) in self.ids:
            return self.ids[(status.st_dev, status.st_ino)]
        return self.paths.get(real)


@dataclass(frozen=True)
class _Target:
    """One checked target: where its bytes go (``real``) and the permission bits of the file it replaces."""

    given: Path
    real: Path
    mode: int | None  # None: a new file
    field: str


def _refusal(path: Path, field: str, what: str) -> OutputError:
    return OutputError(located(str(path), field, what))


def _checked(path: Path, field: str, inputs: _Inputs, new_only: bool, make_folders: bool) -> _Target:
    """``path`` under the output rule, or an OutputError saying why it may not be written."""
    expected = "expected a new file" if new_only else "expected a regular file or a new name"
    try:
        status: os.stat_result | None = os.lstat(path)
    except FileNotFoundError:
        status = None
    except NotADirectoryError:
        raise _refusal(path, field, "cannot write the file (expected a folder above it, got a file in its path)") from None
    except (OSError, ValueError) as exc:
        raise _refusal(path, field, f"cannot write the file ({expected}, got {getattr(exc, 'strerror', None) or exc})") from None
    if status is not None and stat.S_ISLNK(status.st_mode):
        try:
            status = os.stat(path)
        except OSError:
            raise _refusal(path, field, f"cannot write the file ({expected}, got a symbolic link to nothing)") from None
        if not stat.S_ISREG(status.st_mode):
            raise _refusal(path, field, f"cannot write the file ({expected}, got a symbolic link to {_kind(status.st_mode)})")
    elif status is not None and not stat.S_ISREG(status.st_mode):
        raise _refusal(path, field, f"cannot write the file ({expected}, got {_kind(status.st_mode)})")
    if status is not None and new_only:
        raise _refusal(path, field, "cannot write the file (expected a new file, got one that exists)")
    # where the bytes go: the file itself, or the one a link names; a new file in its folder, resolved
    real = Path(os.path.realpath(path)) if status is not None else _checked_folder(path, field, make_folders) / path.name
    read = inputs.named(str(real), status)
    if read is not None:
        raise _refusal(path, field, f"cannot write over an input of this run (expected a file the command does not read, got {read}, which this run reads)")
    return _Target(path, real, None if status is None else stat.S_IMODE(status.st_mode), field)


def _checked_folder(path: Path, field: str, make_folders: bool) -> Path:
    """The resolved folder a new file ``path`` goes into (it may be missing when ``make_folders``)."""
    folder = path.parent if str(path.parent) else Path(".")
    existing = folder
    while not existing.exists() and existing != existing.parent:  # the nearest folder that exists must be a folder
        if not make_folders:
            raise _refusal(path, field, f"cannot write the file (expected an existing folder, got no folder {folder})")
        existing = existing.parent
    if not existing.is_dir():
        raise _refusal(path, field, f"cannot write the file (expected a folder, got {existing}, which is not one)")
    return Path(os.path.realpath(folder))


def _key(path: Path) -> str:
    """One spelling of a path for comparisons (a path a system call refuses is checked, and refused, later)."""
    try:
        return os.path.realpath(path)
    except ValueError:
        return str(path)


@dataclass
class _Group:
    """The files of one group, held back until :meth:`commit`."""

    inputs: _Inputs = field(default_factory=_Inputs)
    names: dict[str, str] = field(default_factory=dict)  # resolved path -> the option that named it ("" for none)
    staged: dict[str, tuple[Path, bytes, bool, bool]] = field(default_factory=dict)  # resolved path -> (path, data, new_only, make_folders)

    def declare(self, path: Path, field_name: str, make_folders: bool) -> None:
        """An output the run will write, checked before any work; ``field_name`` names it in messages."""
        _checked(path, field_name, self.inputs, False, make_folders)
        key = _key(path)
        if key in self.names:
            raise _refusal(path, field_name, f"cannot write one file twice (expected a file of its own, got the file of {self.names[key] or 'another output'})")
        self.names[key] = field_name

    def stage(self, path: Path, data: bytes, new_only: bool, make_folders: bool) -> None:
        key = _key(path)
        field_name = self.names.setdefault(key, "")
        _checked(path, field_name, self.inputs, new_only, make_folders)
        if key in self.staged:
            raise _refusal(path, field_name, "cannot write one file twice (expected a file of its own for each output of the run)")
        self.staged[key] = (path, data, new_only, make_folders)

    def commit(self) -> None:
        if self.staged:
            _commit(list(self.staged.values()), self.inputs, self.names)


_GROUP: contextvars.ContextVar[_Group | None] = contextvars.ContextVar("sdpgen_output_group", default=None)


@contextlib.contextmanager
def output_group(inputs: Iterable[PathLike | None] = (), outputs: Mapping[str, PathLike | None] | None = None,
                 make_folders: bool = False) -> Iterator[None]:
    """Hold back every write inside the block and write them as one group when it ends without an error.

    Parameters
    ----------
    inputs : iterable of path
        The files the run reads (model file, table files, data log): no output may be one of them.
    outputs : mapping of str to path, optional
        The outputs the run will write, by the option that names them (``{"-o": ..., "--plot": ...}``;
        None values are skipped): checked on entry, before any work, and named by that option in messages.
    make_folders : bool
        Whether a declared output's missing folder will be created (else it is refused on entry).

    Raises
    ------
    OutputError
        On entry, when a declared output breaks the output rule; on exit, when the group cannot be written
        (then none of it is).
    """
    current = _GROUP.get()
    group = current if current is not None else _Group()
    group.inputs.add(inputs)
    for field_name, path in (outputs or {}).items():
        if path is not None:
            group.declare(Path(path), field_name, make_folders)
    if current is not None:  # a nested group is part of the one around it
        yield
        return
    token = _GROUP.set(group)
    try:
        yield
    finally:
        _GROUP.reset(token)
    group.commit()


def write_files(files: Mapping[PathLike, bytes], inputs: Iterable[PathLike | None] = (), new_only: bool = False,
                make_folders: bool = False) -> list[Path]:
    """Write ``files`` (path -> content) under the output rule, as one group: all of them or none.

    Parameters
    ----------
    files : mapping of path to bytes
        The group's files.
    inputs : iterable of path
        Files the run reads, which no target may be.
    new_only : bool
        Refuse a target that exists (``examples``, ``init``).
    make_folders : bool
        Create a target's missing folders (removed again when the group fails).

    Returns
    -------
    list of pathlib.Path
        The targets, in the order given (inside :func:`output_group` they are written when the group ends).

    Raises
    ------
    OutputError
        A target breaks the rule, or the group cannot be written (then none of it is).
    """
    with output_group(inputs):
        group = _GROUP.get()
        assert group is not None
        for path, data in files.items():
            group.stage(Path(path), bytes(data), new_only, make_folders)
    return [Path(path) for path in files]


def _commit(entries: list[tuple[Path, bytes, bool, bool]], inputs: _Inputs, fields: dict[str, str]) -> None:
    """Check, write to temporaries, lock the folders, check again, rename into place; undo it all on a failure."""
    created: list[Path] = []
    temporaries: list[Path] = []
    renamed: list[tuple[_Target, Path | None]] = []  # (target, hard link to what it held)
    locks: list[int] = []
    current = entries[0][0]  # the file being worked on, for the message
    done = False
    try:
        targets = [_checked(path, fields.get(_key(path), ""), inputs, new_only, folders) for path, _, new_only, folders in entries]
        for target, (_, data, _, folders) in zip(targets, entries):
            current = target.given
            if folders:
                created += _make_folders(target)
            temporaries.append(_write_temporary(target.real.parent, target.real.name, data, target.mode))
        locks = _lock_folders({target.real.parent for target in targets})
        for target, temporary, (path, _, new_only, folders) in zip(targets, temporaries, entries):
            current = path
            again = _checked(path, target.field, inputs, new_only, folders)  # another program may have changed it meanwhile
            if again.real != target.real:
                raise _refusal(path, target.field, "cannot write the file (expected it to stay where it was, got it moved while being written)")
            backup = None if new_only else _link_backup(target.real)
            try:
                _place(temporary, target, new_only)
            except BaseException:
                if backup is not None:
                    backup.unlink()
                raise
            renamed.append((target, backup))
        done = True
    except OSError as exc:
        _undo(renamed)
        if isinstance(exc, OutputError):
            raise
        others = f"; none of the {len(entries)} files of this group was written" if len(entries) > 1 else ""
        raise OutputError(f"{current}: cannot write the file ({exc.strerror or exc}{others})") from None
    except BaseException:  # an interrupt: the old files come back as well
        _undo(renamed)
        raise
    finally:
        _unlock(locks)
        for leftover in temporaries + [backup for _, backup in renamed if backup is not None]:
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()
        if not done:
            for folder in reversed(created):
                with contextlib.suppress(OSError):
                    folder.rmdir()


def _place(temporary: Path, target: _Target, new_only: bool) -> None:
    """Rename ``temporary`` onto the target; for a new-only target never over a file that appeared meanwhile."""
    if not new_only:
        os.replace(temporary, target.real)
        return
    try:
        os.link(temporary, target.real)  # fails if the name exists, atomically
    except FileExistsError:
        raise _refusal(target.given, target.field, "cannot write the file (expected a new file, got one that exists)") from None
    except OSError:  # no hard links here: the lock keeps other sdpgen writers out, the check was just made
        if os.path.lexists(target.real):
            raise _refusal(target.given, target.field, "cannot write the file (expected a new file, got one that exists)") from None
        os.replace(temporary, target.real)
        return
    temporary.unlink()


def _undo(renamed: list[tuple[_Target, Path | None]]) -> None:
    """Put back what the renames replaced, newest first (a target that was new goes)."""
    for target, backup in reversed(renamed):
        with contextlib.suppress(OSError):
            if backup is not None:
                os.replace(backup, target.real)
            elif os.path.lexists(target.real):
                os.unlink(target.real)


def _make_folders(target: _Target) -> list[Path]:
    """Create the missing folders of ``target``, outermost first; returns the ones made here."""
    missing = []
    folder = target.given.parent if str(target.given.parent) else Path(".")
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    made = []
    try:
        for folder in reversed(missing):
            try:
                folder.mkdir()
            except FileExistsError:  # another writer made it: it is theirs too
                continue
            made.append(folder)
    except OSError as exc:
        for folder in reversed(made):
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise _refusal(target.given, target.field, f"cannot create the output directory {folder} ({exc.strerror or exc})") from None
    return made


def _lock_folders(folders: set[Path]) -> list[int]:
    """An exclusive lock on each folder, in one order for every writer (no deadlock between two groups)."""
    if fcntl is None:
        return []
    opened: dict[tuple[int, int], int] = {}
    try:
        for folder in folders:
            descriptor = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            status = os.fstat(descriptor)
            if (status.st_dev, status.st_ino) in opened:  # one folder by two names: a second flock would wait for the first
                os.close(descriptor)
                continue
            opened[(status.st_dev, status.st_ino)] = descriptor
        for key in sorted(opened):
            _lock(opened[key])
    except BaseException:
        _unlock(list(opened.values()))
        raise
    return list(opened.values())


def _lock(descriptor: int) -> None:
    deadline = time.monotonic() + LOCK_TIMEOUT_SECONDS
    while True:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise OSError(f"another writer held the folder's lock for over {LOCK_TIMEOUT_SECONDS:g} s") from None
            time.sleep(0.002)
        except OSError:  # a file system without flock: the renames alone
            return


def _unlock(descriptors: list[int]) -> None:
    for descriptor in descriptors:
        os.close(descriptor)  # closing the last descriptor releases the flock


def _unique_name(folder: Path, stem: str, kind: str) -> Path:
    """A name in ``folder`` no other writer uses: the process and a random part."""
    return folder / f".{stem}.{kind}.{os.getpid()}.{uuid.uuid4().hex}"


def _write_temporary(folder: Path, stem: str, data: bytes, mode: int | None = None) -> Path:
    """``data`` in a new file of a unique name in ``folder``: the mode of the file it replaces, else ordinary permissions."""
    path = _unique_name(folder, stem, "new")
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(data)
        os.chmod(path, _file_mode() if mode is None else mode)
    except BaseException:
        with contextlib.suppress(OSError):
            path.unlink()
        raise
    return path


def _link_backup(target: Path) -> Path | None:
    """A second name for what ``target`` holds now (None when it does not exist)."""
    backup = _unique_name(target.parent, target.name, "old")
    try:
        os.link(target, backup)
    except FileNotFoundError:
        return None
    except OSError:  # a file system without hard links: a copy serves as well
        try:
            data = target.read_bytes()
        except FileNotFoundError:
            return None
        return _write_temporary(target.parent, f"{target.name}.old", data, stat.S_IMODE(os.stat(target).st_mode))
    return backup


def write_sources(sources: SourceFiles, directory: PathLike, inputs: Iterable[PathLike | None] = ()) -> tuple[Path, Path]:
    """Write ``NAME.h`` and ``NAME.c`` into ``directory`` (created if missing): both files or neither.

    Under the output rule of :func:`write_files`: a concurrent writer of the same
    pair in the same folder leaves its complete pair or none of it, and an old
    pair comes back when writing the new one fails.

    Returns
    -------
    tuple of pathlib.Path
        The header and source paths.

    Raises
    ------
    OutputError
        If the directory cannot be created, a target breaks the rule, or the files cannot be written.
    """
    folder = Path(directory)
    header, source = folder / sources.header_name, folder / sources.source_name
    write_files({header: sources.header.encode("utf-8"), source: sources.source.encode("utf-8")}, inputs, make_folders=True)
    return header, source


def write_csv(path: PathLike, names: Sequence[str], rows: np.ndarray) -> Path:
    """Write a header row and ``rows`` as CSV (17 significant digits), atomically.

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    lines = [",".join(names)]
    lines += [",".join(f"{value:.17g}" for value in row) for row in np.asarray(rows, dtype=float)]
    return write_text(path, "\n".join(lines) + "\n")


def write_text(path: PathLike, text: str, inputs: Iterable[PathLike | None] = ()) -> Path:
    """Write a text file atomically (a CSV trace, a model file from ``sdpgen linearize``).

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    return write_bytes(path, text.encode("utf-8"), inputs)


def write_bytes(path: PathLike, data: bytes, inputs: Iterable[PathLike | None] = ()) -> Path:
    """Write a file atomically (text, or a PNG figure), under the output rule of :func:`write_files`.

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    return write_files({path: data}, inputs)[0]


def figure_format(path: PathLike) -> str:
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


def write_figure(figure: Any, path: PathLike) -> Path:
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


def write_project(directory: PathLike, files: dict[str, bytes]) -> list[Path]:
    """Create ``directory`` holding ``files`` (relative name -> content), all of them or nothing.

    A missing ``directory`` is created; an existing empty one is kept as it is
    (its owner, mode and inode) and only gets the files; a non-empty one, or
    a file of that name, is refused. The files go in as one group of
    :func:`write_files`, never over a file: on a failure neither they nor the
    folders made for them are left.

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
    if target.is_symlink() and not target.exists():
        raise OutputError(f"{target}: cannot create the project (expected a new or empty directory, got a symbolic link to nothing)")
    return write_files({target / name: data for name, data in files.items()}, new_only=True, make_folders=True)


def write_new_files(directory: PathLike, files: dict[str, bytes]) -> list[Path]:
    """Write ``files`` (relative name -> content) into ``directory`` (created if missing), never over an existing file.

    Every target is checked before the first is written, and they are written
    as one group of :func:`write_files`: all of them or none.

    Raises
    ------
    OutputError
        If a target exists already, or a file cannot be written.
    """
    folder = Path(directory)
    existing = [folder / name for name in files if os.path.lexists(folder / name)]
    if existing:
        raise OutputError(f"{existing[0]}: cannot write the file (expected a new file, got one that exists; choose another -o directory)")
    return write_files({folder / name: data for name, data in files.items()}, new_only=True, make_folders=True)
