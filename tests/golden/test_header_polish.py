"""The header's text: the version macro's prefix, one-sample histories, numbers in comments."""

from __future__ import annotations

import re

import pytest

import sdpgen
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping, with_real

from tests.conftest import EXAMPLES
from tests.helpers.models import COULOMB, SEVERAL_FUNCTIONS

COMMENT = re.compile(r"/\*.*?\*/", re.S)


def _upper_case_model() -> dict:
    return {"name": "FAN", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1}, "design": {"poles": [0.1, 0.2]}}


def test_version_macro_of_an_upper_case_name_has_no_alias():
    header = generate(spec_from_mapping(_upper_case_model(), "fan.toml")).header
    assert header.count("_SDPGEN_VERSION") == 1  # the alias would be the same name: a redefinition
    assert f'#define FAN_SDPGEN_VERSION "{sdpgen.__version__}"' in header


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_a_one_sample_history_names_one_sample(real):
    one = {"name": "one", "model": {"n": 1, "delay": 1, "a": ["-0.5 + 0.1*tanh(y[k-1])"], "b": 1}, "design": {"poles": [0.1, 0.2]}}
    header = generate(with_real(spec_from_mapping(one, "one.toml"), real)).header  # y[k-1] only, u[k-1] only
    assert "past outputs y[k-1] */" in header and "past applied inputs u[k-1] */" in header
    assert not re.search(r"(\w+\[k-\d+\]) \.\. \1", header)
    two = generate(with_real(sdpgen.load_model(EXAMPLES / "paper_example.toml"), real)).header
    assert "past outputs y[k-1] .. y[k-3] */" in two


def _models():
    yield sdpgen.load_model(EXAMPLES / "paper_example.toml")
    yield sdpgen.load_model(EXAMPLES / "higher_order.toml")
    yield spec_from_mapping(SEVERAL_FUNCTIONS, "several.toml")
    yield spec_from_mapping(COULOMB, "coulomb.toml")


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_comments_show_numbers_in_their_shortest_round_trip_form(real):
    for model in _models():
        sources = generate(with_real(model, real))
        comments = " ".join(COMMENT.findall(sources.header + sources.source))
        assert not re.search(r"\d\.\d+f\b", comments), model.name  # no C float suffix in prose
        for number in re.findall(r"-?\d+\.\d{6,}(?:e[-+]?\d+)?", comments):
            assert number == repr(float(number)), (model.name, number)  # no 17-digit padding: Python's repr of the double
        for number in re.findall(r"\((-?\d+\.\d+(?:e[-+]?\d+)?)\) z\^-\d", sources.header):
            assert number == repr(float(number))  # each d_i as Python's repr of the double


def test_header_states_the_design_polynomial_as_written():
    header = generate(with_real(sdpgen.load_model(EXAMPLES / "paper_example.toml"), "float")).header
    assert "D(z^-1) = 1 + (-2.8) z^-1 + (3.3) z^-2 + (-2.08) z^-3 + (0.7185) z^-4 + (-0.12292) z^-5 + (0.008036) z^-6" in header
