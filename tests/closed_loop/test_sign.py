"""sign() (Coulomb friction) in closed loop in every build: Theorem 2 in double and float, bit-exact in fixed point."""

from __future__ import annotations

import numpy as np
import pytest

import sdpgen
from sdpgen.spec import spec_from_mapping, with_real
from sdpgen.verify import verify

from tests.helpers.models import COULOMB


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_coulomb_friction_model_passes_in_every_build(real, workdir):
    spec = with_real(spec_from_mapping(COULOMB, "coulomb.toml"), real)
    verification, trace = verify(spec, workdir)
    assert verification.passed, verification
    assert np.any(trace.y[1:] > 0.6) and np.any(trace.y[1:] < 0.0)  # both signs switch during the run
    if real == "fixed":
        assert verification.max_u_error == 0.0  # C and twin agree bit for bit


def test_sign_at_zero_is_zero_in_the_c_as_in_the_reference(workdir):
    # y = 0 and y = 0.5 make the arguments of sign() exactly 0: the C must take sign(0) = 0 as the reference does
    spec = spec_from_mapping(COULOMB, "coulomb.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    reference = sdpgen.reference_controller(spec)
    for y in (0.0, 0.0, 0.5, 0.5, -0.25, 0.0, 1.5, 0.5, -0.0):
        assert controller.step(y, 1.0) == pytest.approx(reference.step(y, 1.0), rel=1e-12, abs=1e-12)
    # the gains really depend on sign(): a run at y = 0.5 differs from one at y = 0.5 +- 1e-9
    outputs = []
    for y in (0.5 - 1e-9, 0.5, 0.5 + 1e-9):
        controller.reset()
        outputs.append([controller.step(y, 1.0) for _ in range(3)][-1])
    assert outputs[0] != pytest.approx(outputs[1], abs=1e-3) and outputs[1] != pytest.approx(outputs[2], abs=1e-3)
