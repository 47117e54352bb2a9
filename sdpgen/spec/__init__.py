"""The model file: its schema, its one validation pass, its table files, its writer.

``schema`` holds the frozen dataclasses, ``load`` reads a file and runs the
validation phases (``sections`` for keys and types, ``names`` for C
identifiers, ``tables`` for CSV table files), ``write`` turns a spec back
into TOML text.
"""

from .load import load_spec, spec_from_mapping
from .operating_point import at_rest, equilibrium_input
from .schema import (
    FIXED_WORDS,
    FORMAT_VERSIONS,
    FUTURE_OUTPUTS,
    MAX_MONTECARLO_RUNS,
    MAX_STEPS,
    REAL_TYPES,
    ROUNDING_MODES,
    CodegenSection,
    DesignSection,
    FixedSection,
    ModelSection,
    OperatingPointSection,
    SimulationSection,
    Spec,
    with_real,
)
from .write import model_file_text

__all__ = [
    "REAL_TYPES", "FIXED_WORDS", "ROUNDING_MODES", "FUTURE_OUTPUTS", "FORMAT_VERSIONS", "MAX_STEPS", "MAX_MONTECARLO_RUNS",
    "ModelSection", "DesignSection", "CodegenSection", "FixedSection", "SimulationSection", "Spec",
    "OperatingPointSection", "load_spec", "spec_from_mapping", "with_real", "model_file_text",
    "at_rest", "equilibrium_input",
]
