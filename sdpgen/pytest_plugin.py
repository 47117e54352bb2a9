"""pytest plugin (entry point ``pytest11``): the ``sdpgen_build`` fixture.

Installed with sdpgen; any test can ask for it::

    def test_fan_controller(sdpgen_build):
        ctl = sdpgen_build("models/fan.toml")
        trace = sdpgen.closed_loop(ctl, my_plant, reference=[(0, 0.0), (10, 1.0)], steps=300)
        sdpgen.testing.assert_follows_design(trace, atol=1e-6)
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest

from .compile import Controller
from .pipeline import build
from .spec import Spec, load_spec


@pytest.fixture(scope="session")
def sdpgen_build(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Controller]:
    """Build a controller from a model file (or a loaded model) in a per-session directory.

    ``sdpgen_build(model, real=None)``: a relative path is taken relative to
    pytest's root directory. Builds are cached for the session, so asking
    for the same model twice compiles once.
    """
    directory = tmp_path_factory.mktemp("sdpgen")
    root = Path(request.config.rootpath)

    def make(model: str | Path | Spec, *, real: str | None = None) -> Controller:
        if not isinstance(model, Spec):
            path = Path(model)
            model = load_spec(path if path.is_absolute() else root / path)
        return build(model, real=real, workdir=directory)

    return make
