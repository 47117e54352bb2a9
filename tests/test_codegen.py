"""Generated C: golden files, determinism, strict compiles, structure of the API."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import jinja2
import pytest
import sympy as sp

import sdpgen
from sdpgen.codegen import CPrinter, environment
from sdpgen.pipeline import generate
from sdpgen.spec import load_spec, spec_from_mapping, with_real

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
GENERATED = ROOT / "generated"
GOLDEN = sorted(path.stem for path in EXAMPLES.glob("*.toml"))  # every example has its output in generated/
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]

MIXED = {
    "name": "mixed_model",
    "model": {
        "n": 2,
        "delay": 2,
        "a": ["0.1*sin(y[k-2])*tanh(u[k-3]) - 0.4 + pi/10", "exp(-y[k-3]**2)*0.2 + abs(u[k-4])/(1 + u[k-4]**2)"],
        "b": "1.5 + 0.2*atan2(y[k-2], 1 + y[k-3]**2) + 0.1*min(u[k-3], 1) - 0.1*max(sqrt(1 + y[k-2]**2), cosh(0.1*u[k-3]))",
    },
    "design": {"poles": [0.5, "0.3+0.3j", "0.3-0.3j", 0.1]},
}


def cc() -> str:
    compiler = os.environ.get("CC", "cc")
    assert shutil.which(compiler), f"C compiler {compiler!r} not found"
    return compiler


@pytest.mark.parametrize("name", GOLDEN)
def test_generated_folder_is_what_the_generator_makes_today(name):
    sources = generate(load_spec(EXAMPLES / f"{name}.toml"))
    assert (GENERATED / f"{name}.h").read_text(encoding="utf-8") == sources.header
    assert (GENERATED / f"{name}.c").read_text(encoding="utf-8") == sources.source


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
    sources = generate(load_spec(EXAMPLES / "paper_example.toml"))
    assert f'#define paper_example_SDPGEN_VERSION "{sdpgen.__version__}"' in sources.header
    assert not re.search(r"20\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", sources.header + sources.source)


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("mapping_or_example", ["paper_example", "paper_deadbeat", "mixed"])
def test_strict_compile_warning_free(mapping_or_example, real, tmp_path):
    spec = spec_from_mapping(MIXED) if mapping_or_example == "mixed" else load_spec(EXAMPLES / f"{mapping_or_example}.toml")
    sources = generate(with_real(spec, real))
    (tmp_path / sources.header_name).write_text(sources.header)
    (tmp_path / sources.source_name).write_text(sources.source)
    extra = ["-Wdouble-promotion", "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes"]
    command = [cc(), *STRICT, *extra, "-O2", "-c", sources.source_name, "-o", "out.o"]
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


def test_float_build_is_float_throughout():
    sources = generate(load_spec(EXAMPLES / "paper_example_float.toml"))
    body = re.sub(r"/\*.*?\*/", "", sources.source, flags=re.S)
    assert "double" not in body and "double" not in re.sub(r"/\*.*?\*/", "", sources.header, flags=re.S)
    assert "typedef float paper_example_float_real;" in sources.header
    assert "atanf(" in body and "atan(" not in body.replace("atanf(", "")
    literals = re.findall(r"(?<![\w\]])\d+\.\d+(?:e[-+]?\d+)?f?", body)
    assert literals and all(literal.endswith("f") for literal in literals), literals


def test_c_api_and_header_structure():
    sources = generate(load_spec(EXAMPLES / "paper_example.toml"))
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
    assert includes == ['"paper_example.h"', "<math.h>"]
    for forbidden in ("malloc", "calloc", "free(", "M_PI", "M_E"):
        assert forbidden not in sources.source


def test_one_division_per_sample_and_no_matrix_inversion():
    sources = generate(load_spec(EXAMPLES / "paper_example.toml"))
    code = re.sub(r"/\*.*?\*/", "", sources.source, flags=re.S)
    assert code.count("/") == 1
    assert ") / sample.gains.divisor;" in code.split("paper_example_real paper_example_step(", 1)[1]


def test_shift_reuse_evaluates_each_sdp_once():
    sources = generate(load_spec(EXAMPLES / "paper_example.toml"))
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


def test_printer_refuses_unknown_functions_and_unmapped_symbols():
    x = sp.Symbol("x", real=True)
    printer = CPrinter("double", {x: "x"})
    with pytest.raises(Exception, match="foo"):
        printer.doprint(sp.Function("foo")(x))
    with pytest.raises(KeyError, match="z"):
        printer.doprint(sp.Symbol("z") + x)


def test_printer_literals_round_trip_and_powers():
    x = sp.Symbol("x", real=True)
    double = CPrinter("double", {x: "x"})
    single = CPrinter("float", {x: "x"})
    for value in (0.1, -2.5e-300, 1.0 / 3.0, 123456789.123):
        assert float(double.literal(value)) == value
    assert single.literal(0.1) == "0.10000000000000001f"
    assert double.doprint(sp.pi * x) == "3.1415926535897931*x"
    assert double.doprint(x**2) == "(x*x)"
    assert double.doprint(x**-2) == "(1.0/(x*x))"
    assert double.doprint(sp.Integer(2) ** 64 * x) == "1.8446744073709552e+19*x"
    assert single.doprint(sp.sin(x) + sp.Abs(x)) in ("fabsf(x) + sinf(x)", "sinf(x) + fabsf(x)")
    assert double.doprint(sp.sqrt(x)) == "sqrt(x)"


def test_templates_use_strict_undefined():
    with pytest.raises(jinja2.UndefinedError):
        environment().from_string("{{ missing }}").render()


def test_an_sdp_without_a_c_form_is_a_design_error():
    from dataclasses import replace

    from sdpgen.codegen import generate_sources
    from sdpgen.pipeline import design_spec

    design = design_spec(spec_from_mapping(MIXED, "mixed.toml"))
    stored = replace(design.sdps[0], fresh_value=sp.Function("foo")(sp.Symbol("y[k]", real=True)))
    with pytest.raises(sdpgen.DesignError, match=r"^mixed.toml: model: an SDP has no C99 form"):
        generate_sources(replace(design, sdps=(stored,) + design.sdps[1:]))
