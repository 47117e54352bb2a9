"""Rendering: typed routines laid out through the Jinja2 templates of ``templates/``.

The templates only lay C out; everything they print arrives pre-decided in
the routine (:mod:`sdpgen.codegen.routine`). ``base.h.j2``, ``base.c.j2`` and
``base_cdef.h.j2`` are the one skeleton of both builds, ``macros.j2`` writes
the five public prototypes; ``floating.*.j2`` (floating point) and
``fixed.*.j2`` (fixed point) extend the skeleton and fill its blocks;
``pil_driver.c.j2`` is the processor-in-the-loop driver of :mod:`sdpgen.target`,
``eva_driver.c.j2`` the Frama-C EVA driver of :mod:`sdpgen.prove`. Output
depends only on the routine: no timestamps, no hash-order iteration.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2

__all__ = ["GeneratedSources", "environment", "render"]

@dataclass(frozen=True)
class GeneratedSources:
    """The generated files, in memory."""

    name: str
    header_name: str
    header: str
    source_name: str
    source: str
    cdef: str  # declarations for cffi's cdef (no preprocessor lines)


def environment() -> jinja2.Environment:
    """The Jinja2 environment of the templates.

    Returns
    -------
    jinja2.Environment
        Strict about undefined names, no autoescaping, ``trim_blocks``,
        ``lstrip_blocks`` and ``keep_trailing_newline`` (the C's whitespace
        is the templates' own).
    """
    loader = jinja2.FunctionLoader(_load_template)
    return jinja2.Environment(
        loader=loader,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )


def _load_template(name: str) -> str:
    try:
        # Installed: templates/ ships inside the wheel as sdpgen.templates.
        folder = resources.files("sdpgen.templates")
    except ModuleNotFoundError:
        # Running from a source checkout: templates/ sits beside the package.
        folder = Path(__file__).resolve().parents[2] / "templates"
    return folder.joinpath(name).read_text(encoding="utf-8")


def render(routine: object, templates: tuple[str, str, str], name: str) -> GeneratedSources:
    """Lay ``routine`` out through its header, source and cffi-declaration templates.

    Parameters
    ----------
    routine : Routine
        A floating-point or fixed-point routine; the templates see it as ``routine``.
    templates : tuple of str
        Names of the header, source and cffi-declaration templates.
    name : str
        The C prefix, which names the files.

    Returns
    -------
    GeneratedSources
    """
    env = environment()
    context = {"routine": routine}
    header, source, cdef = (env.get_template(template).render(context) for template in templates)
    return GeneratedSources(
        name=name,
        header_name=f"{name}.h",
        header=header,
        source_name=f"{name}.c",
        source=source,
        cdef=cdef,
    )
