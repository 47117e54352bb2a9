"""The public Python API: its names and errors, no C compiler needed."""

from __future__ import annotations

import pytest

import sdpgen

from tests.helpers.fixtures import PAPER


def test_public_names():
    for name in ("load_model", "Model", "build", "Controller", "reference_controller", "Plant", "closed_loop", "Trace", "testing",
                 "SdpgenError", "SpecError", "DesignError", "BuildError"):
        assert name in sdpgen.__all__ and hasattr(sdpgen, name)
    assert issubclass(sdpgen.SpecError, ValueError) and issubclass(sdpgen.BuildError, RuntimeError)


def test_load_model_raises_the_cli_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace('name = "paper_example"', 'name = "int"'))
    with pytest.raises(sdpgen.SpecError, match=f"^{bad}: name: is a C keyword"):
        sdpgen.load_model(bad)
