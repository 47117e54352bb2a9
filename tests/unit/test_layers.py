"""The package's layout: imports point one way down the pipeline, and the size limits hold.

Each module of ``sdpgen`` belongs to one layer; a module may import from its
own package or module and from lower layers, never from a higher one or a
sibling of its own layer. The root package (``sdpgen/__init__.py``) sits on
top and may import anything; the only thing a stage may take from it is
``__version__``, which it defines before any import.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "sdpgen"

# Bottom to top, in the pipeline's order: spec -> design -> (fixed point) -> codegen ->
# compile -> sim -> (pipeline) -> target (processor in the loop) -> verify, with the analysis, identification and entry points on top.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("contract", "writer"),
    ("expr",),
    ("spec",),
    ("design",),
    ("fixedpoint", "linear"),
    ("codegen",),
    ("compile",),
    ("sim",),
    ("pipeline",),
    ("target",),
    ("verify", "analysis", "identification", "testing", "prove"),
    ("pytest_plugin", "cli"),
)
RANK = {unit: rank for rank, units in enumerate(LAYERS) for unit in units}


def _modules() -> list[tuple[str, Path]]:
    """(dotted name, path) of every module below sdpgen/, the root package excluded."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts != ("sdpgen",):
            found.append((".".join(parts), path))
    return found


def _unit(module: str) -> str:
    """The layer unit of a dotted sdpgen module: its subpackage or top-level module."""
    return module.split(".")[1]


def _imports(module: str, path: Path) -> list[tuple[int, str, tuple[str, ...]]]:
    """(line, absolute module, imported names) of every sdpgen import in ``path``."""
    is_package = path.name == "__init__.py"
    here = module.split(".") if is_package else module.split(".")[:-1]
    result = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            result += [(node.lineno, alias.name, ()) for alias in node.names if alias.name.split(".")[0] == "sdpgen"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "sdpgen":
                result.append((node.lineno, target, tuple(alias.name for alias in node.names)))
    return result


def _violations() -> list[str]:
    problems = []
    for module, path in _modules():
        unit = _unit(module)
        assert unit in RANK, f"{module}: not in any layer of LAYERS (add it where it belongs)"
        for line, target, names in _imports(module, path):
            where = f"{path.relative_to(PACKAGE.parent)}:{line}"
            if target == "sdpgen":
                # "from sdpgen import expr" imports a stage; of the root package itself only
                # the version may be taken (it is defined before the root's own imports)
                stages = [name for name in names if name in RANK]
                if set(names) - set(stages) - {"__version__"}:
                    problems.append(f"{where}: imports {', '.join(names)} from the root package")
                targets = [f"sdpgen.{name}" for name in stages]
            else:
                targets = [target]
            for target in targets:
                other = _unit(target)
                if other == unit:
                    continue
                if RANK[other] > RANK[unit]:
                    problems.append(f"{where}: {unit} (layer {RANK[unit]}) imports {target} (layer {RANK[other]}): climbs up")
                elif RANK[other] == RANK[unit]:
                    problems.append(f"{where}: {unit} imports its sibling {target} of the same layer")
    return problems


def test_imports_point_down_the_pipeline():
    assert _violations() == []


def test_the_check_sees_a_climbing_import(tmp_path, monkeypatch):
    # the walk itself must find an upward import, or the test above proves nothing
    fake = tmp_path / "sdpgen"
    (fake / "spec").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "errors.py").write_text("")
    (fake / "spec" / "__init__.py").write_text("from ..verify import verify\nfrom .. import __version__\n")
    (fake / "verify.py").write_text("from .spec import load_spec\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    problems = _violations()
    assert len(problems) == 1 and "spec (layer 3) imports sdpgen.verify (layer 11): climbs up" in problems[0]


def _function_lengths() -> list[tuple[int, str]]:
    lengths = []
    for module, path in _modules():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lengths.append((node.end_lineno - node.lineno + 1, f"{module}.{node.name}"))
    return sorted(lengths, reverse=True)


def test_layout_limits():
    top_level = sorted(path.name for path in PACKAGE.glob("*.py"))
    assert len(top_level) <= 10, top_level
    subpackages = sorted(path.parent.name for path in PACKAGE.glob("*/__init__.py"))
    assert len(subpackages) >= 4, subpackages
    long_modules = [(len(path.read_text().splitlines()), module) for module, path in _modules() if len(path.read_text().splitlines()) > 600]
    assert long_modules == []
    long_functions = [entry for entry in _function_lengths() if entry[0] > 100]
    assert long_functions == []


@pytest.mark.parametrize("unit", sorted(RANK))
def test_every_layer_exists(unit):
    assert (PACKAGE / f"{unit}.py").exists() or (PACKAGE / unit / "__init__.py").exists()


def test_the_contract_is_the_one_source_of_the_flags():
    import sdpgen
    from sdpgen import contract
    from sdpgen.codegen import flag_macros

    assert [flag.value for flag in contract.FIXED_STATUS_FLAGS] == [1, 2, 4, 8, 16, 32]
    assert [m.macro for m in flag_macros("X", contract.FIXED_STATUS_FLAGS)][-1] == "X_STATUS_SATURATED"
    assert contract.STEP_ORDER == ("condition", "gains", "hold", "law", "limits", "commit")
    controller = sdpgen.reference_controller(sdpgen.load_model(PACKAGE.parent / "examples" / "paper_example.toml"))
    controller.step(float("nan"), 1.0)
    assert controller.status_names == ("INPUT_FAULT",)


def test_every_subpackage_ships_in_the_wheel():
    import tomllib

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    # nested packages too (sdpgen.fixedpoint.rules): every folder below sdpgen/ with an __init__.py
    present = {".".join(("sdpgen", *path.parent.relative_to(PACKAGE).parts)) for path in PACKAGE.rglob("__init__.py")}
    assert present <= listed, f"add to pyproject's packages: {sorted(present - listed)}"




def _private_imports(root: Path) -> set[str]:
    """``path: name`` of every private name (``_x``, not ``__x__``) imported from another sdpgen module.

    Covers the package and the scripts beside it that import it (``bench/``, ``examples/``).
    """
    files = [(module, path) for module, path in _modules()]
    files += [(path.stem, path) for folder in ("bench", "examples") for path in sorted((root / folder).rglob("*.py"))]
    found = set()
    for module, path in files:
        for _, _, names in _imports(module, path):
            found |= {f"{path.relative_to(root)}: {name}" for name in names if name.startswith("_") and not name.startswith("__")}
    return found


def test_no_private_name_is_imported_across_modules():
    found = _private_imports(PACKAGE.parent)
    assert sorted(found) == [], "make the name public (or move it where it is used)"


def test_the_check_sees_a_private_import(tmp_path, monkeypatch):
    fake = tmp_path / "sdpgen"
    (fake / "codegen").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "codegen" / "__init__.py").write_text("from .floating import symbol_names\n")
    (fake / "codegen" / "floating.py").write_text("from ..spec import Spec, _hidden\nfrom .. import __version__\n")
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "run.py").write_text("from sdpgen.codegen.floating import _names\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert _private_imports(tmp_path) == {"sdpgen/codegen/floating.py: _hidden", "bench/run.py: _names"}
