"""Generated C under the strict flags with the host compiler: warning-free, C++-safe header, no globals."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from sdpgen import load_model
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping, with_real

from tests.conftest import EXAMPLES, STRICT_FLAGS
from tests.helpers.models import MIXED


def cc() -> str:
    compiler = os.environ.get("CC", "cc")
    assert shutil.which(compiler), f"C compiler {compiler!r} not found"
    return compiler


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("mapping_or_example", ["paper_example", "paper_deadbeat", "mixed"])
def test_strict_compile_warning_free(mapping_or_example, real, tmp_path):
    spec = spec_from_mapping(MIXED) if mapping_or_example == "mixed" else load_model(EXAMPLES / f"{mapping_or_example}.toml")
    sources = generate(with_real(spec, real))
    (tmp_path / sources.header_name).write_text(sources.header)
    (tmp_path / sources.source_name).write_text(sources.source)
    extra = ["-Wdouble-promotion", "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes"]
    command = [cc(), *STRICT_FLAGS, *extra, "-O2", "-c", sources.source_name, "-o", "out.o"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    # the header also compiles as C++ (extern "C" guard) when a C++ compiler exists
    if shutil.which("g++"):
        (tmp_path / "use.cpp").write_text(f'#include "{sources.header_name}"\nint main() {{ {sources.name}_state s; {sources.name}_init(&s); return 0; }}\n')
        result = subprocess.run(["g++", "-Wall", "-Werror", "-c", "use.cpp", "-o", "use.o"], cwd=tmp_path, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
    # no globals: the object exports exactly the five API functions, holds no
    # data or bss, and its internal functions carry the model prefix too
    symbols = subprocess.run(["nm", "--defined-only", "out.o"], cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    entries = [line.split() for line in symbols.splitlines() if line.strip()]
    exported = sorted(name for _, kind, name in entries if kind.isupper())
    api = [f"{sources.name}_{suffix}" for suffix in ("init", "init_at", "step", "track", "status")]
    assert exported == sorted(api), symbols
    assert not [name for _, kind, name in entries if kind in "bBdDcC"], symbols
    assert all(name.startswith(sources.name + "_") for _, kind, name in entries if kind == "t"), symbols
