"""The optional sample_time and [units]: validation, the writer, the header, show and verify's report."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

import sdpgen
from sdpgen.analysis import linearize
from sdpgen.analysis.plots import time_axis
from sdpgen.pipeline import generate
from sdpgen.spec import model_file_text, spec_from_mapping, with_real

from tests.conftest import EXAMPLES
from tests.helpers.cli import sdpgen as run_sdpgen


def mapping(**extra) -> dict:
    base = {
        "name": "m", "model": {"n": 1, "delay": 1, "a": ["-0.5 + 0.1*tanh(y[k-1])"], "b": 1, "signals": ["w"]},
        "design": {"poles": [0.1, 0.2]},
    }
    return base | extra


def test_both_are_optional_and_format_stays_1():
    spec = spec_from_mapping(mapping(), "m.toml")
    assert spec.sample_time is None and spec.units == () and spec.format == 1
    spec = spec_from_mapping(mapping(format=1, sample_time=0.01, units={"u": "V", "w": "m/s", "y": "rad"}), "m.toml")
    assert spec.sample_time == 0.01
    assert spec.units == (("y", "rad"), ("u", "V"), ("w", "m/s"))  # y, u, then the declared signals
    assert spec.unit_of("r") == "rad" and spec.unit_of("w") == "m/s"


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"sample_time": 0}, r"^m.toml: sample_time: wrong value \(expected a finite number of seconds > 0, got integer 0\)$"),
        ({"sample_time": -0.01}, r"^m.toml: sample_time: wrong value \(expected a finite number of seconds > 0, got float -0.01\)$"),
        ({"sample_time": math.inf}, r"^m.toml: sample_time: wrong value .*got float inf\)$"),
        ({"sample_time": math.nan}, r"^m.toml: sample_time: wrong value .*got float nan\)$"),
        ({"sample_time": "10 ms"}, r"^m.toml: sample_time: wrong value .*got string '10 ms'\)$"),
        ({"sample_time": True}, r"^m.toml: sample_time: wrong value .*got boolean True\)$"),
        ({"units": {"z": "V"}}, r"^m.toml: units.z: unknown key \(expected one of y, u, w, got 'z'\)$"),
        ({"units": {"r": "V"}}, r"^m.toml: units.r: unknown key \(expected one of y, u, w, got 'r'\)$"),
        ({"units": {"y": 3}}, r"^m.toml: units.y: wrong value \(expected a unit as a string of 1..32 printable characters, e.g. \"V\", got integer 3\)$"),
        ({"units": {"u": ""}}, r"^m.toml: units.u: wrong value .*got string ''\)$"),
        ({"units": {"u": "V*/x"}}, r"^m.toml: units.u: wrong value .*"),
        ({"units": {"u": "a\nb"}}, r"^m.toml: units.u: wrong value .*"),
        ({"units": {"u": "x" * 33}}, r"^m.toml: units.u: wrong value .*"),
        ({"units": "V"}, r"^m.toml: units: wrong type \(expected a table, got string 'V'\)$"),
    ],
)
def test_bad_sample_time_or_units_is_a_spec_error_naming_the_field(extra, message):
    with pytest.raises(sdpgen.SpecError, match=message):
        spec_from_mapping(mapping(**extra), "m.toml")


def test_the_model_file_writer_keeps_them_and_linearize_too():
    spec = spec_from_mapping(mapping(sample_time=0.1 + 0.2, units={"y": "rad", "w": "m/s"}), "m.toml")
    for written in (spec, linearize(spec, 0.5, 0.25)):
        again = spec_from_mapping(tomllib.loads(model_file_text(written)), "again.toml")
        assert again.sample_time == 0.30000000000000004 and again.units == (("y", "rad"), ("w", "m/s"))
    plain = model_file_text(spec_from_mapping(mapping(), "m.toml"))
    assert "sample_time" not in plain and "[units]" not in plain


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_header_states_the_sample_time_in_shortest_form_and_defines_the_macro(real):
    spec = with_real(spec_from_mapping(mapping(sample_time=0.1 + 0.2, units={"y": "rad", "u": "V"}), "m.toml"), real)
    header = generate(spec).header
    assert "#define M_SAMPLE_TIME 0.30000000000000004 /* seconds per sample" in header
    assert " * Sample time: 0.30000000000000004 s (M_SAMPLE_TIME)\n" in header
    assert " * Units: y in rad, u in V\n" in header
    simple = generate(with_real(spec_from_mapping(mapping(sample_time=0.01), "m.toml"), real)).header
    assert "#define M_SAMPLE_TIME 0.01 " in simple and "Units" not in simple
    assert "SAMPLE_TIME" not in generate(with_real(spec_from_mapping(mapping(), "m.toml"), real)).header


def test_the_example_with_a_sample_time_has_its_macro_in_generated():
    header = (EXAMPLES.parent / "generated" / "hydraulic_manipulator.h").read_text()
    assert "#define HYDRAULIC_MANIPULATOR_SAMPLE_TIME 0.01 " in header and "Units: y in rad, u in V" in header


def test_show_prints_the_sample_time_and_units(tmp_path):
    result = run_sdpgen("show", str(EXAMPLES / "hydraulic_manipulator.toml"))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[1] == "sample time = 0.01 s" and lines[2] == "units: y in rad, u in V"
    assert "sample time" not in run_sdpgen("show", str(EXAMPLES / "paper_example.toml")).stdout


def test_verify_report_states_the_sample_time():
    from sdpgen.verify import Verification, report_text

    figures = dict(name="m", real="double", steps=200, max_y_error=0.0, y_bound=1e-9, max_u_error=0.0, u_bound=1e-9, min_abs_b=1.0, max_abs_u=1.0)
    text = report_text(Verification(**figures, sample_time=0.01))
    assert text.splitlines()[1] == "  sample time      = 0.01 s   (200 samples = 2 s)"
    assert "sample time" not in report_text(Verification(**figures))
    assert Verification(**figures, sample_time=0.01).as_dict()["sample_time"] == 0.01
    assert json.loads(json.dumps(Verification(**figures).as_dict()))["sample_time"] is None


def test_a_sample_time_whose_times_overflow_is_refused():
    """Issue 22 item 8: sample_time = 1e308 was accepted and verify printed '(200 samples = inf s)'."""
    with pytest.raises(sdpgen.SpecError, match=r"^m.toml: sample_time: too large \(expected at most 2.67877e\+300 s, so that the time of "
                                               r"every sample, up to 67108864 of them, is a finite number of seconds; got 1e\+308\)$"):
        spec_from_mapping(mapping(sample_time=1e308), "m.toml")
    from sdpgen.spec.schema import MAX_SAMPLE_TIME, MAX_SAMPLES

    largest = spec_from_mapping(mapping(sample_time=MAX_SAMPLE_TIME, simulation={"steps": 10_000_000}), "m.toml")
    assert math.isfinite(largest.sample_time * MAX_SAMPLES) and math.isfinite(largest.sample_time * largest.simulation.steps)
    assert np.isfinite(time_axis(largest, np.arange(0, MAX_SAMPLES + 1, 2**20, dtype=float))[0]).all()
