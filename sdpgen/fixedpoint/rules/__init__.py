"""One rules object per node kind: its lowering, double value, format, plan, interval and twin, in one place.

Every fixed-point consumer dispatches on :class:`~sdpgen.fixedpoint.ir.NodeKind`
through :data:`RULES` (the lowering, the scaling run, the planner, the
interval cross-check, the twin); each kind's object (a
:class:`~.base.KindRules`) holds its rule for each of them, beside the plan
type it makes. The C of a plan type is printed by
:mod:`sdpgen.codegen.fixed_printer` (codegen sits above this stage, so the C
rules live there, keyed by the same plan types);
``tests/unit/test_fixed_rules.py`` checks that every kind has every rule and
every plan type its C.

Adding a kind: a member of :class:`~sdpgen.fixedpoint.ir.NodeKind`, a section
here (its plan type and its :class:`~.base.KindRules`, registered in
:data:`RULES`), and its C rule in :mod:`sdpgen.codegen.fixed_printer` (with
a helper in ``templates/fixed.c.j2`` if it needs one).

Modules: :mod:`.base` (the interface, the shared plans, what the rules read),
:mod:`.values` (load, const), :mod:`.operations` (sum, product, quotient,
negate), :mod:`.comparisons` (abs, sign, min, max), :mod:`.lookups`
(one-argument functions by table), :mod:`.atan2` (atan2).
"""

from __future__ import annotations

from ..ir import NodeKind
from .atan2 import Atan2Plan, Atan2Rules
from .base import ConstPlan, FormatContext, FusedPlan, Interval, KindRules, LoadPlan, Plan, PlanContext
from .comparisons import AbsPlan, AbsRules, Aligned, MinMaxPlan, MinMaxRules, SignPlan, SignRules
from .lookups import FunctionRules, LookupPlan
from .operations import (
    NegatePlan,
    NegateRules,
    ProductPlan,
    ProductRules,
    QuotientPlan,
    QuotientRules,
    SumPlan,
    SumRules,
    SumTerm,
)
from .values import ConstRules, LoadRules

__all__ = [
    "RULES", "KindRules", "FormatContext", "PlanContext", "Interval", "Plan", "PLAN_TYPES",
    "LoadPlan", "ConstPlan", "FusedPlan", "SumTerm", "SumPlan", "ProductPlan", "QuotientPlan", "NegatePlan",
    "AbsPlan", "SignPlan", "Aligned", "MinMaxPlan", "LookupPlan", "Atan2Plan",
]

#: Every node kind's rules (min and max share one object).
RULES: dict[NodeKind, KindRules] = {
    kind: rules
    for rules in (
        LoadRules(), ConstRules(), SumRules(), ProductRules(), QuotientRules(), NegateRules(),
        AbsRules(), SignRules(), MinMaxRules(), FunctionRules(), Atan2Rules(),
    )
    for kind in rules.kinds
}

#: Every plan type a rule makes (FusedPlan: the planner's, for a term accumulated inside its sum).
PLAN_TYPES: tuple[type[Plan], ...] = (FusedPlan,) + tuple(dict.fromkeys(t for rules in RULES.values() for t in rules.plan_types))
