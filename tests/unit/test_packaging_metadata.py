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


def test_the_licence_is_an_spdx_expression_with_a_setuptools_that_reads_it():
    # A licence table (or an older setuptools) prints deprecation warnings on every install.
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert project["project"]["license"] == "MIT"
    assert project["project"]["license-files"] == ["LICENSE"] and (ROOT / "LICENSE").is_file()
    assert "classifiers" not in project["project"] or not any(c.startswith("License ::") for c in project["project"]["classifiers"])
    (requirement,) = [r for r in project["build-system"]["requires"] if r.startswith("setuptools")]
    assert requirement == "setuptools>=77"


def test_the_installed_metadata_carries_the_licence_expression():
    metadata = importlib.metadata.metadata("sdpgen")
    assert metadata["License-Expression"] == "MIT"
