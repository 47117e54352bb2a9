"""The fixed-point controller in Python: spec options, formats, tables and ranges."""

from __future__ import annotations

import pytest

import sdpgen
from sdpgen import DesignError, SpecError, load_model
from sdpgen.fixedpoint import frac_bits, interval_ranges, interval_widening_bits
from sdpgen.pipeline import fixed_spec, generate
from sdpgen.spec import spec_from_mapping, with_real

from tests.conftest import EXAMPLES
from tests.helpers.models import _spec


# ---------------------------------------------------------------- spec


@pytest.mark.parametrize(
    "fixed, codegen, message",
    [
        ({"word": 24}, {}, r"m\.toml: codegen\.fixed\.word: wrong value \(expected one of 16, 32, got integer 24\)"),
        ({"rounding": "up"}, {}, r"codegen\.fixed\.rounding: wrong value \(expected one of 'nearest', 'floor'"),
        ({"headroom": 0.5}, {}, r"codegen\.fixed\.headroom: wrong value \(expected a finite number in 1\.\.1e6, got float 0\.5\)"),
        ({"table_size": 4}, {}, r"codegen\.fixed\.table_size: wrong value \(expected an integer in 9\.\.65537"),
        ({"tolerance": 0}, {}, r"codegen\.fixed\.tolerance: wrong value \(expected a finite number > 0"),
        ({"range_y": [1.0, -1.0]}, {}, r"codegen\.fixed\.range_y: range out of order \(expected min < max, got \[1\.0, -1\.0\]\)"),
        ({"range_y": [1.0]}, {}, r"codegen\.fixed\.range_y: wrong value \(expected \[min, max\], two finite numbers"),
        ({"range_w": [0, 1]}, {}, r"codegen\.fixed\.range_w: unknown key \(expected one of word, rounding"),
        ({"bits": 32}, {}, r"codegen\.fixed\.bits: unknown key"),
        ({"montecarlo_runs": -1}, {}, r"codegen\.fixed\.montecarlo_runs: wrong value \(expected an integer in 0\.\.10000, got integer -1\)"),
        ({"montecarlo_spread": 2}, {}, r"codegen\.fixed\.montecarlo_spread: wrong value \(expected a finite number in 0\.\.1"),
        ({"montecarlo_noise": -0.1}, {}, r"codegen\.fixed\.montecarlo_noise: wrong value \(expected a finite number >= 0"),
        ({"montecarlo_seed": 1.5}, {}, r"codegen\.fixed\.montecarlo_seed: wrong value \(expected an integer >= 0"),
        ({}, {"real": "double"}, r"codegen\.fixed: options of the fixed-point controller without it \(expected real = \"fixed\", got real = 'double'\)"),
    ],
)
def test_fixed_options_errors(fixed, codegen, message):
    with pytest.raises(SpecError, match=message):
        spec_from_mapping(_spec(fixed, codegen), "m.toml")


def test_fixed_options_defaults_and_signal_ranges():
    spec = spec_from_mapping(_spec(None), "m.toml")
    assert spec.codegen.real == "fixed"
    assert spec.codegen.fixed.word == 32 and spec.codegen.fixed.headroom == 2.0
    data = _spec({"range_w": [-3, 3], "range_u": [-2, 2]}, a=["-0.5 + 0.1*w[k-1]"])
    data["model"]["signals"] = ["w"]
    spec = spec_from_mapping(data, "m.toml")
    assert spec.codegen.fixed.range_of("w") == (-3.0, 3.0)
    assert spec.codegen.fixed.range_of("y") is None


def test_variable_exponent_has_no_fixed_point_form():
    spec = spec_from_mapping(_spec(b="1.5 + 0.1*(2 + y[k-1])**u[k-2]"), "m.toml")
    with pytest.raises(DesignError, match=r"m\.toml: codegen\.real: a power with a variable exponent has no fixed-point form"):
        generate(spec)


# ---------------------------------------------------------------- formats


def test_frac_bits_cover_the_magnitude():
    for word in (16, 32):
        for magnitude in (1e-6, 0.3, 0.5, 1.0, 1.5, 7.9, 8.0, 1000.0):
            frac = frac_bits(magnitude, word)
            largest = ((1 << (word - 1)) - 1) * 2.0**-frac
            assert largest >= magnitude * (1 - 2.0 ** -(word - 2))
            assert largest < 4 * magnitude or frac == 2 * word - 2  # not wasteful: within two bits


def test_polynomial_models_need_no_tables():
    program = fixed_spec(spec_from_mapping(_spec(), "m.toml"))
    assert all(table is None for table in program.tables)
    assert "_lookup(" not in generate(spec_from_mapping(_spec(), "m.toml")).source


def test_extra_scaling_runs_widen_the_formats():
    spec = spec_from_mapping(_spec(), "m.toml")
    narrow = fixed_spec(spec)
    wide = fixed_spec(spec, runs=[(sdpgen.Plant.from_model(spec), [[0, 0.0], [10, 6.0]])])
    assert wide.slot_frac("y") < narrow.slot_frac("y")
    assert wide.slot_frac("r") < narrow.slot_frac("r")


@pytest.mark.parametrize("example", ["paper_example_q", "higher_order", "scheduled_fan", "hydraulic_manipulator"])
def test_naive_intervals_enclose_the_run_and_are_wider(example):
    program = fixed_spec(with_real(load_model(EXAMPLES / f"{example}.toml"), "fixed"))
    intervals = interval_ranges(program)
    for index, ((low, high), (seen_low, seen_high)) in enumerate(zip(intervals, program.observed)):
        if seen_low <= seen_high:  # evaluated in the run
            assert low <= seen_low + 1e-12 * max(1.0, abs(seen_low)) and seen_high <= high + 1e-12 * max(1.0, abs(high)), index
    widening, _ = interval_widening_bits(program)
    assert widening > 1.0  # why the formats come from the run
