"""The codegen stage: designs and integer programs become C99 source text.

Three layers, as in SymPy's own codegen:

* printers print one expression as C: ``printer`` (SymPy, floating point)
  and ``fixed_printer`` (one planned node of a fixed-point program);
* routines decide the C program as typed data: ``routine`` holds what both
  builds share (struct members, histories, signals, flags, the summary,
  :class:`Routine`), ``floating`` and ``fixed`` extend it with the
  arithmetic of their build (:class:`FloatingRoutine`, :class:`FixedRoutine`);
* ``render`` lays a routine out through the templates in ``templates/``:
  one skeleton ``base.h.j2``/``base.c.j2``/``base_cdef.h.j2`` (each function
  and, through ``macros.j2``, each public prototype written once) that
  ``floating.*.j2`` and ``fixed.*.j2`` extend.
"""

from .fixed import FixedFormat, FixedRoutine, fixed_routine, generate_fixed_sources
from .floating import (
    FloatingRoutine,
    TableLiterals,
    floating_routine,
    gains_locals,
    generate_floating_sources,
    render_floating_routine,
    symbol_names,
    table_function_names,
)
from .printer import CPrinter
from .render import GeneratedSources, environment, render
from .routine import (
    Field,
    FlagMacro,
    Routine,
    Statement,
    commit_histories,
    controller_fields,
    design_summary,
    fill_histories,
    flag_macros,
)

__all__ = [
    "CPrinter", "Field", "Statement", "FlagMacro", "Routine", "FloatingRoutine", "GeneratedSources",
    "commit_histories", "controller_fields", "design_summary", "floating_routine", "fill_histories", "flag_macros",
    "gains_locals", "symbol_names", "table_function_names", "TableLiterals", "generate_floating_sources", "render_floating_routine",
    "environment", "render",
    "FixedFormat", "FixedRoutine", "fixed_routine", "generate_fixed_sources",
]
