"""Hardening item 12: NaN/Inf handling survives finite-math optimisation.

Firmware is often built with ``-Ofast`` / ``-ffast-math`` / ``-ffinite-math-only``,
under which the compiler may assume ``isfinite(x)`` is always true. The
generated C tests the IEEE bit pattern instead, so a driver compiled with those
flags (gcc and clang) must give finite u and the same status flags as at -O2
when fed NaN and Inf outputs, commands, signals and init_at arguments.
"""

from __future__ import annotations

import math
import re
import subprocess

import pytest

import sdpgen
from sdpgen.pipeline import generate
from sdpgen.spec import with_real

from tests.conftest import EXAMPLES, require

MODELS = (("paper_example", "double"), ("paper_example", "float"), ("scheduled_fan", "double"), ("identified_tables", "float"))
FLAGS = (("-O2",), ("-Ofast",), ("-O2", "-ffinite-math-only"), ("-O2", "-ffast-math"), ("-Os", "-ffast-math"))

# (call, y, r, signal value): "step", or "init_at" (y0, u0, signal)
SCENARIO = (
    ("init_at", "0.5", "-3", "0"),
    ("step", "0.5", "0.5", "0"),
    ("step", "nan", "1", "0"),
    ("step", "inf", "1", "0"),
    ("step", "-inf", "1", "0"),
    ("step", "0.6", "nan", "0"),
    ("step", "0.6", "inf", "0"),
    ("step", "0.6", "1", "nan"),
    ("step", "nan", "nan", "inf"),
    ("step", "0.7", "1", "0"),
    ("init_at", "nan", "0", "0"),
    ("step", "0.1", "0.1", "0"),
    ("init_at", "0.2", "inf", "0"),
    ("init_at", "0.2", "-0.5", "nan"),
    ("init_at", "-inf", "nan", "0"),
    ("step", "0.1", "0.2", "0"),
    ("init_at", "1e300", "1e300", "0"),
    ("step", "1e300", "-1e300", "0"),
    ("step", "0.3", "0.2", "0"),
)


def spec_name(model_name: str, real: str) -> str:
    return with_real(sdpgen.load_model(EXAMPLES / f"{model_name}.toml"), real).name


def _driver(name: str, real: str, signals: int) -> str:
    """A C program that runs SCENARIO and prints u (after each step) and the status."""
    lines = [
        f'#include "{name}.h"',
        "#include <stdio.h>",
        "#include <stdlib.h>",
        "",
        "int main(int argc, char **argv)",
        "{",
        f"    {name}_state s;",
        "    int i;",
        f"    {name}_init(&s);",
        "    for (i = 1; i + 3 < argc; i += 4) {",
        f"        const {name}_real y = ({name}_real)strtod(argv[i + 1], NULL);",
        f"        const {name}_real r = ({name}_real)strtod(argv[i + 2], NULL);",
        f"        const {name}_real w = ({name}_real)strtod(argv[i + 3], NULL);",
        "        (void)w;",
        "        if (argv[i][0] == 'i') {",
        f"            {name}_init_at(&s, y, r{', w' * signals});",
        f'            printf("init_at - %u\\n", {name}_status(&s));',
        "        } else {",
        f"            const {name}_real u = {name}_step(&s, y, r{', w' * signals});",
        f'            printf("step %.9g %u\\n", (double)u, {name}_status(&s));',
        "        }",
        "    }",
        "    return 0;",
        "}",
        "",
    ]
    return "\n".join(lines)


def _run(compiler: str, flags: tuple[str, ...], folder, name: str) -> list[tuple[str, str, int]]:
    binary = folder / f"{name}_{compiler.rsplit('/', 1)[-1]}_{'_'.join(flag.strip('-') for flag in flags)}"
    command = [compiler, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", *flags, "driver.c", f"{name}.c", "-o", str(binary), "-lm"]
    result = subprocess.run(command, cwd=folder, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(command)}\n{result.stderr}"
    arguments = [item for call in SCENARIO for item in call]
    output = subprocess.run([str(binary), *arguments], capture_output=True, text=True, check=True).stdout
    rows = []
    for line in output.splitlines():
        call, u, status = line.split()
        rows.append((call, u, int(status)))
    assert len(rows) == len(SCENARIO)
    return rows


@pytest.mark.parametrize("model_name, real", MODELS, ids=[f"{m}-{r}" for m, r in MODELS])
def test_non_finite_handling_survives_fast_math(model_name, real, tmp_path):
    compilers = [require("gcc"), require("clang")]
    spec = with_real(sdpgen.load_model(EXAMPLES / f"{model_name}.toml"), real)
    sources = generate(spec)
    (tmp_path / sources.header_name).write_text(sources.header)
    (tmp_path / sources.source_name).write_text(sources.source)
    (tmp_path / "driver.c").write_text(_driver(spec.name, real, len(spec.model.signals)))

    expected = _run(compilers[0], ("-O2",), tmp_path, spec.name)
    assert any(status for _, _, status in expected), "the scenario must raise flags"
    tolerance = 1e-4 if real == "float" else 1e-9
    for compiler in compilers:
        for flags in FLAGS:
            got = _run(compiler, flags, tmp_path, spec.name)
            where = f"{compiler} {' '.join(flags)}"
            for index, ((call, u, status), (_, u_expected, status_expected)) in enumerate(zip(got, expected)):
                assert status == status_expected, f"{where}: call {index} ({SCENARIO[index]}): status {status}, at -O2 {status_expected}"
                if call == "step":
                    assert math.isfinite(float(u)), f"{where}: call {index} ({SCENARIO[index]}): u = {u}"
                    assert float(u) == pytest.approx(float(u_expected), rel=tolerance, abs=tolerance), f"{where}: call {index}"


def test_generated_c_calls_no_classification_macro():
    """The float/double C classifies by bit pattern only (isfinite/isnan vanish under -ffinite-math-only)."""
    for model_name, real in MODELS:
        source = generate(with_real(sdpgen.load_model(EXAMPLES / f"{model_name}.toml"), real)).source
        code = re.sub(r"/\*.*?\*/", "", source, flags=re.DOTALL)
        assert not re.search(r"(?<!\w)(isfinite|isnan|isinf|fpclassify)\s*\(", code), f"{model_name}/{real}"
        assert f"{spec_name(model_name, real)}_isfinite(" in code


# memset/memcpy: emitted by the compiler for the sample's "= {0}" and the gain-set
# struct copies on some targets (arm-none-eabi-gcc), not by the classification.
_ALLOWED = {"atan", "atanf", "fabs", "fabsf", "exp", "expf", "sqrt", "sqrtf", "tanh", "tanhf", "pow", "powf", "log", "logf", "memset", "memcpy"}


@pytest.mark.parametrize("compiler, flags", [
    ("gcc", ("-O2",)),
    ("gcc", ("-Os", "-ffast-math")),
    ("arm-none-eabi-gcc", ("-Os", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")),
    ("arm-none-eabi-gcc", ("-O2", "-ffast-math", "-mcpu=cortex-m0plus", "-mthumb")),
])
@pytest.mark.parametrize("model_name, real", MODELS, ids=[f"{m}-{r}" for m, r in MODELS])
def test_classification_calls_nothing(compiler, flags, model_name, real, tmp_path):
    """The bit tests compile to register moves and masks: compiled out of line (-fno-inline),
    NAME_isfinite (finite-math builds only) and NAME_isnan contain no call, and the object calls
    no classifier."""
    tool = require(compiler)
    prefix = "arm-none-eabi-" if compiler.startswith("arm") else ""
    nm, objdump = require(prefix + "nm"), require(prefix + "objdump")
    spec = with_real(sdpgen.load_model(EXAMPLES / f"{model_name}.toml"), real)
    sources = generate(spec)
    (tmp_path / sources.header_name).write_text(sources.header)
    (tmp_path / sources.source_name).write_text(sources.source)
    for extra in ((), ("-fno-inline",)):
        command = [tool, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", *flags, *extra, "-c", sources.source_name, "-o", "out.o"]
        result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        undefined = subprocess.run([nm, "-u", "out.o"], cwd=tmp_path, capture_output=True, text=True, check=True).stdout.split()
        called = {name for name in undefined if name not in ("U", "w")}
        unexpected = {name for name in called if name not in _ALLOWED and not name.startswith("__aeabi_")}
        unexpected |= {name for name in called if "cmpun" in name}  # a NaN compare: the bit test is not one
        assert not unexpected, f"{compiler} {' '.join(flags + extra)}: calls {sorted(unexpected)}"
    listing = subprocess.run([objdump, "-d", "out.o"], cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    finite_math = any(flag in ("-ffast-math", "-Ofast", "-ffinite-math-only") for flag in flags)
    # NAME_isfinite exists only under finite math; an IEEE build tests finiteness by comparisons (NAME_FINITE)
    helpers = (f"{spec.name}_isfinite", f"{spec.name}_isnan") if finite_math else (f"{spec.name}_isnan",)
    if not finite_math:
        assert f"{spec.name}_isfinite" not in listing, "an IEEE build compiled the bit test it does not need"
    for helper in helpers:
        body = re.search(rf"<{helper}>:\n(.*?)(?:\n\n|\Z)", listing, re.DOTALL)
        assert body, f"{helper} not emitted with -fno-inline"
        assert not re.search(r"\s(call|bl|blx|jmp|b\.w)\s", body.group(1)), f"{compiler}: {helper} calls something:\n{body.group(1)}"
