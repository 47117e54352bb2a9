"""The CMake module (``sdpgen cmake-dir``): the C regenerated at build time when the model or its CSV tables change."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests.conftest import EXAMPLES, require
from tests.helpers.cli import sdpgen

PROJECT = """cmake_minimum_required(VERSION 3.20)
project(tables_check C)
execute_process(COMMAND sdpgen cmake-dir OUTPUT_VARIABLE dir OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_MODULE_PATH "${dir}")
include(sdpgen)
sdpgen_add_controller(tables models/identified_tables.toml REAL float OUTPUT_DIRECTORY gen)
add_executable(uses_tables main.c)
target_link_libraries(uses_tables PRIVATE tables)
"""

MAIN = """#include "identified_tables.h"
int main(void)
{
    identified_tables_state s;
    identified_tables_init(&s);
    return identified_tables_step(&s, 0.0f, 1.0f) == identified_tables_step(&s, 0.0f, 1.0f) ? 0 : 0;
}
"""


def _env():
    # the work tree's sdpgen (this interpreter's bin/) first on PATH
    return {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}


def _build(cmake, build):
    result = subprocess.run([cmake, "--build", str(build)], capture_output=True, text=True, env=_env())
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_the_c_is_regenerated_when_the_model_or_a_table_file_changes(tmp_path):
    cmake = require("cmake")
    project = tmp_path / "proj"
    (project / "models").mkdir(parents=True)
    assert sdpgen("examples", "identified_tables", "-o", str(project / "models")).returncode == 0
    (project / "CMakeLists.txt").write_text(PROJECT)
    (project / "main.c").write_text(MAIN)
    build = tmp_path / "build"
    configure = subprocess.run([cmake, "-S", str(project), "-B", str(build)], capture_output=True, text=True, env=_env())
    assert configure.returncode == 0, configure.stdout + configure.stderr

    first = _build(cmake, build)
    generated = build / "gen" / "identified_tables.c"
    assert "sdpgen: generating" in first and "typedef float identified_tables_real;" in (build / "gen" / "identified_tables.h").read_text()
    assert "sdpgen: generating" not in _build(cmake, build)  # nothing changed: nothing regenerated

    table = project / "models" / "identified_a1.csv"
    table.write_text(table.read_text().replace("-0.55", "-0.5625"))
    assert "-0.5625" not in generated.read_text()
    assert "sdpgen: generating" in _build(cmake, build)
    assert "-0.5625" in generated.read_text()

    model = project / "models" / "identified_tables.toml"
    model.write_text(model.read_text().replace("poles = [0.5, 0.5,", "poles = [0.45, 0.5,"))
    assert "sdpgen: generating" in _build(cmake, build)


def test_a_bad_model_fails_the_configure_step_with_sdpgen_s_message(tmp_path):
    cmake = require("cmake")
    project = tmp_path / "proj"
    (project / "models").mkdir(parents=True)
    (project / "models" / "identified_tables.toml").write_text((EXAMPLES / "paper_example.toml").read_text().replace("poles = [0.2, 0.2,", "poles = [0.2,"))
    (project / "CMakeLists.txt").write_text(PROJECT)
    (project / "main.c").write_text(MAIN)
    result = subprocess.run([cmake, "-S", str(project), "-B", str(tmp_path / "build")], capture_output=True, text=True, env=_env())
    assert result.returncode != 0
    assert "sdpgen_add_controller(tables)" in result.stderr and "design.poles: wrong number of poles" in result.stderr
    assert shutil.which("sdpgen", path=_env()["PATH"])


# Table file names CMake cannot pass as a dependency as they are: ';' splits a CMake list, '|' and
# '\' are read as separators, ':' as a rule by Make; '[' and ']' group list elements.
ODD_TABLES = ("ta;b.csv", "t|c.csv", "a:b.csv", "b\\sl.csv", "x[1.csv", "y]2.csv")

ODD_MODEL = """format = 1
name = "odd"

[model]
n = 1
delay = 1
a = ["-0.8 + 0.01*table(y[k-1], file=\\"{0}\\") + 0.01*table(y[k-1], file=\\"{1}\\") + 0.01*table(y[k-1], file=\\"{2}\\")"]
b = "0.5 + 0.01*table(y[k-1], file=\\"{3}\\") + 0.01*table(y[k-1], file=\\"{4}\\") + 0.01*table(y[k-1], file=\\"{5}\\")"

[design]
poles = [0.5, 0.5]
"""

ODD_PROJECT = """cmake_minimum_required(VERSION 3.20)
project(odd_tables C)
execute_process(COMMAND sdpgen cmake-dir OUTPUT_VARIABLE dir OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_MODULE_PATH "${dir}")
include(sdpgen)
sdpgen_add_controller(odd models/odd.toml OUTPUT_DIRECTORY gen)
add_executable(uses_odd main.c)
target_link_libraries(uses_odd PRIVATE odd)
"""

ODD_MAIN = MAIN.replace("identified_tables", "odd").replace("0.0f, 1.0f", "0.0, 1.0")  # the model is double


def test_table_files_with_names_cmake_splits_build_and_regenerate(tmp_path):
    # The module once split `generate --list-files` on ';': a table named ta;b.csv broke the build.
    cmake = require("cmake")
    project = tmp_path / "proj"
    (project / "models").mkdir(parents=True)
    (project / "models" / "odd.toml").write_text(ODD_MODEL.format(*(name.replace("\\", "\\\\\\\\") for name in ODD_TABLES)))
    for index, name in enumerate(ODD_TABLES):
        (project / "models" / name).write_text(f"y,v\n-1,{index}\n1,{index + 1}\n")
    (project / "CMakeLists.txt").write_text(ODD_PROJECT)
    (project / "main.c").write_text(ODD_MAIN)
    listed = sdpgen("generate", str(project / "models" / "odd.toml"), "--list-files")
    assert listed.returncode == 0, listed.stderr
    assert [Path(line).name for line in listed.stdout.splitlines()[3:]] == list(ODD_TABLES)
    build = tmp_path / "build"
    configure = subprocess.run([cmake, "-S", str(project), "-B", str(build)], capture_output=True, text=True, env=_env())
    assert configure.returncode == 0, configure.stdout + configure.stderr
    assert "sdpgen: generating" in _build(cmake, build)
    assert "sdpgen: generating" not in _build(cmake, build)  # nothing changed: nothing regenerated
    generated = build / "gen" / "odd.c"
    for index, name in enumerate(ODD_TABLES):  # an edit of each table regenerates the C with its new values
        (project / "models" / name).write_text(f"y,v\n-1,{index}\n1,{index + 0.0625}\n")
        assert "sdpgen: generating" in _build(cmake, build), name
        assert repr(index + 0.0625) in generated.read_text(), name
        (project / "models" / name).write_text(f"y,v\n-1,{index}\n1,{index + 1}\n")
        _build(cmake, build)
