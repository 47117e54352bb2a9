"""Finding external tools: a missing tool fails the test in CI and skips it elsewhere."""

from __future__ import annotations

import os
import shutil

import pytest


def require(tool: str) -> str:
    """The path of ``tool``; in CI (``CI`` set) its absence is a failure, not a skip."""
    path = shutil.which(tool)
    if path:
        return path
    message = f"{tool} not found (make toolchains installs it)"
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)
