"""Issue 22 item 6: no signal name can be a macro of the generated header or source.

The "does not start with the model name and _" rule compared case-sensitively,
so with ``name = "sg"`` the signal ``SG_STATUS_U_LIMIT`` (or ``SG_H``, the
include guard) passed validation and collided with the header's macro: the C
did not compile (exit 3). The macro names here are read from what the
templates emit, for double, float and fixed builds of models with and without
measured signals and a sample time, so a new macro is covered the day it is
added.
"""

from __future__ import annotations

import json
import re

import pytest

from sdpgen import SpecError, load_model
from sdpgen.pipeline import generate
from sdpgen.spec import with_real
from tests.helpers.cli import assert_one_line_error, sdpgen_cli

_DEFINE = re.compile(r"^[ \t]*#[ \t]*define[ \t]+([A-Za-z_][A-Za-z0-9_]*)", re.MULTILINE)

# (name, [model] lines without signals, declared signals, top-level extras): a short name as in the issue,
# one with an underscore and a signal in its SDPs, one with an operating point and tables.
MODELS = {
    "sg": ('n = 1\ndelay = 1\na = ["-0.5"]\nb = "1.0"', [], "sample_time = 0.01\n"),
    "fan_ctl": ('n = 1\ndelay = 2\na = ["-0.8 + 0.1*tanh(y[k-2])"]\nb = "0.6 - 0.2*tanh(w[k-2])"', ["w"], 'sample_time = 0.5\n[units]\ny = "m"\n'),
    "Tank": ('n = 1\ndelay = 1\na = ["-1 + 0.05/sqrt(y[k-1])"]\nb = "0.1*table(y[k-1], x=[0, 1, 2], v=[1.0, 0.9, 0.7])"', [], "[operating_point]\ny = 1.0\n"),
}
POLES = {"sg": "[0.5, 0.5]", "fan_ctl": "[0.5, 0.5, 0.4]", "Tank": "[0.6, 0.6]"}


def _model_text(name: str, signals: list[str]) -> str:
    model, _, extra = MODELS[name]
    head, _, tail = extra.partition("[")
    return (
        f'name = "{name}"\n{head}[model]\n{model}\nsignals = {json.dumps(signals)}\n'
        f"[design]\npoles = {POLES[name]}\n" + (f"[{tail}" if tail else "")
    )


def _macros(tmp_path, name: str) -> set[str]:
    path = tmp_path / f"{name}.toml"
    path.write_text(_model_text(name, MODELS[name][1]))
    spec = load_model(path)
    names: set[str] = set()
    for real in ("double", "float", "fixed"):
        sources = generate(with_real(spec, real))
        names |= set(_DEFINE.findall(sources.header + sources.source + sources.cdef))
    return names


@pytest.mark.parametrize("name", list(MODELS))
def test_every_macro_of_the_generated_c_is_refused_as_a_signal_name(tmp_path, name):
    macros = _macros(tmp_path, name)
    upper = name.upper()
    # the derivation sees what it must: guard, version, flags, the sample time, each build's own macros
    for expected in (f"{upper}_H", f"{upper}_SDPGEN_VERSION", f"{upper}_STATUS_U_LIMIT", f"{upper}_FINITE", f"{upper}_INT_MAX", f"{upper}_Y_FRAC_BITS"):
        assert expected in macros, sorted(macros)
    if "sample_time" in MODELS[name][2]:
        assert f"{upper}_SAMPLE_TIME" in macros
    for macro in sorted(macros):
        for candidate in (macro, macro.lower(), macro[:1] + macro[1:].lower()):
            path = tmp_path / "with_macro.toml"
            path.write_text(_model_text(name, MODELS[name][1] + [candidate]))
            index = len(MODELS[name][1])
            with pytest.raises(SpecError, match=re.escape(f"{path}: model.signals[{index}]: starts with the model's C prefix, compared case-insensitively")):
                load_model(path)


def test_the_issue_case_is_exit_2_before_any_c_is_written(tmp_path):
    path = tmp_path / "sg.toml"
    path.write_text(_model_text("sg", ["SG_STATUS_U_LIMIT"]))
    result = sdpgen_cli("generate", str(path), "-o", str(tmp_path / "out"))
    assert_one_line_error(result, 2, "model.signals[0]: starts with the model's C prefix", "'SG_STATUS_U_LIMIT'")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("signal", ["SGx", "sg", "S_G", "gs_H", "SG"])
def test_names_that_only_resemble_the_prefix_stay_valid(tmp_path, signal):
    path = tmp_path / "sg.toml"
    path.write_text(_model_text("sg", [signal]))
    assert load_model(path).model.signals == (signal,)
