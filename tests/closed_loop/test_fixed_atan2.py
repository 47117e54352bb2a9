"""atan2 in fixed point: the model file to a verified integer controller, and the C bit for bit the twin.

The model (tests/helpers/models.py ATAN2) calls atan2 three times with
arguments whose signs all change in the run, and starts at rest on the y = 0
edge, the origin and the x = 0 edge.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

import sdpgen
from sdpgen import FixedTwin
from sdpgen.fixedpoint import SATURATED, NodeKind, to_integer, to_real
from sdpgen.fixedpoint.rules.atan2 import atan2_integer
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping
from sdpgen.verify import verify

from tests.conftest import require
from tests.helpers.c_harness import run, write
from tests.helpers.models import ATAN2, fuzz_c_against_twin

CONFIGURATIONS = [(32, "nearest"), (32, "floor"), (16, "nearest"), (16, "floor")]


def _angle(word: int, rounding: str, **model):
    data = {**ATAN2, "model": {**ATAN2["model"], **model}}
    data["codegen"] = {"real": "fixed", "fixed": {"word": word, "rounding": rounding, "tolerance": 1e-3 if word == 32 else 0.05}}
    return spec_from_mapping(data, "angle.toml")


def _operand_signs(trace) -> set[tuple[float, float]]:
    """The (sign of y, sign of x) pairs the three atan2 calls met over the run, at rest included."""
    y, u = trace.y, trace.u
    k = np.arange(3, len(y))
    pairs = [(y[k - 1], u[k - 2] + 0.2), (y[k - 2], u[k - 3]), (u[k - 2] - 0.1, y[k - 1])]
    return {(float(a), float(b)) for first, second in pairs for a, b in zip(np.sign(first), np.sign(second))}


@pytest.mark.parametrize("word, rounding", CONFIGURATIONS)
def test_atan2_model_verifies_in_fixed_point(word, rounding, workdir):
    spec = _angle(word, rounding)
    verification, trace = verify(spec, workdir)
    assert verification.real == "fixed"
    assert verification.passed, verification
    assert verification.max_u_error == 0.0  # C and twin replay to the same integers and flags
    assert not verification.saturated
    assert verification.max_y_error > 1e-9  # really integers
    signs = _operand_signs(trace)
    assert {(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)} <= signs  # every quadrant
    assert {(0.0, 1.0), (0.0, 0.0), (-1.0, 0.0)} <= signs  # y = 0, the origin, x = 0 (at rest)
    program = sdpgen.build(spec, workdir=workdir).program
    assert sum(node.kind == NodeKind.ATAN2 for node in program.nodes) == 3
    assert "angle_atan2(" in generate(spec).source


def test_long_closed_loop_c_equals_twin_integer_by_integer(workdir):
    spec = _angle(32, "nearest")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = FixedTwin(spec, controller.program)
    plant = sdpgen.Plant.from_model(spec)
    plant.reset()
    levels = np.repeat(np.random.default_rng(25).uniform(-1.2, 1.5, 60), 40)  # every quadrant, many times
    y_frac, r_frac, u_frac = (controller.program.slot_frac(slot) for slot in ("y", "r", "u"))
    for k, r in enumerate(levels):
        y = plant.measure(k)
        y_int, r_int = to_integer(y, y_frac, 32), to_integer(float(r), r_frac, 32)
        u_c = controller.step_integer(y_int, r_int)
        assert u_c == twin.step_integer(y_int, r_int), k
        assert controller.status == twin.status, k
        plant.apply(k, to_real(u_c, u_frac))
    assert len(levels) == 2400


@pytest.mark.parametrize("word, rounding", CONFIGURATIONS)
def test_atan2_extreme_integers_c_equals_twin(word, rounding, workdir):
    """Inputs at and near the word's limits, steps, tracks and init_at: C and twin bit for bit."""
    controller = sdpgen.build(_angle(word, rounding), workdir=workdir)
    twin = sdpgen.fixed_twin(controller)
    limit = (1 << (word - 1)) - 1
    seen = fuzz_c_against_twin(controller, twin, word, 40 + word, [-(limit + 1), limit, 0, 1, -1, 2, -2], word - 2, steps=4000)
    assert seen & SATURATED


def _helper_cases(word: int, seed: int) -> list[tuple[int, int]]:
    """Operand pairs of NAME_atan2 (word-sized, as the aligned operands are): the axes, the diagonals, extremes, random."""
    limit = (1 << (word - 1)) - 1
    edges = [0, 1, -1, 2, -2, 3, limit, -limit, limit - 1, -(limit - 1), 1 << (word - 2), -(1 << (word - 2)), limit // 3]
    cases = [(y, x) for y in edges for x in edges]
    rng = np.random.default_rng(seed)
    for _ in range(15000):
        y, x = (int(v) >> int(s) for v, s in zip(rng.integers(-limit, limit + 1, 2), rng.integers(0, word - 1, 2)))
        cases += [(y, x), (x, x * int(rng.choice([1, -1]))), (y, y + int(rng.integers(-2, 3)))]  # and |y| = |x|, near it
    return [(y, x) for y, x in cases if abs(y) <= limit and abs(x) <= limit]


@pytest.mark.parametrize("word, rounding, arch", [(32, "nearest", "host"), (32, "floor", "host"), (32, "nearest", "armv6m"),
                                                  (32, "floor", "armv6m"), (16, "nearest", "host"), (16, "floor", "host")])
def test_atan2_helper_c_equals_python_and_its_bound(word, rounding, arch, tmp_path):
    """NAME_atan2 called directly with ~45 000 operand pairs: the C's integer and status equal the twin's
    (on ARMv6-M through NAME_long_divide), and every angle is within the table's stated error of atan2."""
    gcc = require("gcc")
    spec = _angle(word, rounding)
    program = sdpgen.build(spec, workdir=tmp_path / "build").program
    index = next(i for i, node in enumerate(program.nodes) if node.kind == NodeKind.ATAN2)
    plan, table = program.plans[index], program.tables[index]
    source = write(spec, tmp_path, "fixed")
    defines = "#define __ARM_ARCH_6M__ 1 /* the ARMv6-M branches on the host */\n" if arch == "armv6m" else ""
    (tmp_path / "atan2.c").write_text(
        f'{defines}#include "{source.name}"\n#include <stdio.h>\n'
        "int main(void)\n{\n    long long y, x;\n"
        "    while (scanf(\"%lld %lld\", &y, &x) == 2) {\n        unsigned status = 0u;\n"
        f"        const angle_wide a = angle_atan2((angle_wide)y, (angle_wide)x, angle_table{plan.table}, {len(table.values) - 1}, "
        f"{table.step_bits}, {plan.ratio_bits}, {plan.half_pi}, &status);\n"
        "        printf(\"%lld %u\\n\", (long long)a, status);\n    }\n    return 0;\n}\n"
    )
    run([gcc, "-std=c99", "-O2", "-Wall", "-Werror", "-Wno-unused-function", f"-I{tmp_path}", "atan2.c", "-o", "atan2"], tmp_path)
    cases = _helper_cases(word, 7 + word)
    lines = "".join(f"{y} {x}\n" for y, x in cases)
    result = subprocess.run([str(tmp_path / "atan2")], input=lines, capture_output=True, text=True, check=True).stdout.split("\n")
    assert len(result) > len(cases)
    worst = 0.0
    for (y, x), line in zip(cases, result):
        flags = [0]
        expected = atan2_integer(y, x, table, plan.ratio_bits, plan.half_pi, rounding, program.limit, flags)
        assert line.split() == [str(expected), str(flags[0])], (y, x)
        assert flags[0] == 0  # the ratio and the lookup never saturate
        if y or x:
            worst = max(worst, abs(to_real(expected, table.value_frac) - math.atan2(y, x)))
    assert worst <= table.max_error
    assert worst > table.max_error / 20  # the bound is not vacuous
