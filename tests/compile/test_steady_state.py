"""Hardening item 13: the incremental law is exact at steady state, at any operating point.

After ``init_at(y0, u0)`` a step at ``y = r = y0`` must return u0 (bumpless),
also far from the origin, where the old expanded law lost every digit to
cancellation (the paper example returned 0 instead of -3 at y0 = 1e5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import sdpgen
from sdpgen.analysis import equilibrium_input
from sdpgen.errors import DesignError

from tests.conftest import EXAMPLES

EXAMPLE_FILES = sorted(EXAMPLES.glob("*.toml"))
OPERATING_POINTS = (0.0, 1.0, -1.0, 1e2, -1e2, 1e4, -1e4, 1e5, -1e5, 1e6, -1e6)
# The bound of a float build (docs/c-api.md): u0 is first rounded to float, then held exactly.
FLOAT_BOUND = 1e-6


def _inputs(spec, y0):
    """u0 at y0: the equilibrium input where it exists, and an arbitrary one (the law holds any u0)."""
    inputs = [-3.0, 0.25]
    try:
        u0 = equilibrium_input(spec, y0)
    except DesignError:
        u0 = math.nan
    inputs = ([u0] if math.isfinite(u0) else []) + inputs
    # outside the input limits the clamp binds: no steady state there to hold
    low, high = spec.codegen.u_min, spec.codegen.u_max
    return [u for u in inputs if (low is None or u >= low) and (high is None or u <= high)]


def _check(controller, tolerance, rounded):
    spec = controller.spec
    signals = (0.0,) * len(spec.model.signals)
    checked = 0
    failures = []
    for y0 in OPERATING_POINTS:
        for u0 in _inputs(spec, y0):
            controller.init_at(y0, u0, *signals)
            if controller.status != 0:  # the SDPs or gains are not finite there
                continue
            u = controller.step(y0, y0, *signals)
            expected = rounded(u0)
            if not (abs(u - expected) <= tolerance * max(1.0, abs(expected)) and controller.status == 0):
                failures.append(f"y0={y0:g} u0={u0!r}: u={u!r} status={controller.status}")
            checked += 1
    assert checked, f"{spec.name}: no operating point was checked"
    assert not failures, f"{spec.name}: not bumpless at steady state: " + "; ".join(failures[:6])


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda path: path.stem)
def test_double_build_holds_u0_at_steady_state(path, tmp_path_factory):
    controller = sdpgen.build(sdpgen.load_model(path), real="double", workdir=tmp_path_factory.mktemp("steady"))
    _check(controller, 1e-9, float)


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda path: path.stem)
def test_float_build_holds_u0_at_steady_state(path, tmp_path_factory):
    controller = sdpgen.build(sdpgen.load_model(path), real="float", workdir=tmp_path_factory.mktemp("steady"))
    _check(controller, FLOAT_BOUND, lambda value: float(np.float32(value)))


def test_paper_example_at_1e5_is_bumpless(controller):
    """The issue's case, verbatim."""
    controller.init_at(1e5, -3.0)
    assert controller.step(1e5, 1e5) == -3.0
    assert controller.status == 0


def test_fixed_point_is_exact_at_rest_to_the_quantum_of_u():
    # the fixed-point build keeps the law as the paper writes it: at rest equal integer
    # products cancel exactly, so u_k is u0 as stored, within one quantum of u's format

    spec = sdpgen.load_model(EXAMPLES / "paper_example_q.toml")
    controller = sdpgen.build(spec)
    quantum = 2.0 ** -controller.program.slot_frac("u")
    for y0 in (0.0, 0.5, 1.0, 1.5, -0.5):
        u0 = equilibrium_input(spec, y0)
        controller.init_at(y0, u0)
        for _ in range(3):
            assert abs(controller.step(y0, y0) - u0) <= quantum and controller.status == 0, y0
