"""The header's macros in C: the version macro and its alias, the sample time."""

from __future__ import annotations

import sdpgen
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES, STRICT_FLAGS, require
from tests.helpers.c_harness import run, write


def _upper_case_model() -> dict:
    return {"name": "FAN", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1}, "design": {"poles": [0.1, 0.2]}}


def test_version_alias_compiles_and_expands_to_the_version(tmp_path):
    for model in (sdpgen.load_model(EXAMPLES / "paper_example.toml"), spec_from_mapping(_upper_case_model(), "fan.toml")):
        write(model, tmp_path, "double")
        name = model.name
        (tmp_path / "main.c").write_text(
            f'#include <stdio.h>\n#include <string.h>\n#include "{name}.h"\n'
            f"int main(void) {{ return strcmp({name}_SDPGEN_VERSION, {name.upper()}_SDPGEN_VERSION) != 0 || "
            f'printf("%s\\n", {name.upper()}_SDPGEN_VERSION) < 0; }}\n'
        )
        run([require("gcc"), *STRICT_FLAGS, "-Wundef", "main.c", "-o", "main"], tmp_path)
        assert run([str(tmp_path / "main")], tmp_path).stdout.strip() == sdpgen.__version__


def test_sample_time_macro_is_a_double_constant(tmp_path):
    for real in ("double", "float", "fixed"):
        model = sdpgen.load_model(EXAMPLES / "hydraulic_manipulator.toml")
        write(sdpgen.spec.with_real(model, real), tmp_path, real)
        (tmp_path / "main.c").write_text(
            '#include <stdio.h>\n#include "hydraulic_manipulator.h"\n'
            "int main(void) { const double t = HYDRAULIC_MANIPULATOR_SAMPLE_TIME; return printf(\"%.17g\\n\", t) < 0; }\n"
        )
        run([require("gcc"), *STRICT_FLAGS, "main.c", "-o", "main"], tmp_path)
        assert float(run([str(tmp_path / "main")], tmp_path).stdout) == 0.01
