"""Hardening item 3: non-finite constants never reach the C printer; each is a one-line SpecError or DesignError."""

from __future__ import annotations

import json
import re

import pytest

from sdpgen import DesignError, SpecError, load_model
from sdpgen.design import characteristic_polynomial, design_controller, symbolic_model
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping


def mapping(a="0.5", b="2.0", delay=1, poles=(0.1, 0.2), n=1):
    return {"name": "t", "model": {"n": n, "delay": delay, "a": [a] * n, "b": b}, "design": {"poles": list(poles)}}


@pytest.mark.parametrize(
    "field, a, b",
    [
        ("model.b", "0.5", "2 + 1e200*y[k-1]*1e200"),
        ("model.a[0]", "0.5 + 1e-200*y[k-1]*1e-200", "2.0"),
        ("model.b", "0.5", "2 + y[k-1]" + "*9007199254740992" * 20),
        ("model.a[0]", "1e200*1.5*y[k-1]*1e200", "2.0"),
    ],
)
def test_constant_product_beyond_a_double_is_a_design_error(field, a, b):
    spec = spec_from_mapping(mapping(a=a, b=b), "m.toml")
    with pytest.raises(DesignError, match=re.escape(f"m.toml: {field}: ") + r".*not a finite double") as info:
        generate(spec)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


@pytest.mark.parametrize(
    "table, reason",
    [
        ("table(y[k-1], x=[0, 1e-320], v=[0, 1])", r"slope .* is not a finite double"),
        ("table(y[k-1], x=[0, 5e-324, 1e-323], v=[1, 1, 1])", r"breakpoint step is not a finite double"),
        ("table(y[k-1], x=[-1e308, 1e308], v=[0, 1])", r"x span .* is not a finite double"),
        ("table(y[k-1], x=[0, 1], v=[-1e308, 1e308])", r"slope .* is not a finite double"),
    ],
)
def test_table_whose_slope_or_span_overflows_is_refused(table, reason):
    with pytest.raises(SpecError, match=re.escape("m.toml: model.a[0]: ") + ".*" + reason) as info:
        spec_from_mapping(mapping(a=table), "m.toml")
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_table_file_whose_slope_overflows_is_refused(tmp_path):
    (tmp_path / "a.csv").write_text("0,0\n1e-320,1\n")
    path = tmp_path / "model.toml"
    path.write_text(f'name = "t"\n[model]\nn = 1\ndelay = 1\na = [{json.dumps("table(y[k-1], file=" + json.dumps("a.csv") + ")")}]\nb = 1.0\n[design]\npoles = [0.1, 0.2]\n')
    with pytest.raises(SpecError, match=re.escape(f"{path}: model.a[0]: ") + ".*slope"):
        load_model(path)


def test_design_polynomial_that_overflows_is_a_design_error():
    spec = spec_from_mapping(mapping(delay=1199, poles=[0.9] * 1200), "m.toml")
    assert any(abs(c) == float("inf") or c != c for c in characteristic_polynomial(spec.design.poles))
    with pytest.raises(DesignError, match=re.escape("m.toml: design.poles: ") + r".*not a finite double") as info:
        design_controller(symbolic_model(spec), spec.design.poles)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_constant_gains_that_overflow_are_a_design_error():
    # finite SDPs and poles, but the folded gains of the constant model overflow
    spec = spec_from_mapping(mapping(n=2, a="1e300", b="1e-300", delay=2, poles=[0.1, 0.2, 0.3, 0.4]), "m.toml")
    with pytest.raises(DesignError, match=r"^m\.toml: .*not a finite double"):
        generate(spec)


@pytest.mark.parametrize("a", ["0.0", "0", "-0.0", "1e-310*y[k-1]"])
def test_zero_and_subnormal_constants_stay_valid(a):
    generate(spec_from_mapping(mapping(a=a), "m.toml"))
