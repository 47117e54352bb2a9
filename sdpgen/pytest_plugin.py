"""pytest plugin (entry point ``pytest11``): the ``sdpgen_build`` fixture.

Installed with sdpgen; any test can ask for it::

    def test_fan_controller(sdpgen_build):
        ctl = sdpgen_build("fan.toml")  # beside this test file
        trace = sdpgen.closed_loop(ctl, my_plant, reference=[(0, 0.0), (10, 1.0)], steps=300)
        sdpgen.testing.assert_follows_design(trace, atol=1e-6)
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
from typing import Callable

import pytest

from .compile import Controller
from .errors import SpecError
from .pipeline import build
from .spec import Spec, load_spec


def _caller_folder() -> Path:
    """The folder of the file whose code called the fixture's function (two frames up)."""
    frame = inspect.currentframe()
    try:
        caller = frame.f_back.f_back if frame is not None and frame.f_back is not None else None
        return Path(caller.f_code.co_filename).resolve().parent if caller is not None else Path.cwd()
    finally:
        del frame


@pytest.fixture(scope="session")
def sdpgen_build(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Controller]:
    """Build a controller from a model file (or a loaded model) in a per-session directory.

    ``sdpgen_build(model, real=None)``: a relative path is taken relative to
    the folder of the file that names it (the test file, or the conftest or
    helper module whose code calls ``sdpgen_build``), whichever directory
    pytest was started from. Builds are cached for the session, so asking
    for the same model twice compiles once.
    """
    directory = tmp_path_factory.mktemp("sdpgen")
    root = Path(request.config.rootpath)

    def make(model: str | Path | Spec, *, real: str | None = None) -> Controller:
        if not isinstance(model, Spec):
            path = Path(model)
            if not path.is_absolute():
                folder = _caller_folder()
                if not (folder / path).exists() and (root / path).exists():
                    # sdpgen 0.1.0 took relative paths from pytest's root directory: say how to write it now.
                    raise SpecError(
                        f"{folder / path}: model file not found (expected a path relative to the folder of the test file "
                        f"that names it, got {str(model)!r}; the file is in pytest's root directory: "
                        f"write {os.path.relpath((root / path).resolve(), folder)!r})"
                    )
                path = folder / path
            model = load_spec(path)
        return build(model, real=real, workdir=directory)

    return make

