"""The generated C written to a folder and the tools run on it (compile and toolchain tiers)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import sdpgen
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping, with_real

from tests.conftest import EXAMPLES
from tests.helpers.models import ATAN2, B_CROSSING, COULOMB, SEVERAL_FUNCTIONS


def models():
    yield sdpgen.load_model(EXAMPLES / "paper_example.toml")
    yield sdpgen.load_model(EXAMPLES / "paper_deadbeat.toml")
    yield spec_from_mapping(B_CROSSING)
    yield spec_from_mapping(SEVERAL_FUNCTIONS)
    yield spec_from_mapping(COULOMB)  # sign(): comparisons in every build
    yield spec_from_mapping(ATAN2)  # atan2: NAME_atan2 in fixed point
    # lookup tables, predicted outputs and a measured signal
    for name in ("identified_tables", "short_lag_prediction", "scheduled_fan"):
        yield sdpgen.load_model(EXAMPLES / f"{name}.toml")


def write(model, folder: Path, real: str) -> Path:
    sources = generate(with_real(model, real))
    (folder / sources.header_name).write_text(sources.header)
    (folder / sources.source_name).write_text(sources.source)
    return folder / sources.source_name


def run(command, cwd, **kwargs):
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{' '.join(map(str, command))}\n{result.stdout}\n{result.stderr}"
    return result
