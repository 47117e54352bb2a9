"""The model-file writer: a :class:`~sdpgen.spec.schema.Spec` back to TOML text.

The text reads back (:func:`sdpgen.spec.load.spec_from_mapping`) to an equal
spec; :mod:`sdpgen.writer` puts it on disk.
"""

from __future__ import annotations

import json
from typing import Sequence

from ..expr import Expr, Number, format_expression, tables_in
from .schema import CodegenSection, ModelSection, Spec

__all__ = ["model_file_text"]


def _toml_string(text: str) -> str:
    return json.dumps(text)  # a JSON string is a valid TOML basic string


def _pole_text(pole: complex) -> str:
    return repr(pole.real) if pole.imag == 0 else _toml_string(f"{pole.real!r}{pole.imag:+}j")


def _entry(tree: Expr, text: str) -> str:
    """One a_m or b: a plain number as a TOML number, an expression with a table
    written inline (a table file's path would be relative to the old folder), else the text as written."""
    if isinstance(tree, Number):
        return repr(int(tree.value)) if tree.integer else repr(tree.value)
    if tables_in(tree):
        return _toml_string(format_expression(tree, inline_tables=True))
    return _toml_string(text)


def model_file_text(spec: Spec, *, header: Sequence[str] | None = None, defaults: bool = True) -> str:
    """The model file of ``spec`` as TOML text (what ``sdpgen linearize`` and ``sdpgen identify`` write).

    ``header``: the comment lines at the top, without their ``#`` (None: the line
    ``linearize`` writes). ``defaults``: also write ``b_min`` at its default value
    (a copy of a loaded model keeps every setting in view; a new file, such as
    identify's, leaves it to the reader).
    """

    def section(label: str, part: ModelSection) -> list[str]:
        lines = [f"[{label}]", f"n = {part.n}", f"delay = {part.delay}"]
        lines.append("a = [" + ", ".join(_entry(tree, text) for tree, text in zip(part.a, part.a_text)) + "]")
        lines.append(f"b = {_entry(part.b, part.b_text)}")
        if label == "model" and part.signals:
            lines.append("signals = [" + ", ".join(_toml_string(name) for name in part.signals) + "]")
        lines += [f"{key} = {getattr(part, key)!r}" for key in ("y_min", "y_max") if getattr(part, key) is not None]
        return lines + [""]

    options = spec.codegen
    comments = [f"written by sdpgen linearize from {spec.source}"] if header is None else list(header)
    lines = [f"# {line}" for line in comments] + ["format = 1", f"name = {_toml_string(spec.name)}"]
    if spec.sample_time is not None:
        lines.append(f"sample_time = {spec.sample_time!r}")
    lines.append("")
    lines += section("model", spec.model)
    lines += ["[design]", "poles = [" + ", ".join(_pole_text(pole) for pole in spec.design.poles) + "]"]
    if spec.design.future_outputs != "error":
        lines.append(f"future_outputs = {_toml_string(spec.design.future_outputs)}")
    lines += ["", "[codegen]", f"real = {_toml_string(options.real)}"]
    if defaults or options.b_min != CodegenSection.b_min:
        lines.append(f"b_min = {options.b_min!r}")
    for key in ("u_min", "u_max", "du_max"):
        if getattr(options, key) is not None:
            lines.append(f"{key} = {getattr(options, key)!r}")
    if options.real == "fixed":
        fixed = options.fixed
        lines += ["", "[codegen.fixed]", f"word = {fixed.word}", f"rounding = {_toml_string(fixed.rounding)}"]
        lines += [f"headroom = {fixed.headroom!r}", f"table_size = {fixed.table_size}", f"tolerance = {fixed.tolerance!r}"]
        lines += [f"montecarlo_runs = {fixed.montecarlo_runs}", f"montecarlo_spread = {fixed.montecarlo_spread!r}"]
        lines += [f"montecarlo_noise = {fixed.montecarlo_noise!r}", f"montecarlo_seed = {fixed.montecarlo_seed}"]
        lines += [f"range_{name} = [{low!r}, {high!r}]" for name, (low, high) in fixed.ranges]
    simulation = spec.simulation
    lines += ["", "[simulation]", f"steps = {simulation.steps}"]
    lines.append("reference = [" + ", ".join(f"[{sample}, {value!r}]" for sample, value in simulation.reference) + "]")
    if simulation.signals:
        profiles = ", ".join(f"{name} = [" + ", ".join(f"[{k}, {v!r}]" for k, v in profile) + "]" for name, profile in simulation.signals)
        lines.append(f"signals = {{ {profiles} }}")
    lines.append("")
    point = spec.operating_point
    if point is not None:  # u only as written: a solved u0 is solved again on reading
        lines += ["[operating_point]", f"y = {point.y!r}"] + ([f"u = {point.u!r}"] if point.u_given else [])
        lines += [f"{_toml_string(name)} = {value!r}" for name, value in point.signals] + [""]
    if spec.plant is not None:
        lines += section("plant", spec.plant)
    if spec.units:
        lines += ["[units]"] + [f"{name} = {_toml_string(unit)}" for name, unit in spec.units] + [""]
    return "\n".join(lines)
