"""The paper example, loaded and built once per module (fixtures of the compile and closed-loop tiers)."""

from __future__ import annotations

import pytest

import sdpgen

from tests.conftest import EXAMPLES


PAPER = EXAMPLES / "paper_example.toml"


@pytest.fixture(scope="module")
def model():
    return sdpgen.load_model(PAPER)


@pytest.fixture(scope="module")
def controller(model, tmp_path_factory):
    return sdpgen.build(model, workdir=tmp_path_factory.mktemp("api"))
