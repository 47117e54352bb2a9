"""``init``, ``examples``, ``cmake-dir`` and ``generate --list-files``: the starter, the shipped data, the build-system hooks."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from sdpgen.cli.project_commands import data_folder
from sdpgen.spec import load_spec
from sdpgen.spec.tables import table_files
from tests.conftest import EXAMPLES, ROOT
from tests.helpers.cli import assert_one_line_error, sdpgen

STARTER_FILES = ["CMakeLists.txt", "README.md", "main.c", "pump.toml", "pytest.ini", "tests/test_pump.py"]


def _tree(folder):
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*") if path.is_file())


def test_init_writes_the_starter_for_the_name(tmp_path):
    result = sdpgen("init", str(tmp_path / "proj"), "--name", "pump")
    assert result.returncode == 0, result.stderr
    project = tmp_path / "proj"
    assert _tree(project) == STARTER_FILES
    model = load_spec(project / "pump.toml")  # a valid model of that name, with comments
    assert model.name == "pump" and (project / "pump.toml").read_text().count("#") > 10
    main_c = (project / "main.c").read_text()
    assert '#include "pump.h"' in main_c and "pump_step(&state, y, board_reference(k))" in main_c and "PUMP_STATUS_" in main_c
    assert "sdpgen_add_controller(pump_controller pump.toml)" in (project / "CMakeLists.txt").read_text()
    assert 'MODEL = "../pump.toml"' in (project / "tests" / "test_pump.py").read_text()
    assert not re.search(r"\{\{|\}\}|\{%", "".join(path.read_text() for path in project.rglob("*") if path.is_file()))
    assert "examples" not in main_c + (project / "CMakeLists.txt").read_text()  # nothing points into a checkout


def test_init_default_name_and_an_existing_empty_directory(tmp_path):
    (tmp_path / "empty").mkdir()
    result = sdpgen("init", str(tmp_path / "empty"))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "empty" / "controller.toml").exists()
    assert [path.name for path in tmp_path.iterdir()] == ["empty"]  # no staging folder left behind


def test_init_refuses_a_non_empty_directory_and_writes_nothing(tmp_path):
    project = tmp_path / "proj"
    project.mkdir()
    (project / "notes.txt").write_text("mine\n")
    result = sdpgen("init", str(project))
    assert_one_line_error(result, 2, f"{project}: cannot create the project (expected a new or empty directory, got a directory that is not empty)")
    assert _tree(project) == ["notes.txt"]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["proj"]
    file = tmp_path / "file"
    file.write_text("")
    assert_one_line_error(sdpgen("init", str(file)), 2, "got a file")


@pytest.mark.parametrize(("name", "message"), [
    ("my-fan", "--name: not a C identifier (expected letters, digits and _, not starting with a digit, got 'my-fan')"),
    ('x"y', "--name: not a C identifier"),
    ("2fan", "--name: not a C identifier"),
    ("int", "name: is a C keyword"),
])
def test_init_refuses_a_bad_name_and_writes_nothing(tmp_path, name, message):
    assert_one_line_error(sdpgen("init", str(tmp_path / "proj"), "--name", name), 2, message)
    assert list(tmp_path.iterdir()) == []


def test_examples_lists_every_shipped_model_with_its_description():
    result = sdpgen("examples")
    assert result.returncode == 0, result.stderr
    listed = [line.split()[0] for line in result.stdout.splitlines()]
    assert listed == sorted(path.stem for path in EXAMPLES.glob("*.toml"))
    assert "paper_example  " in result.stdout and "The paper's worked example" in result.stdout


def test_examples_copies_the_model_and_its_table_files(tmp_path):
    result = sdpgen("examples", "identified_tables", "-o", str(tmp_path / "copy"))
    assert result.returncode == 0, result.stderr
    assert _tree(tmp_path / "copy") == ["identified_a1.csv", "identified_tables.toml"]
    assert (tmp_path / "copy" / "identified_a1.csv").read_bytes() == (EXAMPLES / "identified_a1.csv").read_bytes()
    assert load_spec(tmp_path / "copy" / "identified_tables.toml").name == "identified_tables"  # loads where it was copied
    again = sdpgen("examples", "identified_tables", "-o", str(tmp_path / "copy"))
    assert_one_line_error(again, 2, "identified_tables.toml: cannot write the file (expected a new file, got one that exists")


def test_examples_without_tables_copies_the_model_only(tmp_path):
    assert sdpgen("examples", "paper_example", "-o", str(tmp_path)).returncode == 0
    assert _tree(tmp_path) == ["paper_example.toml"]


def test_examples_unknown_name(tmp_path):
    result = sdpgen("examples", "nope", "-o", str(tmp_path))
    assert_one_line_error(result, 2, "examples: unknown example (expected one of", "got 'nope')")
    assert list(tmp_path.iterdir()) == []


def test_cmake_dir_holds_the_module_and_the_toolchain_file():
    result = sdpgen("cmake-dir")
    assert result.returncode == 0, result.stderr
    (line,) = result.stdout.splitlines()
    folder = Path(line)
    assert (folder / "sdpgen.cmake").is_file() and (folder / "arm-none-eabi.cmake").is_file()
    assert "function(sdpgen_add_controller target model)" in (folder / "sdpgen.cmake").read_text()


def test_generate_list_files_names_outputs_then_inputs_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    result = sdpgen("generate", str(EXAMPLES / "identified_tables.toml"), "-o", str(out), "--list-files")
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        str(out / "identified_tables.h"), str(out / "identified_tables.c"),
        str(EXAMPLES / "identified_tables.toml"), str(EXAMPLES / "identified_a1.csv"),
    ]
    assert not out.exists()


def test_table_files_of_model_and_plant_each_once(tmp_path):
    (tmp_path / "data").mkdir()
    for name in ("a.csv", "data/b.csv"):
        (tmp_path / name).write_text("x,v\n0,0.1\n1,0.2\n")
    text = (EXAMPLES / "paper_example.toml").read_text().replace(
        'b = "0.1*atan(u[k-4]) + 2.5"', 'b = "2.5 + table(u[k-4], file=\\"a.csv\\") + table(y[k-3], file=\\"data/b.csv\\")"'
    ) + '\n[plant]\nn = 1\ndelay = 1\na = ["table(y[k-1], file=\\"data/b.csv\\") - 0.5"]\nb = "table(u[k-2], file=\\"a.csv\\") + 1"\n'
    model = tmp_path / "m.toml"
    model.write_text(text)
    assert tomllib.loads(text)["plant"]["n"] == 1
    assert table_files(load_spec(model)) == ((tmp_path / "a.csv").resolve(), (tmp_path / "data" / "b.csv").resolve())
    assert table_files(load_spec(EXAMPLES / "paper_example.toml")) == ()


def test_the_starter_and_cmake_data_ship_in_the_wheel():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for package, folder in (("sdpgen.starter", "templates/starter"), ("sdpgen.cmake", "templates/cmake"), ("sdpgen.examples", "examples")):
        assert package in setuptools["packages"] and setuptools["package-dir"][package] == folder
        assert data_folder(package.split(".")[1]) == ROOT / folder  # the checkout's fallback agrees
    assert setuptools["package-data"]["sdpgen.examples"] == ["*.toml", "*.csv"]
