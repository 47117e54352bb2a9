"""cppcheck on the generated C of every kind of model."""

from __future__ import annotations

import pytest

from tests.conftest import require
from tests.helpers.c_harness import models, run, write


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_cppcheck_clean(real, tmp_path):
    cppcheck = require("cppcheck")
    for model in models():
        source = write(model, tmp_path, real)
        run([cppcheck, "--enable=warning,style,portability", "--error-exitcode=1", "--quiet", "--std=c99",
             "--suppress=missingIncludeSystem", f"-I{tmp_path}", source.name], tmp_path)
