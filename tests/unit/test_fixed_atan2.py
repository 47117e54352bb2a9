"""atan2's fixed-point rules in Python: the integer form and its error bound, the format, the plan, the interval."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sdpgen
from sdpgen.fixedpoint import NodeKind, frac_bits, interval_ranges, to_real
from sdpgen.fixedpoint.rules import RULES, Atan2Plan
from sdpgen.fixedpoint.rules.atan2 import atan2_integer, atan2_table
from sdpgen.pipeline import fixed_spec
from sdpgen.spec import spec_from_mapping

from tests.helpers.models import ATAN2, _spec


@pytest.mark.parametrize("word, rounding", [(32, "nearest"), (32, "floor"), (16, "nearest"), (16, "floor")])
@pytest.mark.parametrize("table_size", [9, 257])
def test_integer_atan2_is_within_its_stated_error_everywhere(word, rounding, table_size):
    table = atan2_table(word, table_size, rounding, word - 3)
    limit = (1 << (word - 1)) - 1
    half_pi = math.floor(math.ldexp(math.pi / 2, word - 1) + 0.5)

    def angle(y: int, x: int) -> int:
        flags = [0]
        result = atan2_integer(y, x, table, word - 2, half_pi, rounding, limit, flags)
        assert flags == [0], (y, x)  # never saturates
        return result

    # the axes and the origin are exact
    for magnitude in (1, 2, 12345 % limit, limit):
        assert angle(0, magnitude) == 0 and angle(0, -magnitude) == 2 * half_pi
        assert angle(magnitude, 0) == half_pi and angle(-magnitude, 0) == -half_pi
    assert angle(0, 0) == 0
    assert len(table.values) <= table_size
    rng = np.random.default_rng(word + table_size)
    worst = 0.0
    for _ in range(4000):
        y, x = (int(v) >> int(s) for v, s in zip(rng.integers(-limit, limit + 1, 2), rng.integers(0, word - 1, 2)))
        for a, b in ((y, x), (x, x), (-x, x), (y, -y)):  # and the diagonals
            if a or b:
                value = angle(a, b)
                assert -2 * half_pi <= value <= 2 * half_pi
                assert angle(-a, b) == -value or a == 0  # odd in y
                worst = max(worst, abs(to_real(value, table.value_frac) - math.atan2(a, b)))
    assert worst <= table.max_error
    assert worst > table.max_error / 20  # the stated error is not vacuous


def test_a_larger_table_states_a_smaller_error():
    assert atan2_table(32, 1025, "nearest", 29).max_error < atan2_table(32, 257, "nearest", 29).max_error / 10


@pytest.mark.parametrize(
    "box",
    [((0.1, 2.0), (0.5, 3.0)), ((0.1, 2.0), (-3.0, -0.5)), ((-2.0, -0.1), (-3.0, -0.5)), ((-2.0, -0.1), (0.5, 3.0)),
     ((-1.0, 1.0), (0.5, 3.0)), ((-1.0, 1.0), (-3.0, -0.5)), ((-1.0, 1.0), (-1.0, 1.0)), ((0.0, 1.0), (-2.0, 0.0)),
     ((-1.0, 0.0), (-2.0, -1.0)), ((0.0, 0.0), (1.0, 2.0)), ((0.5, 1.0), (-1.0, 1.0)), ((-math.inf, math.inf), (1.0, 2.0))],
)
def test_the_interval_rule_encloses_atan2_over_the_box(box):
    (y_low, y_high), (x_low, x_high) = box
    low, high = RULES[NodeKind.ATAN2].interval(None, 0, None, [box[0], box[1]])
    assert -math.pi <= low <= high <= math.pi
    rng = np.random.default_rng(3)
    finite = [max(-1e6, min(1e6, end)) for end in (y_low, y_high, x_low, x_high)]
    ys = np.concatenate([rng.uniform(finite[0], finite[1], 2000), finite[:2]])
    xs = np.concatenate([rng.uniform(finite[2], finite[3], 2000), finite[2:]])
    for y in ys:
        for x in xs[::50]:
            assert low - 1e-12 <= math.atan2(y, x) <= high + 1e-12, (y, x)


def _first_quadrant(steps_reference):
    """atan2 of two positive, slowly moving arguments: its angle stays below pi/2."""
    data = _spec(None, b="1.0 + 0.1*atan2(0.5 + 0.1*y[k-1], 2 + u[k-2])")
    data["simulation"]["reference"] = steps_reference
    return spec_from_mapping(data, "m.toml")


def test_the_scaling_run_sets_atan2_format_at_most_pi_and_finer_where_the_run_stays_small():
    program = fixed_spec(spec_from_mapping({**ATAN2, "codegen": {"real": "fixed"}}, "angle.toml"))
    nodes = [index for index, node in enumerate(program.nodes) if node.kind == NodeKind.ATAN2]
    assert len(nodes) == 3
    pi_frac = frac_bits(math.pi, 32)
    for index in nodes:
        low, high = program.observed[index]
        assert -math.pi <= low < 0.0 < high <= math.pi  # the run went round (both signs)
        assert program.fracs[index] == max(frac_bits(2.0 * max(-low, high), 32), pi_frac)  # headroom 2, never coarser than pi's
        assert program.limit * 2.0 ** -program.fracs[index] >= math.pi
    small = fixed_spec(_first_quadrant([[0, 0.0], [10, 0.2]]))
    (index,) = [index for index, node in enumerate(small.nodes) if node.kind == NodeKind.ATAN2]
    low, high = small.observed[index]
    assert 0.0 < low <= high < 0.4
    assert small.fracs[index] == frac_bits(2.0 * high, 32) > pi_frac  # a finer format than pi's
    wide = fixed_spec(_first_quadrant([[0, 0.0], [10, 0.2]]), runs=[(sdpgen.Plant.from_model(_first_quadrant([[0, 0.0]])), [[0, 0.0], [5, -30.0]])])
    assert wide.observed[index][0] < -3.0  # an extra scaling run widens it (y and 2 + u far below 0: the third quadrant)
    assert wide.fracs[index] == pi_frac


def test_the_plan_aligns_both_operands_to_the_coarser_format():
    data = _spec(None, b="1.0 + 0.1*atan2(y[k-1], 40*u[k-2])")
    program = fixed_spec(spec_from_mapping(data, "m.toml"))
    (index,) = [index for index, node in enumerate(program.nodes) if node.kind == NodeKind.ATAN2]
    plan = program.plans[index]
    assert isinstance(plan, Atan2Plan)
    y_frac, x_frac = program.fracs[plan.y], program.fracs[plan.x]
    assert y_frac > x_frac and plan.align_y == y_frac - x_frac and plan.align_x == 0
    assert plan.shift == 31 - program.fracs[index] and plan.ratio_bits == 30
    assert program.tables[index].value_frac == 31 and program.tables[index].argument_frac == 30


def test_intervals_enclose_the_atan2_run():
    program = fixed_spec(spec_from_mapping({**ATAN2, "codegen": {"real": "fixed"}}, "angle.toml"))
    for index, ((low, high), (seen_low, seen_high)) in enumerate(zip(interval_ranges(program), program.observed)):
        if seen_low <= seen_high:
            assert low <= seen_low + 1e-12 * max(1.0, abs(seen_low)) and seen_high <= high + 1e-12 * max(1.0, abs(high)), index
