"""Packaging metadata: pins and the version stamp."""

from __future__ import annotations

import importlib.metadata
import tomllib

import sdpgen

from tests.conftest import ROOT


def test_sympy_and_jinja2_are_pinned_to_the_installed_versions():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    pins = {line.split("==")[0]: line.split("==")[1] for line in project["project"]["dependencies"] if "==" in line}
    assert pins == {"sympy": importlib.metadata.version("sympy"), "jinja2": importlib.metadata.version("jinja2")}


def test_package_version_is_the_distribution_version():
    assert importlib.metadata.version("sdpgen") == sdpgen.__version__
