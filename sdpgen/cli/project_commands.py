"""``init``, ``examples`` and ``cmake-dir``: from the wheel alone to a project of one's own.

The starter project, the example model files and the CMake module ship in
the wheel as package data (``sdpgen.starter``, ``sdpgen.examples``,
``sdpgen.cmake``, from the repository's ``templates/starter/``, ``examples/`` and
``templates/cmake/``); these commands read them from there, never from a checkout.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import tomllib
from pathlib import Path

import jinja2

from ..errors import SpecError, UsageError
from ..spec import Spec, load_spec, spec_from_mapping
from ..spec.tables import table_files
from ..writer import write_new_files, write_project
from .codes import EXIT_OK

__all__ = ["add_init", "add_examples", "add_cmake_dir", "data_folder", "starter_files"]

#: The starter's files: template in ``templates/starter/`` -> path in the new project ({name} is the model name).
STARTER = {
    "model.toml.j2": "{name}.toml",
    "test_model.py.j2": "tests/test_{name}.py",
    "pytest.ini.j2": "pytest.ini",
    "CMakeLists.txt.j2": "CMakeLists.txt",
    "main.c.j2": "main.c",
    "README.md.j2": "README.md",
}

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: Where each data package lives in the repository (pyproject.toml's package-dir).
_REPOSITORY_FOLDERS = {"starter": "templates/starter", "cmake": "templates/cmake", "examples": "examples"}


def data_folder(kind: str) -> Path:
    """The folder of the package data ``sdpgen.KIND`` (``starter``, ``examples``, ``cmake``).

    Installed, it is inside the package; in a source checkout (or an editable
    install, whose finder does not resolve these data-only packages) it is the
    repository folder pyproject.toml maps it from.
    """
    try:
        found = importlib.util.find_spec(f"sdpgen.{kind}")
    except ModuleNotFoundError:
        found = None
    if found is not None and found.submodule_search_locations:
        return Path(list(found.submodule_search_locations)[0])
    return Path(__file__).resolve().parents[2] / _REPOSITORY_FOLDERS[kind]


def starter_files(name: str) -> dict[str, bytes]:
    """The starter project for the model ``name``: relative path -> content.

    Raises
    ------
    UsageError
        If ``name`` is not a C identifier.
    SpecError
        If the starter's model file does not validate with that name (a reserved name, say).
    """
    if not _IDENTIFIER.match(name):
        raise UsageError(f"--name: not a C identifier (expected letters, digits and _, not starting with a digit, got {name!r})")
    folder = data_folder("starter")
    environment = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(folder)), undefined=jinja2.StrictUndefined, keep_trailing_newline=True, autoescape=False,
    )
    files = {
        target.format(name=name): environment.get_template(template).render(name=name, upper=name.upper()).encode("utf-8")
        for template, target in STARTER.items()
    }
    model_name = f"{name}.toml"
    spec_from_mapping(tomllib.loads(files[model_name].decode("utf-8")), model_name)  # the name's own rules, before anything is written
    return files


def add_init(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "init", help="write a starter project (model, pytest test, CMakeLists.txt, main.c)",
        description=(
            "Create DIR with a starter project: a commented model file, a pytest test through sdpgen's plugin, "
            "a CMakeLists.txt that generates the C at build time, and a main.c control loop whose board hooks are stubs. "
            "DIR must be new or empty; it is written completely or not at all."
        ),
    )
    parser.add_argument("directory", metavar="DIR", help="the new project folder")
    parser.add_argument("--name", default="controller", help="the model name: C prefix and file stem (default: controller)")
    parser.set_defaults(run=run_init, needs_spec=False)


def run_init(arguments: argparse.Namespace, spec: Spec | None) -> int:
    files = starter_files(arguments.name)
    write_project(arguments.directory, files)
    print(f"wrote {arguments.directory}/: {', '.join(sorted(files))}")
    print(f"next: cd {arguments.directory} && pytest && cmake -S . -B build && cmake --build build")
    return EXIT_OK


def _examples() -> dict[str, Path]:
    return {path.stem: path for path in sorted(data_folder("examples").glob("*.toml"))}


def _summary(path: Path, width: int = 90) -> str:
    """The first sentence of a model file's leading comment (its description), at most ``width`` characters."""
    words: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        words += line.lstrip("#").split()
    text = " ".join(words)
    sentence = re.split(r"(?<=[.:;])\s", text, maxsplit=1)[0].rstrip(".:;")
    return sentence if len(sentence) <= width else sentence[: width - 3].rstrip() + "..."


def add_examples(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "examples", help="list the shipped example models, or copy one",
        description="Without NAME: list the example model files that ship with sdpgen. With NAME: copy its model file and the CSV table files it reads into -o DIR.",
    )
    parser.add_argument("name", metavar="NAME", nargs="?", help="an example's name, as listed")
    parser.add_argument("-o", "--output", metavar="DIR", default=".", help="where to copy it (default: the current directory); existing files are not overwritten")
    parser.set_defaults(run=run_examples, needs_spec=False)


def run_examples(arguments: argparse.Namespace, spec: Spec | None) -> int:
    examples = _examples()
    if arguments.name is None:
        width = max(len(name) for name in examples)
        for name, path in examples.items():
            print(f"{name:<{width}}  {_summary(path)}".rstrip())
        return EXIT_OK
    if arguments.name not in examples:
        raise UsageError(f"examples: unknown example (expected one of {', '.join(examples)}, got {arguments.name!r})")
    model = examples[arguments.name]
    try:
        tables = table_files(load_spec(model))
    except SpecError as exc:  # a shipped example always loads; if not, it is sdpgen's bug
        raise RuntimeError(f"the shipped example {model} does not load: {exc}") from None
    folder = model.parent.resolve()
    files = {model.name: model.read_bytes()}
    files.update({str(table.relative_to(folder)): table.read_bytes() for table in tables})
    written = write_new_files(arguments.output, files)
    print(f"wrote {', '.join(str(path) for path in written)}")
    return EXIT_OK


def add_cmake_dir(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "cmake-dir", help="print the folder of sdpgen's CMake module",
        description=(
            "Print the folder holding sdpgen.cmake (sdpgen_add_controller) and the arm-none-eabi.cmake toolchain file, "
            "for CMAKE_MODULE_PATH and --toolchain."
        ),
    )
    parser.set_defaults(run=run_cmake_dir, needs_spec=False)


def run_cmake_dir(arguments: argparse.Namespace, spec: Spec | None) -> int:
    print(data_folder("cmake"))
    return EXIT_OK
