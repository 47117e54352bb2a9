"""Hardening item 6: names the C standard library declares or reserves are refused in validation (exit 2)."""

from __future__ import annotations

import re
import tomllib

import pytest

from sdpgen import SpecError, load_model
from sdpgen.spec import spec_from_mapping
from sdpgen.spec.c_names import HEADER_NAMES, reserved_by

from tests.conftest import EXAMPLES

ISSUE_NAMES = ["INFINITY", "HUGE_VAL", "NAN", "NULL", "EOF", "errno", "M_PI", "FP_NAN", "INT32_MAX", "math_errhandling"]
PATTERN_NAMES = ["EAGAIN", "E2BIG", "FE_FOO", "INT24_C", "UINT8_MAX", "int24_t", "uint_fast7_t", "PRIx99", "SCNd8",
                 "isnothing", "tofu", "strange", "memory", "wcsfoo", "LC_PAPER", "SIGUSR1", "SIG_HOLD", "M_LN2l",
                 "cerf", "atomic_thing", "thrd_yield", "FP_ILOGB0", "isfinite", "sin", "printf", "size_t", "bool"]


def mapping(name="t", signals=()):
    return {
        "name": name,
        "model": {"n": 1, "delay": 1, "a": ["0.5"], "b": "2.0", "signals": list(signals)},
        "design": {"poles": [0.1, 0.2]},
    }


@pytest.mark.parametrize("name", ISSUE_NAMES + PATTERN_NAMES)
def test_signal_named_by_the_c_library_is_refused(name):
    with pytest.raises(SpecError, match=re.escape("m.toml: model.signals[0]: ") + r".*(declared or reserved by the C standard library|reserved name)") as info:
        spec_from_mapping(mapping(signals=[name]), "m.toml")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ISSUE_NAMES + PATTERN_NAMES)
def test_model_name_reserved_by_the_c_library_is_refused(name):
    with pytest.raises(SpecError, match=re.escape("m.toml: name: ") + r".*(declared or reserved by the C standard library|C keyword|header)"):
        spec_from_mapping(mapping(name=name), "m.toml")


@pytest.mark.parametrize("name, rule", [("INFINITY", "math.h"), ("EOF", "stdio.h"), ("errno", "errno.h"), ("M_PI", "math.h"), ("EWHATEVER", "7.26.3"), ("tofu", "7.26.2")])
def test_message_names_the_header_or_rule(name, rule):
    with pytest.raises(SpecError, match=re.escape(rule)):
        spec_from_mapping(mapping(signals=[name]), "m.toml")


@pytest.mark.parametrize("name", ["paper_example", "w", "w1", "temp", "Temperature", "e_motor", "is_", "To", "Str", "t0", "t12", "fan"])
def test_ordinary_names_stay_valid(name):
    spec_from_mapping(mapping(name=name if name not in ("w", "w1", "t0", "t12") else "t"), "m.toml")
    spec_from_mapping(mapping(signals=[name]), "m.toml")


def test_every_example_still_loads():
    for path in sorted(EXAMPLES.glob("*.toml")):
        load_model(path)
        assert reserved_by(tomllib.loads(path.read_text())["name"]) is None


def test_the_data_is_per_header():
    assert "EOF" in HEADER_NAMES["stdio.h"] and "INFINITY" in HEADER_NAMES["math.h"] and "sinf" in HEADER_NAMES["math.h"]
