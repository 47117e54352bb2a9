"""Packaging: a wheel built without deprecation warnings, installed into a fresh venv, used as a new user would.

One wheel and one venv serve the whole module. From the installed wheel alone:
``sdpgen generate``, ``sdpgen init`` -> ``pytest`` in the project -> a CMake
host build -> a CMake arm-none-eabi build of Cortex-M objects, and
``sdpgen examples NAME -o DIR`` of a model with CSV tables.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import EXAMPLES, GENERATED, ROOT, require

#: What the wheel is built from (a copy, so the work tree stays clean).
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "sdpgen", "templates", "examples")


@dataclass(frozen=True)
class Installed:
    wheel: Path
    build_log: str  # pip wheel -v: the build backend's own output
    venv: Path
    env: dict  # PATH starts with the venv's bin/, no PYTHONPATH

    def run(self, *command: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
        return subprocess.run(list(command), cwd=cwd, capture_output=True, text=True, env=self.env, timeout=timeout)

    def sdpgen(self, *arguments: str, cwd: Path) -> subprocess.CompletedProcess:
        return self.run(str(self.venv / "bin" / "sdpgen"), *arguments, cwd=cwd)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Installed:
    base = tmp_path_factory.mktemp("packaging")
    source = base / "src"
    source.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__", ".pytest_cache"))
        else:
            shutil.copy(ROOT / name, source / name)
    wheels = base / "wheels"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "-w", str(wheels), str(source)],
        capture_output=True, text=True,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    (wheel,) = wheels.glob("sdpgen-*.whl")

    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    # The fresh venv sees only its own install and the path entry below: no
    # PYTHONPATH of the test run (it would put the work tree's sdpgen first),
    # and its bin/ first on PATH, as after activating it.
    fresh = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    fresh["PATH"] = f"{venv / 'bin'}{os.pathsep}{fresh.get('PATH', '')}"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)], check=True, capture_output=True, text=True, env=fresh)
    # Dependencies (and pytest) come from the test environment (a path entry
    # only: its editable sdpgen is not activated, the fresh install is found first).
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], check=True, capture_output=True, text=True, env=fresh).stdout.strip()
    Path(purelib, "test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return Installed(wheel=wheel, build_log=build.stdout + build.stderr, venv=venv, env=fresh)


def test_the_wheel_builds_without_deprecation_warnings(installed):
    warnings = [line for line in installed.build_log.splitlines() if re.search(r"deprecat|BuildBackendWarning", line, re.IGNORECASE)]
    assert warnings == []
    metadata = zipfile.ZipFile(installed.wheel).read("sdpgen-" + installed.wheel.name.split("-")[1] + ".dist-info/METADATA").decode()
    assert "License-Expression: MIT" in metadata and "License-File: LICENSE" in metadata


def test_the_wheel_ships_templates_starter_cmake_and_examples(installed):
    names = set(zipfile.ZipFile(installed.wheel).namelist())
    templates = {f"sdpgen/templates/{path.name}" for path in (ROOT / "templates").glob("*.j2")}
    assert {"sdpgen/templates/floating.c.j2", "sdpgen/templates/fixed.c.j2", "sdpgen/templates/base.c.j2"} <= templates <= names
    assert {f"sdpgen/starter/{path.name}" for path in (ROOT / "templates" / "starter").iterdir()} <= names
    assert {"sdpgen/cmake/sdpgen.cmake", "sdpgen/cmake/arm-none-eabi.cmake"} <= names
    assert {f"sdpgen/examples/{path.name}" for path in EXAMPLES.glob("*.toml")} <= names
    assert "sdpgen/examples/identified_a1.csv" in names


def test_generate_from_the_installed_wheel(installed, tmp_path):
    result = installed.sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "paper_example.c").read_text() == (GENERATED / "paper_example.c").read_text()
    where = installed.run(str(installed.venv / "bin" / "python"), "-c", "import sdpgen; print(sdpgen.__file__)", cwd=tmp_path).stdout
    assert where.startswith(str(installed.venv))


def test_examples_from_the_installed_wheel_copy_the_model_and_its_tables(installed, tmp_path):
    listed = installed.sdpgen("examples", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert [line.split()[0] for line in listed.stdout.splitlines()] == sorted(path.stem for path in EXAMPLES.glob("*.toml"))
    copied = installed.sdpgen("examples", "identified_tables", "-o", "mine", cwd=tmp_path)
    assert copied.returncode == 0, copied.stderr
    assert sorted(path.name for path in (tmp_path / "mine").iterdir()) == ["identified_a1.csv", "identified_tables.toml"]
    # the copy stands on its own: it generates what the repository's generated/ holds
    result = installed.sdpgen("generate", "mine/identified_tables.toml", "-o", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "identified_tables.c").read_text() == (GENERATED / "identified_tables.c").read_text()


def test_the_starter_from_the_installed_wheel_tests_and_builds_for_host_and_cortex_m(installed, tmp_path):
    cmake = require("cmake")
    require("arm-none-eabi-gcc")
    made = installed.sdpgen("init", "proj", "--name", "pump", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    project = tmp_path / "proj"

    tests = installed.run(str(installed.venv / "bin" / "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider", cwd=project)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert "3 passed" in tests.stdout

    # host: no -D option, only sdpgen (the venv's bin/) on PATH; the loop links and runs
    for step in ([cmake, "-S", str(project), "-B", str(tmp_path / "host")], [cmake, "--build", str(tmp_path / "host")]):
        result = installed.run(*step, cwd=tmp_path)
        assert result.returncode == 0, result.stdout + result.stderr
    assert installed.run(str(tmp_path / "host" / "pump_loop"), cwd=tmp_path).returncode == 0

    # Cortex-M4F through the shipped toolchain file
    folder = installed.sdpgen("cmake-dir", cwd=tmp_path).stdout.strip()
    assert Path(folder).is_relative_to(installed.venv)
    configure = [cmake, "-S", str(project), "-B", str(tmp_path / "m4"), "--toolchain", f"{folder}/arm-none-eabi.cmake"]
    for step in (configure, [cmake, "--build", str(tmp_path / "m4")]):
        result = installed.run(*step, cwd=tmp_path)
        assert result.returncode == 0, result.stdout + result.stderr
    (library,) = (tmp_path / "m4").rglob("libpump_controller.a")
    objects = installed.run("arm-none-eabi-readelf", "-h", "-A", str(library), cwd=tmp_path).stdout
    assert "Machine:                           ARM" in objects and 'Tag_CPU_name: "7E-M"' in objects
    assert (tmp_path / "m4" / "sdpgen" / "pump_controller" / "pump.h").exists()
