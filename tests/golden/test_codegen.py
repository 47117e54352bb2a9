"""Generated C: golden files, determinism, structure of the API."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

import sdpgen
from sdpgen import load_model
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES, GENERATED


GOLDEN = sorted(path.stem for path in EXAMPLES.glob("*.toml"))  # every example has its output in generated/


@pytest.mark.parametrize("name", GOLDEN)
def test_generated_folder_is_what_the_generator_makes_today(name):
    sources = generate(load_model(EXAMPLES / f"{name}.toml"))
    assert (GENERATED / f"{name}.h").read_text(encoding="utf-8") == sources.header
    assert (GENERATED / f"{name}.c").read_text(encoding="utf-8") == sources.source


@pytest.mark.slow
def test_output_is_identical_across_hash_seeds(tmp_path):
    # Every example (tables, signals, predictions included), generated under three hash seeds.
    script = (
        "import sys; from pathlib import Path; from sdpgen.cli import main\n"
        "for spec in sorted(Path(sys.argv[1]).glob('*.toml')):\n"
        "    assert main(['generate', str(spec), '-o', sys.argv[2]]) == 0\n"
    )
    outputs = []
    for seed in ("0", "1", "4242"):
        folder = tmp_path / seed
        environment = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-c", script, str(EXAMPLES), str(folder)], check=True, env=environment, capture_output=True)
        outputs.append({path.name: path.read_bytes() for path in sorted(folder.iterdir())})
    assert len(outputs[0]) == 2 * len(GOLDEN)
    assert outputs[0] == outputs[1] == outputs[2]


def test_no_timestamp_and_version_stamp_is_the_package_version():
    sources = generate(load_model(EXAMPLES / "paper_example.toml"))
    assert f'#define PAPER_EXAMPLE_SDPGEN_VERSION "{sdpgen.__version__}"\n' in sources.header
    # the earlier lower-case name stays, as an alias of the upper-case macro
    assert "#define paper_example_SDPGEN_VERSION PAPER_EXAMPLE_SDPGEN_VERSION " in sources.header
    assert not re.search(r"20\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", sources.header + sources.source)


def test_float_build_is_float_throughout():
    sources = generate(load_model(EXAMPLES / "paper_example_float.toml"))
    body = re.sub(r"/\*.*?\*/", "", sources.source, flags=re.S)
    assert "double" not in body and "double" not in re.sub(r"/\*.*?\*/", "", sources.header, flags=re.S)
    assert "typedef float paper_example_float_real;" in sources.header
    assert "atanf(" in body and "atan(" not in body.replace("atanf(", "")
    literals = re.findall(r"(?<![\w\]])\d+\.\d+(?:e[-+]?\d+)?f?", body)
    assert literals and all(literal.endswith("f") for literal in literals), literals


def test_c_api_and_header_structure():
    sources = generate(load_model(EXAMPLES / "paper_example.toml"))
    header = sources.header
    assert "#ifndef PAPER_EXAMPLE_H" in header and "#define PAPER_EXAMPLE_H" in header
    assert '#ifdef __cplusplus\nextern "C" {' in header
    assert "typedef double paper_example_real;" in header
    assert "void paper_example_init(paper_example_state *s);" in header
    assert "paper_example_real paper_example_step(paper_example_state *s, paper_example_real y, paper_example_real r);" in header
    assert "void paper_example_init_at(paper_example_state *s, paper_example_real y0, paper_example_real u0);" in header
    assert "void paper_example_track(paper_example_state *s, paper_example_real y, paper_example_real r, paper_example_real u_applied);" in header
    assert "unsigned paper_example_status(const paper_example_state *s);" in header
    for flag, value in (("U_LIMIT", 1), ("RATE_LIMIT", 2), ("GAINS_HELD", 4), ("INPUT_FAULT", 8), ("NUMERIC_FAULT", 16)):
        assert f"#define PAPER_EXAMPLE_STATUS_{flag} {value}u" in header
    includes = re.findall(r"#include\s+(\S+)", header + sources.source)
    assert includes == ['"paper_example.h"', "<math.h>", "<stdint.h>"]  # stdint.h: the bit tests of NAME_isfinite
    for forbidden in ("malloc", "calloc", "free(", "M_PI", "M_E"):
        assert forbidden not in sources.source


def test_one_division_per_sample_and_no_matrix_inversion():
    sources = generate(load_model(EXAMPLES / "paper_example.toml"))
    code = re.sub(r"/\*.*?\*/", "", sources.source, flags=re.S)
    assert code.count("/") == 1
    assert ") / sample.gains.divisor;" in code.split("paper_example_real paper_example_step(", 1)[1]


def test_shift_reuse_evaluates_each_sdp_once():
    sources = generate(load_model(EXAMPLES / "paper_example.toml"))
    code = re.sub(r"/\*.*?\*/", "", sources.source, flags=re.S)
    assert code.count("atan(") == 1  # b at shift tau only; shifts 1..tau-1 are stored


def test_cse_shares_subexpressions():
    mapping = {
        "name": "shared",
        "model": {"n": 2, "delay": 1, "a": ["0.1*sin(y[k-1])", "0.2*sin(y[k-1]) + 0.1"], "b": "2 + 0.1*sin(y[k-1])"},
        "design": {"poles": [0.1, 0.2, 0.3]},
    }
    code = generate(spec_from_mapping(mapping)).source
    assert code.count("sin(y)") == 1
