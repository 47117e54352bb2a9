"""sign()'s printed C on its own: sign(0) = 0, sign(-0) = -0, NaN in, NaN out, in double and float."""

from __future__ import annotations

import pytest
import sympy as sp

from sdpgen.codegen import CPrinter

from tests.conftest import STRICT_FLAGS, require
from tests.helpers.c_harness import run


@pytest.mark.parametrize("real", ["double", "float"])
def test_printed_sign_in_c(real, tmp_path):
    x = sp.Symbol("x", real=True)
    expression = CPrinter(real, {x: "x"}).doprint(sp.sign(x))
    program = f"""#include <math.h>
#include <stdio.h>
static {real} f({real} x) {{ return {expression}; }}
int main(void) {{
    const {real} nan_value = ({real})NAN;
    printf("%g %g %g %g %g %d %d\\n", (double)f(({real})2.5), (double)f(-({real})1e-30), (double)f(({real})0),
           (double)f(-({real})0), (double)f(({real})INFINITY), isnan(f(nan_value)) != 0, signbit(f(-({real})0)) != 0);
    return 0;
}}
"""
    (tmp_path / "sign.c").write_text(program)
    run([require("gcc"), *STRICT_FLAGS, "-Wconversion", "-Wdouble-promotion", "-O2", "sign.c", "-o", "sign", "-lm"], tmp_path)
    assert run([str(tmp_path / "sign")], tmp_path).stdout.split() == ["1", "-1", "0", "-0", "1", "1", "1"]
