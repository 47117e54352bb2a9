"""Identified models built and stepped: C against the twin on faulty signals and after init_at."""

from __future__ import annotations

import math

import pytest

import sdpgen
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES
from tests.helpers.models import INPUT_FAULT, short_lag_mapping


def test_non_finite_signal_takes_its_last_valid_value():
    model = sdpgen.load_model(EXAMPLES / "scheduled_fan.toml")
    for ctl in (sdpgen.build(model), sdpgen.reference_controller(model)):
        ctl.reset()
        ctl.step(0.1, 1.0, 1.5)
        ctl.step(0.2, 1.0, 1.5)
        u_valid = ctl.step(0.3, 1.0, 1.5)
        ctl.reset()
        ctl.step(0.1, 1.0, 1.5)
        ctl.step(0.2, 1.0, 1.5)
        assert ctl.step(0.3, 1.0, math.nan) == pytest.approx(u_valid, rel=1e-12)
        assert ctl.status == INPUT_FAULT


def test_design_mode_init_at_matches_the_twin_from_any_prior_state():
    # The design response reads the last command while settling: it must be y0, not stale state.
    mapping = short_lag_mapping("design")
    model = spec_from_mapping(mapping)
    controller = sdpgen.build(model)
    twin = sdpgen.reference_controller(model)
    for _ in range(5):
        controller.step(0.3, 7.0)  # leave a stale last command in the state
    controller.init_at(0.5, 0.2)
    twin.init_at(0.5, 0.2)
    for k in range(20):
        y = 0.5 + 0.01 * k
        assert controller.step(y, 0.5) == pytest.approx(twin.step(y, 0.5), rel=1e-12, abs=1e-14)
