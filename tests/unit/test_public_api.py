"""The public API keeps its names and signatures (sdpgen.__all__, sdpgen.linear, sdpgen.testing).

The parameters of 0.1.0 are pinned here; a later version may only add
parameters after them (with defaults), never rename, reorder or drop one.
"""

from __future__ import annotations

import inspect

import pytest

import sdpgen
import sdpgen.linear
import sdpgen.testing

PINNED = {
    "Controller": ["model", "compiled"],
    "Controller.__init__": ["self", "model", "compiled"],
    "Controller.clone": ["self"],
    "Controller.init_at": ["self", "y0", "u0", "signals"],
    "Controller.reset": ["self"],
    "Controller.track": ["self", "y", "r", "u_applied", "signals"],
    "FixedController": ["model", "compiled", "program"],
    "FixedController.__init__": ["self", "model", "compiled", "program"],
    "FixedController.clone": ["self"],
    "FixedController.init_at": ["self", "y0", "u0", "signals"],
    "FixedController.init_at_integer": ["self", "y0", "u0", "signals"],
    "FixedController.step_integer": ["self", "y", "r", "signals"],
    "FixedController.track": ["self", "y", "r", "u_applied", "signals"],
    "FixedController.track_integer": ["self", "y", "r", "u_applied", "signals"],
    "FixedTwin": ["model", "program"],
    "FixedTwin.__init__": ["self", "model", "program"],
    "FixedTwin.frac": ["self", "slot"],
    "FixedTwin.init_at": ["self", "y0", "u0", "signals"],
    "FixedTwin.init_at_integer": ["self", "y0", "u0", "signals"],
    "FixedTwin.reset": ["self"],
    "FixedTwin.step_integer": ["self", "y", "r", "signals"],
    "FixedTwin.track": ["self", "y", "r", "u_applied", "signals"],
    "FixedTwin.track_integer": ["self", "y", "r", "u_applied", "signals"],
    "Model": ["name", "model", "design", "codegen", "simulation", "plant", "format", "source"],
    "Model.__init__": ["self", "name", "model", "design", "codegen", "simulation", "plant", "format", "source"],
    "PastValues": ["values"],
    "PastValues.__init__": ["self", "values"],
    "Plant": [],
    "Plant.apply": ["self", "k", "u"],
    "Plant.from_function": ["function"],
    "Plant.from_model": ["model", "signals"],
    "Plant.measure": ["self", "k"],
    "Plant.reset": ["self"],
    "Trace": ["model", "k", "r", "y", "u", "y_design", "sdp_names", "sdp_values", "signals"],
    "Trace.__init__": ["self", "model", "k", "r", "y", "u", "y_design", "sdp_names", "sdp_values", "signals"],
    "Trace.columns": ["self"],
    "Trace.sdp": ["self", "name"],
    "Trace.to_csv": ["self", "path"],
    "build": ["model", "real", "workdir", "scaling_runs"],
    "closed_loop": ["controller", "plant", "reference", "steps", "signals"],
    "fixed_twin": ["controller"],
    "load_model": ["path"],
    "reference_controller": ["model"],
    "sdpgen.linear.nmss": ["a", "b"],
    "sdpgen.linear.pip": ["a", "b", "poles"],
    "sdpgen.linear.pipcl": ["a", "b", "v"],
    "sdpgen.testing.assert_follows_design": ["trace", "atol"],
}


def _resolve(dotted: str):
    target = sdpgen
    for part in dotted.removeprefix("sdpgen.").split("."):
        target = getattr(target, part)
    return target


@pytest.mark.parametrize("name", sorted(PINNED))
def test_public_signature_is_kept(name):
    parameters = list(inspect.signature(_resolve(name)).parameters.values())
    assert [p.name for p in parameters[: len(PINNED[name])]] == PINNED[name]
    assert all(p.default is not inspect.Parameter.empty or p.kind is p.VAR_KEYWORD or p.kind is p.VAR_POSITIONAL
               for p in parameters[len(PINNED[name]):]), "added parameters need defaults"


def test_every_public_name_is_still_there():
    assert {name.split(".")[0] for name in PINNED if not name.startswith("sdpgen.")} <= set(sdpgen.__all__)
