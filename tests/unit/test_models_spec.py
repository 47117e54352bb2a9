"""Identified models in the model file: lookup tables, short lags, measured signals and [plant], validated in Python."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import sdpgen
from sdpgen import load_model
from sdpgen.expr import Table, table_lookup
from sdpgen.spec import spec_from_mapping

from tests.helpers.models import short_lag_mapping


@pytest.mark.parametrize("x", [(-1.0, 0.0, 1.0, 2.0, 3.0), (-1.0, 0.2, 0.3, 2.0, 3.0)])
def test_table_interpolation_clamps_and_matches_numpy(x):
    table = Table(arg=None, x=x, v=(1.0, -2.0, 0.5, 0.25, 4.0))
    lookup = table_lookup(table)
    points = np.linspace(-3.0, 5.0, 401)
    assert [lookup(p) for p in points] == pytest.approx(list(np.interp(points, x, table.v)), rel=1e-14, abs=1e-14)
    assert lookup(-100.0) == 1.0 and lookup(100.0) == 4.0  # clamped to the end values
    assert math.isnan(lookup(math.nan))
    assert (table.uniform_step is not None) == (x == (-1.0, 0.0, 1.0, 2.0, 3.0))


def write_model(tmp_path, a1, files=None):
    for name, text in (files or {}).items():
        (tmp_path / name).write_text(text)
    path = tmp_path / "model.toml"
    path.write_text(f'name = "t"\n[model]\nn = 1\ndelay = 1\na = [{json.dumps(a1)}]\nb = 1.0\n[design]\npoles = [0.1, 0.2]\n')
    return path


@pytest.mark.parametrize(
    "expression, files, reason",
    [
        ('table(y[k-1], file="missing.csv")', {}, "table file 'missing.csv': not found"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "x,v\n0,1\n1,oops\n"}, "table file 'a.csv': row 3: not a number"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "0,1\n1,2\n1,3\n"}, "table file 'a.csv': row 3: breakpoints must be strictly increasing"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "0,1\n1,2,3\n"}, "table file 'a.csv': row 2: expected 2 columns"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "0,1\n1,inf\n"}, "table file 'a.csv': row 2: not finite"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "x,v\n0,1\n"}, "needs at least 2 data rows"),
        ("table(y[k-1], x=[0, 1, 2], v=[1, 2])", {}, "x and v differ in length"),
        ("table(y[k-1], x=[0], v=[1])", {}, "needs at least 2 points"),
        ("table(y[k-1], x=[0, 0, 1], v=[1, 2, 3])", {}, "breakpoints must be strictly increasing"),
        ("table(y[k-1], x=[0, 1e400], v=[1, 2])", {}, "not a finite double"),
        ("table(y[k-1], x=[0, y[k-1]], v=[1, 2])", {}, "must hold constant numbers"),
        ("table(y[k-1], x=0, v=[1, 2])", {}, "must be a list of numbers"),
        ("table(y[k-1], y=[0, 1], v=[1, 2])", {}, "table data must be x= and v=, or file="),
    ],
)
def test_table_validation_names_file_field_and_row(tmp_path, expression, files, reason):
    path = write_model(tmp_path, expression, files)
    with pytest.raises(sdpgen.SpecError, match=re.escape(f"{path}: model.a[0]: ") + ".*" + re.escape(reason)) as info:
        load_model(path)
    assert "\n" not in str(info.value)


def test_table_file_with_header_and_comments_is_read_relative_to_the_model(tmp_path):
    path = write_model(tmp_path, 'table(y[k-1], file="a.csv")', {"a.csv": "# comment\nx,v\n\n0,1\n1,3\n"})
    spec = load_model(path)
    (table,) = [spec.model.a[0]]
    assert isinstance(table, Table) and table.x == (0.0, 1.0) and table.v == (1.0, 3.0)


def test_short_lags_are_an_error_by_default_with_a_hint():
    with pytest.raises(sdpgen.SpecError, match=re.escape('mem.toml: model.a[0]: term y[k-1] at shift delay = 3 needs y[k+2]')) as info:
        spec_from_mapping(short_lag_mapping("error"), "mem.toml")
    assert 'future_outputs = "design" or "model"' in str(info.value)


@pytest.mark.parametrize("mode", ["design", "model"])
def test_u_lags_up_to_tau_stay_an_error_in_every_mode(mode):
    mapping = short_lag_mapping(mode)
    mapping["model"]["b"] = "1 + 0.1*u[k-3]"
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: model.b: term u[k-3] at shift delay = 3 needs u[k]")):
        spec_from_mapping(mapping, "mem.toml")


@pytest.mark.parametrize(
    "signals, field, reason",
    [
        (["y"], "model.signals[0]", "reserved name"),
        (["sin"], "model.signals[0]", "reserved name"),
        (["status"], "model.signals[0]", "reserved name"),
        (["int"], "model.signals[0]", "reserved name"),
        (["trusted"], "model.signals[0]", "reserved name"),  # a local of earlier generated steps, still reserved
        (["w", "flags"], "model.signals[1]", "reserved name"),  # a local of the fixed-point NAME_step
        (["v12"], "model.signals[0]", "reserved name"),  # the fixed-point value locals
        (["m_real"], "model.signals[0]", "starts with the model's C prefix"),  # it would shadow the typedef m_real
        (["w", "w"], "model.signals[1]", "declared twice"),
        (["2w"], "model.signals[0]", "not a C identifier"),
        ([3], "model.signals[0]", "not a C identifier"),
    ],
)
def test_signal_names_are_validated(signals, field, reason):
    mapping = {"name": "m", "model": {"n": 1, "delay": 1, "a": [0.5], "b": 1, "signals": signals}, "design": {"poles": [0, 0]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape(f"mem.toml: {field}: {reason}")):
        spec_from_mapping(mapping, "mem.toml")


def test_signal_lags_and_profiles_are_validated():
    base = {"name": "m", "model": {"n": 1, "delay": 2, "a": [0.5], "b": "1 + 0.1*w[k-1]", "signals": ["w"]}, "design": {"poles": [0, 0, 0]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: model.b: term w[k-1] at shift delay = 2 needs w[k+1]")):
        spec_from_mapping(base, "mem.toml")
    base["model"]["b"] = "1 + 0.1*v[k-2]"
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: model.b: invalid expression")):
        spec_from_mapping(base, "mem.toml")
    base["model"]["b"] = "1 + 0.1*w[k-2]"
    base["simulation"] = {"signals": {"v": [[0, 1.0]]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: simulation.signals.v: unknown key")):
        spec_from_mapping(base, "mem.toml")
    base["simulation"] = {"signals": {"w": [[1, 1.0]]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: simulation.signals.w[0]: profile must start at sample 0")):
        spec_from_mapping(base, "mem.toml")
    base["simulation"] = {}
    assert spec_from_mapping(base, "mem.toml").simulation.signals == (("w", ((0, 0.0),)),)


def test_plant_section_is_validated_like_the_model():
    mapping = short_lag_mapping("model", plant={"n": 2, "delay": 3, "a": ["y[k]"], "b": 1})
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: plant.a: wrong number of a-parameters (expected n = 2, got 1)")):
        spec_from_mapping(mapping, "mem.toml")
    mapping["plant"]["a"] = ["y[k]", 0.1]
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: plant.a[0]: term y[k] is not a past value")):
        spec_from_mapping(mapping, "mem.toml")
    mapping["plant"]["extra"] = 1
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: plant.extra: unknown key")):
        spec_from_mapping(mapping, "mem.toml")
