"""``sdpgen prove``: Frama-C's EVA proves every example free of run-time errors, and can fail."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import pytest

import sdpgen
from sdpgen.prove import controller_sources, prove_sources, state_values
from tests.conftest import EXAMPLES, require
from tests.helpers.cli import sdpgen as run_sdpgen

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("example", sorted(path.stem for path in EXAMPLES.glob("*.toml")))
def test_prove_proves_every_example(example):
    require("frama-c")
    result = run_sdpgen("prove", str(EXAMPLES / f"{example}.toml"), "--json")
    assert result.returncode == 0, (result.stdout, result.stderr)
    proof = json.loads(result.stdout)
    assert proof["proven"] and proof["completed"] and proof["alarms"] == 0 and proof["alarm_list"] == []
    assert proof["steps"] == 1000 and proof["unknown"] == proof["invalid"] == 0
    names = {entry["name"] for entry in proof["properties"]}
    spec = sdpgen.load_model(EXAMPLES / f"{example}.toml")
    options = spec.codegen
    if spec.codegen.real != "fixed":
        routine, _ = controller_sources(spec)
        # every stored value of the state has its own assertion, and every one is valid
        assert {name for name in names if name.startswith("state_finite_")} == {
            "state_finite_" + re.sub(r"\W+", "_", path).strip("_") for path in state_values(routine)
        }
        assert "u_finite" in names
    assert ("u_within_limits" in names) == (options.u_min is not None or options.u_max is not None)
    assert ("u_rate" in names) == (options.du_max is not None)
    assert all(entry["status"] == "valid" for entry in proof["properties"])


def _broken(example, old, new):
    spec = sdpgen.load_model(EXAMPLES / f"{example}.toml")
    routine, sources = controller_sources(spec)
    assert sources.source.count(old) >= 1, old
    return routine, replace(sources, source=sources.source.replace(old, new)), spec.codegen.real


def test_a_product_without_its_widening_is_an_overflow_alarm(tmp_path):
    require("frama-c")
    # one fixed-point product of two values in 32 bits instead of 64: EVA must see the signed overflow
    spec = sdpgen.load_model(EXAMPLES / "paper_example_q.toml")
    routine, sources = controller_sources(spec)
    source, count = re.subn(r"paper_example_q_mul\(s->y\[0\], (v\d+)\)", r"(paper_example_q_wide)(s->y[0] * \1)", sources.source, count=1)
    assert count == 1
    proof = prove_sources(routine, replace(sources, source=source), spec.codegen.real, workdir=tmp_path)
    assert not proof.proven
    assert any("overflow" in alarm.text for alarm in proof.alarms), proof.alarms


def test_a_missing_finite_check_leaves_a_property_unproven(tmp_path):
    require("frama-c")
    # the step returns u without replacing a non-finite one: u_finite must not be proven
    spec = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    routine, sources = controller_sources(spec)
    source = re.sub(r"    if \(!\(PAPER_EXAMPLE_FINITE\(u\)\)\) \{\n        u = s->u\[0\];", "    if (0) {\n        u = s->u[0];", sources.source)
    assert source != sources.source
    proof = prove_sources(routine, replace(sources, source=source), "double", workdir=tmp_path)
    assert not proof.proven
    statuses = {result.name: result.status for result in proof.properties}
    assert statuses["u_finite"] != "valid"


def test_prove_exits_1_when_not_proven(tmp_path, monkeypatch):
    require("frama-c")
    # the CLI's verdict on a controller EVA cannot prove: a table lookup without its lower clamp
    # indexes its arrays with a negative int
    import sdpgen.cli.prove_command as command

    def broken_prove(spec):
        routine, sources = controller_sources(spec)
        source = sources.source.replace("    if (a <= identified_tables_table1_x[0]) {", "    if (a <= -1000.0) {")
        assert source != sources.source
        return prove_sources(routine, replace(sources, source=source), spec.codegen.real, workdir=tmp_path)

    monkeypatch.setattr(command, "prove", broken_prove)
    result = run_sdpgen("prove", str(EXAMPLES / "identified_tables.toml"))
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert "NOT PROVEN" in result.stdout and "alarm identified_tables.c:" in result.stdout
