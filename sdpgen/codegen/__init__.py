"""The codegen stage: designs and integer programs become C99 source text.

``printer`` prints one SymPy expression as C; ``floating`` builds the typed
routine of a floating-point design and ``fixed`` (with ``fixed_printer``)
that of a fixed-point program; ``render`` lays a routine out through the
templates in ``templates/``.
"""

from .fixed import FixedFormat, FixedRoutine, fixed_routine, generate_fixed_sources
from .floating import (
    Field,
    FlagMacro,
    Routine,
    Statement,
    commit_histories,
    controller_fields,
    controller_routine,
    design_summary,
    fill_histories,
    flag_macros,
    gains_locals,
    generate_sources,
    render_routine,
)
from .printer import CPrinter
from .render import GeneratedSources, environment, render

__all__ = [
    "CPrinter", "Field", "Statement", "FlagMacro", "Routine", "GeneratedSources",
    "commit_histories", "controller_fields", "design_summary", "controller_routine", "fill_histories", "flag_macros",
    "gains_locals", "generate_sources", "render_routine", "environment", "render",
    "FixedFormat", "FixedRoutine", "fixed_routine", "generate_fixed_sources",
]
