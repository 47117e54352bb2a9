"""What a step calls on Cortex-M: no C library routine (memset, memcpy, memmove) and no fma.

Every example model is generated in every arithmetic (double, float, fixed
where the model has a fixed-point form), all of one arithmetic are linked
into one firmware image per target and optimisation level (newlib-nano,
``--gc-sections``), and the call graph reachable from each ``NAME_step`` is
read off the disassembly: branches to named functions, tail calls included.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

import sdpgen
from sdpgen.errors import DesignError
from sdpgen.pipeline import generate
from sdpgen.spec import with_real
from sdpgen.target import CORES

from tests.conftest import EXAMPLES, require

pytestmark = pytest.mark.toolchain

TARGETS = {name: list(core.flags) for name, core in CORES.items()}  # the cores the target runs use
FORBIDDEN = {"memset", "memcpy", "memmove", "__aeabi_memset", "__aeabi_memcpy", "__aeabi_memmove", "__aeabi_memclr", "fma", "fmaf"}
FUNCTION = re.compile(r"^[0-9a-f]+ <(\S+)>:$")
BRANCH = re.compile(r"\t(?:bl|blx|b|b\.w|b\.n|b[a-z]{2}(?:\.w|\.n)?)\s+[0-9a-f]+ <([^+>]+)(?:\+0x[0-9a-f]+)?>")


def sources(real: str, folder: Path) -> list[tuple[str, int]]:
    """Generate every example with ``real`` into ``folder``: (name, number of step parameters after s)."""
    folder.mkdir(parents=True, exist_ok=True)
    built = []
    for model_file in sorted(EXAMPLES.glob("*.toml")):
        model = sdpgen.load_model(model_file)
        try:
            generated = generate(with_real(model, real))
        except DesignError:  # no fixed-point form (a function that cannot be tabulated)
            continue
        name = generated.name
        (folder / generated.header_name).write_text(generated.header)
        (folder / generated.source_name).write_text(generated.source)
        prototype = re.search(rf"^\S+ {name}_step\({name}_state \*s, (.*)\);$", generated.header, re.M)
        built.append((name, prototype.group(1).count(",") + 1))
    return built


def call_graph(disassembly: str) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    current = None
    for line in disassembly.splitlines():
        header = FUNCTION.match(line)
        if header:
            current = header.group(1)
            graph.setdefault(current, set())
            continue
        branch = BRANCH.search(line)
        if branch and current is not None and branch.group(1) != current:
            graph[current].add(branch.group(1))
    return graph


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, stack = set(), [start]
    while stack:
        function = stack.pop()
        if function not in seen:
            seen.add(function)
            stack.extend(graph.get(function, ()))
    return seen


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_generated_code_has_no_contraction(real, tmp_path):
    for name, _ in sources(real, tmp_path):
        text = (tmp_path / f"{name}.c").read_text()
        assert "FP_CONTRACT" not in text
        assert not re.search(r"\bfmaf?\s*\(", text), name


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
@pytest.mark.parametrize("target", sorted(TARGETS))
def test_step_calls_no_c_library_routine(target, real, tmp_path):
    cross = require("arm-none-eabi-gcc")
    objdump = require("arm-none-eabi-objdump")
    built = sources(real, tmp_path)
    assert built
    main = [f'#include "{name}.h"' for name, _ in built] + ["", "int main(void)", "{"]
    for name, count in built:
        main.append(f"    {{ {name}_state s; {name}_init(&s); (void){name}_step(&s{', 0' * count}); }}")
    main += ["    return 0;", "}", ""]
    (tmp_path / "main.c").write_text("\n".join(main))
    for level in ("-Os", "-O2"):
        image = tmp_path / f"image{level}.elf"
        subprocess.run(
            [cross, *TARGETS[target], "-std=c99", level, "-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections",
             "--specs=nano.specs", "--specs=nosys.specs", "main.c", *(f"{name}.c" for name, _ in built), "-lm", "-o", image.name],
            cwd=tmp_path, check=True, capture_output=True, text=True,
        )
        graph = call_graph(subprocess.run([objdump, "-d", image.name], cwd=tmp_path, check=True, capture_output=True, text=True).stdout)
        for name, _ in built:
            assert f"{name}_step" in graph, name
            called = reachable(graph, f"{name}_step") & FORBIDDEN
            assert not called, f"{target} {level} {real}: {name}_step reaches {sorted(called)}"
