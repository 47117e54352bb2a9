"""The fixed-point C built and run: conversions, strict compiles, C against the bit-exact twin at extreme integers."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

import sdpgen
from sdpgen import FixedController, FixedTwin, load_model
from sdpgen.fixedpoint import SATURATED, to_integer, to_real
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES, STRICT_FLAGS
from tests.helpers.models import _spec
from tests.helpers.models import fuzz_c_against_twin


def test_conversions_match_the_generated_c(workdir):
    controller = sdpgen.build(load_model(EXAMPLES / "paper_example_q.toml"), workdir=workdir)
    lib = controller.compiled.lib
    frac = controller.program.slot_frac("y")
    edge = math.ldexp(0.49999999999999994, -frac)
    values = [0.0, -0.0, 1.0, -1.0, 0.3, -0.3, edge, -edge, math.ldexp(2.5, -frac), math.ldexp(-2.5, -frac), 1e300, -1e300, math.nan, math.inf, -math.inf]
    values += list(np.random.default_rng(3).normal(0.0, 2.0, 500))
    for value in values:
        assert lib.paper_example_q_y_from_real(value) == to_integer(value, frac, 32), value
    for integer in (0, 1, -1, 2**31 - 1, -(2**31 - 1), 123456789):
        assert lib.paper_example_q_y_to_real(integer) == to_real(integer, frac)


def test_init_at_and_track_are_bit_exact(workdir):
    spec = load_model(EXAMPLES / "paper_example_q.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = FixedTwin(spec, controller.program)
    for machine in (controller, twin):
        machine.init_at(1.0, -0.7013149925)
    assert controller.status == twin.status
    for k in range(30):
        y = 1.0 + 0.01 * math.sin(k)
        if k % 3 == 0:
            controller.track(y, 1.0, -0.7)
            twin.track(y, 1.0, -0.7)
        else:
            assert controller.step(y, 1.2) == twin.step(y, 1.2)
        assert controller.status == twin.status


def test_generated_c_compiles_strictly_for_both_words(tmp_path):
    for word in (16, 32):
        sources = generate(spec_from_mapping(_spec({"word": word}, b="1.0 + 0.2*tanh(y[k-1])"), "m.toml"))
        (tmp_path / sources.header_name).write_text(sources.header)
        (tmp_path / sources.source_name).write_text(sources.source)
        result = subprocess.run(
            ["cc", *STRICT_FLAGS, "-Wconversion", "-Wshadow", "-O2", "-c", sources.source_name, "-o", f"w{word}.o"],
            cwd=tmp_path, capture_output=True, text=True,
        )
        assert result.returncode == 0, result.stderr


def test_build_returns_a_fixed_controller(workdir):
    controller = sdpgen.build(load_model(EXAMPLES / "paper_example.toml"), real="fixed", workdir=workdir)
    assert isinstance(controller, FixedController) and controller.real == "fixed"
    assert "Q, 32-bit" in repr(controller)


def test_fixed_twin_of_a_controller(workdir):
    spec = load_model(EXAMPLES / "paper_example_q.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = sdpgen.fixed_twin(controller)
    assert [twin.step(0.1 * k, 1.0) for k in range(20)] == [controller.step(0.1 * k, 1.0) for k in range(20)]
    with pytest.raises(TypeError, match=r"fixed_twin\(\) needs a FixedController"):
        sdpgen.fixed_twin(sdpgen.build(load_model(EXAMPLES / "paper_example.toml"), workdir=workdir))


@pytest.mark.slow
@pytest.mark.parametrize("word", [32, 16])
@pytest.mark.parametrize("b", ["1.0 + 0.2*tanh(y[k-1])", "1.0 + 0.5/(1 + y[k-1]**2)", "0.3 + 0.9*sin(u[k-2])"])
def test_extreme_integers_c_equals_twin(word, b, workdir):
    """Differential fuzz: saturating paths (inputs at the limits, b through zero) agree bit for bit."""
    spec = spec_from_mapping(_spec({"word": word}, {"b_min": 0.05, "u_min": -3.0, "u_max": 3.0, "du_max": 0.5}, b=b), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = sdpgen.fixed_twin(controller)
    limit = (1 << (word - 1)) - 1
    seen = fuzz_c_against_twin(controller, twin, word, word, [-(limit + 1), limit, 0, 1, -1], 12)
    assert seen & SATURATED  # the saturating paths were exercised
    assert bool(seen & 4) == ("sin" in b)  # held gains where b can pass through zero
