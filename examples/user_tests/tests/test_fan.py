"""Closed-loop tests of the generated fan controller, as a user writes them."""

import numpy as np
import pytest

import sdpgen
from fan_plant import fan, worn_fan


def test_fan_controller_follows_the_design(sdpgen_build):
    ctl = sdpgen_build("../models/fan.toml")
    trace = sdpgen.closed_loop(ctl, sdpgen.Plant.from_function(fan), reference=[(0, 0.0), (10, 1.0)], steps=300)
    sdpgen.testing.assert_follows_design(trace, atol=1e-9)


def test_fan_controller_in_float(sdpgen_build):
    ctl = sdpgen_build("../models/fan.toml", real="float")
    trace = sdpgen.closed_loop(ctl, sdpgen.Plant.from_function(fan))
    sdpgen.testing.assert_follows_design(trace, atol=1e-4)


def test_worn_fan_still_reaches_the_set_point(sdpgen_build):
    # With mismatch Theorem 2 no longer holds, but integral action removes the offset.
    ctl = sdpgen_build("../models/fan.toml")
    trace = sdpgen.closed_loop(ctl, sdpgen.Plant.from_function(worn_fan), reference=[(0, 0.0), (10, 1.0)], steps=300)
    with pytest.raises(AssertionError):
        sdpgen.testing.assert_follows_design(trace, atol=1e-6)
    assert abs(trace.y[-1] - 1.0) < 1e-6


def test_c_controller_matches_its_python_twin_on_recorded_data(sdpgen_build):
    ctl = sdpgen_build("../models/fan.toml")
    trace = sdpgen.closed_loop(ctl, sdpgen.Plant.from_function(worn_fan))
    twin = sdpgen.reference_controller(ctl.model)
    assert np.allclose(twin.replay(trace.y, trace.r, trace.u), trace.u, rtol=0, atol=1e-10)
