"""[operating_point]: the NAME_init it generates compiles warning-free under the strict flags, in every build."""

from __future__ import annotations

import os
import shutil
import subprocess
import tomllib

import pytest

from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping, with_real

from tests.conftest import STRICT_FLAGS

EXTRA = ["-Wdouble-promotion", "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes"]

MODEL = """
name = "op_signal"
[model]
n = 1
delay = 2
a = ["-1 + 0.1/sqrt(y[k-2])"]
b = "0.2 + 0.05*w[k-2] + 0.01*tanh(u[k-3])"
signals = ["w"]
[design]
poles = [0.4, 0.4, 0.4]
[operating_point]
y = 3.0
w = -0.5
"""


@pytest.mark.parametrize("compiler", ["cc", "clang"])
@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_init_at_an_operating_point_compiles_strictly(real, compiler, tmp_path):
    if compiler == "clang" and not shutil.which("clang"):
        pytest.skip("clang not installed")
    compiler = os.environ.get("CC", "cc") if compiler == "cc" else compiler
    spec = with_real(spec_from_mapping(tomllib.loads(MODEL), "op_signal.toml"), real)
    sources = generate(spec)
    (tmp_path / sources.header_name).write_text(sources.header)
    (tmp_path / sources.source_name).write_text(sources.source)
    init = sources.source.split("void op_signal_init(op_signal_state *s)")[1].split("\n}\n")[0]
    # the point's constants are in NAME_init: the signal first, then the settle at y0 and u0
    assert "sample.signal[0] = " in init and "op_signal_settle(s, " in init
    assert ("3.0" in init) if real != "fixed" else ("INT32_C(" in init)
    assert "The operating point: the state after an infinite run at y = 3.0, u = " in sources.header
    command = [compiler, *STRICT_FLAGS, *EXTRA, "-O2", "-c", sources.source_name, "-o", "out.o"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == "", result.stderr
