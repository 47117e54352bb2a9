"""Files an output must never replace: one of each kind the output rule refuses (``sdpgen.writer``)."""

from __future__ import annotations

import os
import socket
import stat
import tempfile
from pathlib import Path


def special_files(folder: Path) -> dict[str, Path]:
    """One of each kind of file the rule refuses, in ``folder``: kind -> path."""
    found = {}
    os.mkfifo(folder / "fifo")
    found["a FIFO"] = folder / "fifo"
    short = Path(tempfile.mkdtemp(prefix="sock", dir="/tmp"))  # a socket's path has at most 107 bytes
    listening = socket.socket(socket.AF_UNIX)
    listening.bind(str(short / "s"))
    listening.close()  # the socket file stays
    os.rename(short / "s", folder / "socket")
    short.rmdir()
    found["a socket"] = folder / "socket"
    (folder / "folder").mkdir()
    found["a directory"] = folder / "folder"
    if os.geteuid() == 0:  # a private copy of /dev/null
        os.mknod(folder / "null", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        found["a character device"] = folder / "null"
    else:  # not root: the real one cannot be replaced anyway, and the rule must refuse it before trying
        found["a character device"] = Path("/dev/null")
    for kind, target in [("a character device", "/dev/null"), ("a FIFO", folder / "fifo"), ("a directory", folder / "folder")]:
        link = folder / f"link to {kind}"
        link.symlink_to(target)
        found[f"a symbolic link to {kind}"] = link
    (folder / "dangling").symlink_to(folder / "nothing here")
    found["a symbolic link to nothing"] = folder / "dangling"
    return found
