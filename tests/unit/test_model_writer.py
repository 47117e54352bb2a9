"""Hardening item 14: the model-file writer round-trips, writing file tables inline."""

from __future__ import annotations

import pytest

from sdpgen import load_model
from sdpgen.spec import model_file_text

from tests.conftest import EXAMPLES


def trees(spec):
    sections = [spec.model] + ([spec.plant] if spec.plant is not None else [])
    return [(part.a, part.b) for part in sections]


def round_trip(spec, folder):
    folder.mkdir(exist_ok=True)
    path = folder / "written.toml"
    path.write_text(model_file_text(spec))
    return load_model(path)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_every_example_round_trips_from_another_folder(tmp_path, path):
    spec = load_model(path)
    again = round_trip(spec, tmp_path / "elsewhere")
    assert trees(again) == trees(spec)
    assert again.design == spec.design and again.codegen == spec.codegen and again.simulation == spec.simulation
    assert again.sample_time == spec.sample_time and again.units == spec.units


def test_plant_with_a_file_table_is_written_inline(tmp_path):
    rows = "\n".join(f"{i / 7!r},{(i * 0.1) ** 2 - 1e-17 * i!r}" for i in range(300))
    (tmp_path / "plant.csv").write_text("x,v\n" + rows + "\n")
    model = tmp_path / "model.toml"
    model.write_text(
        'name = "t"\n[model]\nn = 1\ndelay = 1\na = ["-0.5 + 0.1*tanh(y[k-1])"]\nb = 1.0\n[design]\npoles = [0.1, 0.2]\n'
        '[plant]\nn = 1\ndelay = 1\na = ["-0.5 + 0.1*table(y[k-1] - 3*y[k-2]**2, file=\\"plant.csv\\") - (1 - y[k-1])"]\nb = "1.0 + -u[k-2]*1e-17"\n'
    )
    spec = load_model(model)
    text = model_file_text(spec)
    assert "file=" not in text and "plant.csv" not in text
    again = round_trip(spec, tmp_path / "elsewhere")
    assert trees(again) == trees(spec)
