"""Every fixed-point consumer covers every node kind: one rules object per kind, one C rule per plan type.

The consumers (the lowering, the double scaling run, the formats, the
planner, the interval cross-check, the twin) dispatch on ``Node.kind``
through ``sdpgen.fixedpoint.rules.RULES``; the C printer dispatches on the
plan type through ``sdpgen.codegen.fixed_printer.C_RULES``. ``coverage_gaps``
names every rule missing from them; it is checked on the real registries
(no gap) and on registries with one entry taken out (that gap, by name).
"""

from __future__ import annotations

import pytest

from sdpgen.codegen import generate_fixed_sources
from sdpgen.codegen.fixed_printer import C_RULES, INLINE_PLANS
from sdpgen.expr import FUNCTIONS
from sdpgen.fixedpoint import FixedTwin, NodeKind, interval_ranges
from sdpgen.fixedpoint.rules import PLAN_TYPES, RULES, KindRules, SignRules
from sdpgen.pipeline import fixed_spec
from sdpgen.spec import spec_from_mapping

#: What each kind's rules object must implement: one method per consumer (a consumer added to KindRules is added here).
CONSUMERS = tuple(sorted(KindRules.__abstractmethods__))

#: Registry functions the fixed-point build refuses, with the reason (none may be refused silently; none is today).
REFUSED: dict[str, str] = {}


def coverage_gaps(rules: dict, c_rules: dict, inline: tuple = INLINE_PLANS, functions: dict = FUNCTIONS) -> list[str]:
    """Every rule a fixed-point consumer would miss, by kind, plan type or function name."""
    gaps = []
    for kind in NodeKind:
        if kind not in rules:
            gaps.append(f"{kind}: no rules object in RULES")
            continue
        owner = rules[kind]
        if kind not in owner.kinds:
            gaps.append(f"{kind}: registered with {type(owner).__name__}, which serves {owner.kinds}")
        for consumer in CONSUMERS:
            method = getattr(type(owner), consumer, None)
            if method is None or getattr(method, "__isabstractmethod__", False):
                gaps.append(f"{kind}: no {consumer} rule")
        if not owner.plan_types:
            gaps.append(f"{kind}: no plan type")
    plan_types = {plan_type for owner in rules.values() for plan_type in owner.plan_types}
    for plan_type in sorted(plan_types, key=lambda plan_type: plan_type.__name__):
        if plan_type not in c_rules and plan_type not in inline:
            gaps.append(f"{plan_type.__name__}: no C rule in C_RULES")
    calls = {name for owner in rules.values() for name in owner.calls}
    for function in functions.values():
        if not function.tabulated and function.sympy not in calls and function.name not in REFUSED:
            gaps.append(f"{function.name}: no fixed-point form (neither tabulated nor a kind's call)")
    return gaps


def test_every_kind_has_every_rule_and_every_plan_its_c():
    assert CONSUMERS == ("double", "format", "interval", "plan", "twin")  # none with a default a kind could silently inherit
    assert coverage_gaps(RULES, C_RULES) == []
    assert set(PLAN_TYPES) <= set(C_RULES) | set(INLINE_PLANS)


@pytest.mark.parametrize("kind", list(NodeKind))
def test_a_kind_without_rules_is_named(kind):
    rules = {other: owner for other, owner in RULES.items() if other != kind}
    gaps = coverage_gaps(rules, C_RULES)
    assert gaps[0] == f"{kind}: no rules object in RULES"
    assert all(gap.startswith(str(kind)) for gap in gaps), gaps  # and the function it lowered, if any


@pytest.mark.parametrize("plan_type", sorted(C_RULES, key=lambda plan_type: plan_type.__name__), ids=lambda t: t.__name__)
def test_a_plan_type_without_c_is_named(plan_type):
    c_rules = {other: rule for other, rule in C_RULES.items() if other is not plan_type}
    assert coverage_gaps(RULES, c_rules) == [f"{plan_type.__name__}: no C rule in C_RULES"]


@pytest.mark.parametrize("consumer", CONSUMERS)
def test_a_kind_without_one_consumer_rule_cannot_be_registered(consumer):
    # a rules class that lacks one consumer's rule: the abstract base refuses to make it, so
    # sdpgen.fixedpoint.rules (which makes every rules object at import) fails to import
    broken = type("BrokenSign", (SignRules,), {consumer: KindRules.__dict__[consumer]})
    with pytest.raises(TypeError, match=rf"abstract method.*{consumer}"):
        broken()


def test_a_function_without_fixed_point_form_is_named():
    rules = dict(RULES)
    rules[NodeKind.SIGN] = type("Uncalled", (SignRules,), {"calls": {}})()
    assert coverage_gaps(rules, C_RULES) == ["sign: no fixed-point form (neither tabulated nor a kind's call)"]


# ---------------------------------------------------------------- every kind through every consumer

EVERY_KIND = {
    "name": "kinds",
    "model": {
        "n": 2,
        "delay": 1,
        "a": ["-0.5 + 0.1*y[k-1]**2", "0.05*abs(u[k-2]) - 0.02*sign(y[k-1] - 0.25)"],
        "b": "1 + 0.1*atan(y[k-1]) + 0.05*min(-y[k-1], 0.5) + 0.05*max(u[k-2], -0.5) + 0.1/(2 + y[k-1]**2)"
             " + 0.05*atan2(y[k-1], u[k-2])",
    },
    "design": {"poles": [0.3, 0.2, 0.1]},
    "codegen": {"real": "fixed"},
    "simulation": {"steps": 60, "reference": [[0, 0.0], [5, 1.0], [30, -1.0]]},
}


def test_one_model_reaches_every_kind_through_every_consumer():
    """Lowering, scaling run, formats and plans, intervals, twin and C all meet every kind and plan type."""
    spec = spec_from_mapping(EVERY_KIND, "kinds.toml")
    program = fixed_spec(spec)  # lowering, the double scaling run, formats, plans
    kinds = {node.kind for node in program.nodes}
    assert kinds == set(NodeKind), set(NodeKind) - kinds
    assert {type(plan) for plan in program.plans} == set(PLAN_TYPES)
    for index, node in enumerate(program.nodes):
        assert isinstance(program.plans[index], RULES[node.kind].plan_types + INLINE_PLANS), (index, node.kind)
    intervals = interval_ranges(program)
    assert len(intervals) == len(program.nodes)
    source = generate_fixed_sources(program).source
    for needed in ("kinds_lookup(", "kinds_divide(", "kinds_min(", "kinds_max(", "kinds_atan2(", " < 0 ? "):
        assert needed in source, needed
    twin = FixedTwin(spec, program)
    assert len({twin.step(0.2 * k - 0.5, 1.0) for k in range(8)}) > 1
