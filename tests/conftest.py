"""Shared test settings: the repository's paths, the strict compiler flags, external tools, tier markers.

The tiers are the folders under tests/ (see tests/README.md). Test modules
import the constants below (``from tests.conftest import EXAMPLES, require``);
the fixtures of the same names serve tests that prefer to ask for them.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import settings

from sdpgen.compile import STRICT_FLAGS as _BUILD_STRICT_FLAGS

# ---------------------------------------------------------------- paths

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"
EXAMPLES = ROOT / "examples"
GENERATED = ROOT / "generated"
TEMPLATES = ROOT / "templates"
FIGURES = ROOT / "docs" / "figures"
C_SOURCES = TESTS / "c"  # C sources the tests compile (harness.c, fixed_fuzz.c)

# The flags every generated file must compile warning-free with: the build's own.
STRICT_FLAGS: tuple[str, ...] = tuple(_BUILD_STRICT_FLAGS)

# ---------------------------------------------------------------- hypothesis

# In CI the property tests are derandomised, so a run is reproducible; locally
# they explore new examples every time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# ---------------------------------------------------------------- external tools


def require(tool: str) -> str:
    """The path of ``tool``; in CI (``CI`` set) its absence is a failure, not a skip."""
    path = shutil.which(tool)
    if path:
        return path
    message = f"{tool} not found (make toolchains installs it)"
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


# ---------------------------------------------------------------- tiers and markers

TIERS = ("unit", "golden", "compile", "closed_loop", "toolchain")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Each test carries its tier's marker (the folder it lives in); the toolchain tier also ``toolchain``."""
    for item in items:
        try:
            tier = item.path.relative_to(TESTS).parts[0]
        except ValueError:
            continue
        if tier in TIERS:
            item.add_marker(getattr(pytest.mark, tier))
        if tier == "toolchain":
            item.add_marker(pytest.mark.toolchain)


# ---------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository root."""
    return ROOT


@pytest.fixture(scope="session")
def examples_dir() -> Path:
    return EXAMPLES


@pytest.fixture(scope="session")
def generated_dir() -> Path:
    return GENERATED


@pytest.fixture(scope="session")
def templates_dir() -> Path:
    return TEMPLATES


@pytest.fixture(scope="session")
def c_sources_dir() -> Path:
    return C_SOURCES


@pytest.fixture(scope="session")
def strict_flags() -> tuple[str, ...]:
    """The strict compiler flags of :mod:`sdpgen.build`."""
    return STRICT_FLAGS


@pytest.fixture(scope="session", name="require")
def require_fixture():
    """:func:`require` as a fixture: ``require("qemu-system-arm")`` returns the path or skips (fails in CI)."""
    return require


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A build directory shared by one module's tests (the cffi builds are cached by content)."""
    return tmp_path_factory.mktemp("build")
