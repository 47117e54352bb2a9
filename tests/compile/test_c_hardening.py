"""Hardening items 6 and 14: the cffi build is quiet, and a warning in the generated files is an error.

The generated NAME.c is compiled strictly first (-Werror); cffi's wrapper then
compiles NAME.h again in another context (after Python.h). A warning located in
NAME.c or NAME.h there is a BuildError too; compiler output never reaches the
terminal on success and goes into the BuildError on failure.
"""

from __future__ import annotations

import dataclasses
import uuid

import pytest

import sdpgen
from sdpgen.compile import compile_controller
from sdpgen.errors import BuildError
from sdpgen.pipeline import generate

from tests.conftest import EXAMPLES


@pytest.fixture(scope="module")
def sources():
    return generate(sdpgen.load_model(EXAMPLES / "paper_example.toml"))


def _with_header_tail(sources, tail: str):
    """The sources with ``tail`` appended to the header (a new hash: never a cached build)."""
    return dataclasses.replace(sources, header=sources.header + f"\n/* {uuid.uuid4().hex} */\n" + tail)


# Seen only by cffi's wrapper compile: Python.h defines Py_PYTHON_H, the strict compile of NAME.c does not.
WRAPPER_ONLY_WARNING = "#ifdef Py_PYTHON_H\n#warning sdpgen test: a warning only the wrapper sees\n#endif\n"
WRAPPER_ONLY_ERROR = "#ifdef Py_PYTHON_H\n#error sdpgen test: an error only the wrapper sees\n#endif\n"


def test_warning_in_generated_header_during_cffi_build_is_an_error(sources, tmp_path):
    with pytest.raises(BuildError) as caught:
        compile_controller(_with_header_tail(sources, WRAPPER_ONLY_WARNING), tmp_path)
    message = str(caught.value)
    assert f"{sources.header_name}:" in message
    assert "warning" in message and "a warning only the wrapper sees" in message


def test_failed_cffi_build_quotes_the_compiler(sources, tmp_path, capfd):
    with pytest.raises(BuildError) as caught:
        compile_controller(_with_header_tail(sources, WRAPPER_ONLY_ERROR), tmp_path)
    assert "an error only the wrapper sees" in str(caught.value)
    out, err = capfd.readouterr()
    assert out == "" and err == "", f"compiler output leaked: {out!r} {err!r}"


def test_successful_build_prints_nothing(sources, tmp_path, capfd):
    """A wrapper-compile warning located outside the generated files (here in a header the
    generated one includes) is not an error, and it is not printed either."""
    elsewhere = tmp_path / "elsewhere.h"
    elsewhere.write_text("#warning sdpgen test: a warning outside the generated files\n")
    tail = f'#ifdef Py_PYTHON_H\n#include "{elsewhere}"\n#endif\n'
    capfd.readouterr()
    compiled = compile_controller(_with_header_tail(sources, tail), tmp_path / "build")
    out, err = capfd.readouterr()
    assert out == "" and err == "", f"compiler output on success: {out!r} {err!r}"
    state = compiled.ffi.new(f"{compiled.name}_state *")
    getattr(compiled.lib, f"{compiled.name}_init")(state)
    assert getattr(compiled.lib, f"{compiled.name}_step")(state, 0.0, 0.0) == 0.0
