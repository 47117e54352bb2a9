"""Packaging: a non-editable install into a fresh venv that ships the templates."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

from tests.conftest import EXAMPLES, GENERATED, ROOT


def test_pip_install_into_a_fresh_venv_ships_the_templates(tmp_path):
    # A copy of just what the wheel is built from, so the work tree stays clean.
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    shutil.copytree(ROOT / "sdpgen", source / "sdpgen", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "templates", source / "templates")

    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(source)],
        check=True, capture_output=True, text=True,
    )
    (wheel,) = wheels.glob("sdpgen-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for template in ("controller.h.j2", "controller.c.j2", "cffi_cdef.h.j2"):
        assert f"sdpgen/templates/{template}" in names

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    # The fresh venv sees only its own install and the path entry below: no
    # PYTHONPATH of the test run (it would put the work tree's sdpgen first).
    fresh = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)], check=True, capture_output=True, text=True, env=fresh)
    # Dependencies come from the test environment (a path entry only: its
    # editable sdpgen is not activated, the fresh install is found first).
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], check=True, capture_output=True, text=True, env=fresh).stdout.strip()
    Path(purelib, "test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")

    work = tmp_path / "work"
    work.mkdir()
    result = subprocess.run(
        [str(venv / "bin" / "sdpgen"), "generate", str(EXAMPLES / "paper_example.toml"), "-o", "out"],
        cwd=work, capture_output=True, text=True, env=fresh,
    )
    assert result.returncode == 0, result.stderr
    assert (work / "out" / "paper_example.c").read_text() == (GENERATED / "paper_example.c").read_text()
    where = subprocess.run([str(python), "-c", "import sdpgen; print(sdpgen.__file__)"], cwd=work, check=True, capture_output=True, text=True, env=fresh).stdout
    assert where.startswith(str(venv))
