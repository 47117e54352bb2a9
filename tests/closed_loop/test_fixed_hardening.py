"""Fixed-point hardening: min/max/abs in a common format, the saturation report, configured limits honoured."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

import sdpgen
from sdpgen.fixedpoint import SATURATED, headroom_report, to_real, watching_twin
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping
from sdpgen.verify import verify

from tests.conftest import C_SOURCES, EXAMPLES, require
from tests.helpers.c_harness import run, write
from tests.helpers.models import RATE_LIMIT, U_LIMIT, _spec, fuzz_c_against_twin

# ---------------------------------------------------------------- item 7: min/max/abs alignment


def _paper_q_with(model: dict, poles=(0.5, 0.4)) -> dict:
    """examples/paper_example_q.toml (its [codegen] and [simulation]) with another model."""
    import tomllib

    data = tomllib.loads((EXAMPLES / "paper_example_q.toml").read_text())
    data["model"] = model
    data["design"] = {"poles": list(poles)}
    return data


MIN_MODEL = {"n": 1, "delay": 1, "a": ["-0.5 + 0.1*y[k-1]**2"], "b": "2 + 0.1*min(y[k-1], u[k-2])"}


def test_min_compares_its_operands_in_a_common_format(workdir):
    """min(y, u): y (up to 2) is no longer squeezed into min's result format (u's reach, < 1) before comparing."""
    spec = spec_from_mapping(_paper_q_with(MIN_MODEL), "m.toml")
    verification, trace = verify(spec, workdir)
    assert not verification.saturated, verification
    assert verification.max_u_error == 0.0
    assert verification.passed, verification
    controller = sdpgen.build(spec, workdir=workdir)
    _, flags = controller.replay(trace.y, trace.r, trace.u, with_status=True)
    assert not np.any(flags & SATURATED)


MIN_MAX_ABS = {
    "n": 2,
    "delay": 1,
    "a": ["-0.6 + 0.1*max(y[k-1], 3*u[k-2], -0.5)", "0.05*abs(y[k-2]) - 0.1*min(u[k-3], 0.25*y[k-1])"],
    "b": "1.5 + 0.1*min(y[k-1], u[k-2]) - 0.05*max(abs(u[k-2]), 10*y[k-2])",
}


@pytest.mark.parametrize("word, rounding", [(32, "nearest"), (32, "floor"), (16, "nearest"), (16, "floor")])
def test_min_max_abs_extreme_integers_c_equals_twin(word, rounding, workdir):
    """Saturating and sign-sensitive rounding corners of the aligned min/max: C and twin bit for bit."""
    data = _spec({"word": word, "rounding": rounding, "tolerance": 0.05}, **MIN_MAX_ABS)
    data["design"] = {"poles": [0.5, 0.4, 0.3]}
    spec = spec_from_mapping(data, "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = sdpgen.fixed_twin(controller)
    limit = (1 << (word - 1)) - 1
    seen = fuzz_c_against_twin(controller, twin, word, 7 + word, [-(limit + 1), limit, 0, 1, -1, 2, -2], 14)
    assert seen & SATURATED


def test_min_max_abs_model_verifies_in_closed_loop(workdir):
    data = _spec({"tolerance": 2e-3}, **MIN_MAX_ABS)
    data["design"] = {"poles": [0.5, 0.4, 0.3]}
    verification, _ = verify(spec_from_mapping(data, "m.toml"), workdir)
    assert verification.max_u_error == 0.0 and not verification.saturated, verification
    assert verification.passed, verification


@pytest.mark.slow
@pytest.mark.parametrize("word", [32, 16])
def test_min_max_abs_sanitizers_fuzz(word, tmp_path):
    """UBSan/ASan over the aligned min/max helpers (the harness of tests/compile/test_c_harness.py)."""
    from tests.compile.test_c_harness import SANITIZE

    data = _spec({"word": word}, **MIN_MAX_ABS)
    data["design"] = {"poles": [0.5, 0.4, 0.3]}
    model = spec_from_mapping(data, "m.toml")
    source = write(model, tmp_path, "fixed")
    binary = tmp_path / "fixed_fuzz"
    run([require("gcc"), "-std=c99", *SANITIZE, f"-DMODEL={model.name}", f'-DMODEL_HEADER="{model.name}.h"', f"-DWORD={word}",
         f"-I{tmp_path}", str(C_SOURCES / "fixed_fuzz.c"), source.name, "-o", binary.name], tmp_path)
    result = run([str(binary), "100000", "2024"], tmp_path)
    assert "fuzzed 100000 steps" in result.stdout
    assert "runtime error" not in result.stderr and "Sanitizer" not in result.stderr


# ---------------------------------------------------------------- item 7: which value saturated


def test_saturation_report_names_the_first_value_and_its_sample(workdir):
    spec = spec_from_mapping(_spec({"range_u": [-0.25, 0.25], "range_y": [-0.5, 0.5]}), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    twin = watching_twin(spec, controller.program)
    _, flags = twin.replay(trace.y, trace.r, trace.u, with_status=True)
    report = headroom_report(twin)
    first = int(np.flatnonzero(flags & SATURATED)[0])
    assert report.saturated_sample == first
    assert isinstance(report.saturated_value, str) and report.saturated_value
    assert report.saturated_value in {"y", "r", "applied u", "u"} or report.saturated_value.startswith(("SDP ", "gain ", "intermediate ", "divisor", "design"))


def test_saturation_report_names_an_sdp_and_an_input(workdir):
    # b's own range is given too small: b (1 + 0.2 y, up to 1.2) is what saturates first
    spec = spec_from_mapping(_spec({}), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = watching_twin(spec, controller.program)
    limit = controller.program.limit
    for _ in range(3):
        twin.step_integer(0, 0)
    assert headroom_report(twin).saturated_value == "" and headroom_report(twin).saturated_sample is None
    twin.step_integer(limit + 5, 0)  # past the word: the input y saturates at sample 3
    report = headroom_report(twin)
    assert (report.saturated_value, report.saturated_sample) == ("y", 3)
    # a fresh twin, y inside its word but far beyond what b's format holds
    twin = watching_twin(spec, controller.program)
    twin.step_integer(limit, 0)
    report = headroom_report(twin)
    assert report.saturated_sample == 0
    assert report.saturated_value.startswith(("SDP b at chi[k+1]", "intermediate v")), report.saturated_value


def test_a_run_without_saturation_reports_none(workdir):
    spec = spec_from_mapping(_spec({}), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    twin = watching_twin(spec, controller.program)
    twin.replay(trace.y, trace.r, trace.u)
    report = headroom_report(twin)
    assert report.saturated_value == "" and report.saturated_sample is None


# ---------------------------------------------------------------- item 8: configured limits


def _limited(codegen: dict, fixed: dict | None = None, reference=None):
    """A stable plant, u = 0.5 y / b at rest; the default run (r up to 1) keeps |u| well under 4."""
    data = _spec(fixed or {}, codegen, a=["-0.5"], b="1.0 + 0.1*tanh(y[k-1])")
    if reference is not None:
        data["simulation"] = {"steps": 220, "reference": reference}
    return spec_from_mapping(data, "m.toml")


def _driven(spec, workdir):
    """The C in closed loop on the model's run, replayed through C and twin: (program, u, flags)."""
    controller = sdpgen.build(spec, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    u_c, flags_c = controller.replay(trace.y, trace.r, trace.u, with_status=True)
    u_twin, flags_twin = sdpgen.fixed_twin(controller).replay(trace.y, trace.r, trace.u, with_status=True)
    assert np.array_equal(u_c, u_twin) and np.array_equal(flags_c, flags_twin)  # bit for bit, flags included
    assert np.array_equal(u_c, trace.u)
    return controller.program, trace.u, flags_c


# a run whose law asks for |u| up to about 16, but u's format is given as +-4
STEPS = [[0, 0.0], [10, 30.0], [80, -30.0], [150, 2.0]]


def test_magnitude_limits_beyond_u_format_are_kept(workdir):
    spec = _limited({"u_min": -10.0, "u_max": 10.0}, {"range_u": [-3.0, 3.0]}, STEPS)
    program, u, flags = _driven(spec, workdir)
    u_frac = program.slot_frac("u")
    assert to_real(program.u_max, u_frac) == 10.0 and to_real(program.u_min, u_frac) == -10.0
    assert np.all(u <= 10.0) and np.all(u >= -10.0)
    assert u.min() == -10.0 and u.max() == 10.0  # the clamp binds, at the configured limits
    assert np.any(flags & U_LIMIT) and not np.any(flags & SATURATED)


def test_limits_beyond_the_observed_range_widen_u_format(workdir):
    spec = _limited({"u_min": -10.0, "u_max": 10.0})
    program = sdpgen.build(spec, workdir=workdir).program
    assert max(abs(value) for value in program.observed[program.lowered.u]) < 4.0  # the run never came near
    u_frac = program.slot_frac("u")
    assert to_real(program.u_max, u_frac) == 10.0 and to_real(program.u_min, u_frac) == -10.0


def test_header_limits_equal_the_clamp_constants():
    sources = generate(_limited({"u_min": -10.0, "u_max": 7.3, "du_max": 25.0}))
    header, source = sources.header, sources.source
    stated = dict(re.findall(r"(u_min|u_max|du_max) = ([-0-9.e+]+)", header.split("Input limits:")[1].split("\n")[0]))
    u_frac = int(re.search(r"#define FX_U_FRAC_BITS (-?\d+)", header).group(1))
    upper = int(re.search(r"if \(u > INT32_C\((-?\d+)\)\)", source).group(1))
    lower = int(re.search(r"if \(u < INT32_C\((-?\d+)\)\)", source).group(1))
    rate = int(re.search(r"s->u\[0\] \+ INT64_C\((-?\d+)\)", source).group(1))
    lsb = 2.0**-u_frac
    assert to_real(lower, u_frac) == float(stated["u_min"])
    assert float(stated["u_max"]) - lsb < to_real(upper, u_frac) <= float(stated["u_max"])  # rounded inward
    assert float(stated["du_max"]) - lsb < to_real(rate, u_frac) <= float(stated["du_max"])


def test_rate_limit_beyond_u_formats_reach_never_binds_early(workdir):
    """du_max wider than u's whole format: a change past the format's own limit is not rate-limited."""
    swing = [[0, 0.0], [10, 13.0], [60, -13.0], [110, 13.0], [160, 0.0]]
    spec = _limited({"du_max": 25.0}, {"range_u": [-6.0, 6.0]}, swing)
    program, u, flags = _driven(spec, workdir)
    reach = program.limit * 2.0 ** -program.slot_frac("u")
    assert 2 * reach < 25.0
    change = np.abs(np.diff(u))
    assert change.max() > reach  # the case the word-sized du_max used to cut short
    assert not np.any(flags & RATE_LIMIT)


def test_rate_and_magnitude_limits_bind_bit_for_bit(workdir):
    spec = _limited({"u_min": -10.0, "u_max": 10.0, "du_max": 1.5}, {"range_u": [-3.0, 3.0]}, STEPS)
    program, u, flags = _driven(spec, workdir)
    assert np.all(np.abs(u) <= 10.0)
    assert np.all(np.abs(np.diff(u)) <= 1.5)
    assert u.min() == -10.0 and u.max() == 10.0
    assert np.any(flags & RATE_LIMIT) and np.any(flags & U_LIMIT)


def test_unrepresentable_limit_is_refused():
    with pytest.raises(sdpgen.DesignError, match="u_max"):
        sdpgen.build(_limited({"u_min": -1.0, "u_max": 1e30}))


# ---------------------------------------------------------------- the ARMv6-M product


@pytest.mark.parametrize("name", ["paper_example_q", "fx"])
def test_armv6m_product_is_bit_exact_with_the_twin(name, workdir):
    """NAME_mul's 16 x 16 branch (ARMv6-M, no 32 x 32 -> 64 multiply), compiled on the host, equals the twin."""
    from dataclasses import replace

    from sdpgen.codegen import generate_fixed_sources
    from sdpgen.compile.cffi_build import FixedController, compile_controller

    if name == "fx":
        spec = spec_from_mapping(_spec({"word": 32}), "m.toml")
    else:
        spec = sdpgen.load_model(EXAMPLES / f"{name}.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    sources = generate_fixed_sources(controller.program)
    assert "_mul(" in sources.source and "__ARM_ARCH_6M__" in sources.source
    v6m = replace(sources, source="#define __ARM_ARCH_6M__ 1 /* the test: the 16 x 16 branch on the host */\n" + sources.source)
    target = FixedController(spec, compile_controller(v6m, workdir), controller.program)
    limit = controller.program.limit
    seen = fuzz_c_against_twin(target, sdpgen.fixed_twin(target), 32, 61, [-(limit + 1), limit, 0, 1, -1, 2, -2, 65535, -65536], 31, steps=2000)
    assert seen & SATURATED


@pytest.mark.parametrize("rounding", ["nearest", "floor"])
def test_armv6m_helpers_against_python(rounding, tmp_path):
    """NAME_mul and NAME_divide's ARMv6-M branches, called directly on the host with extreme and random operands."""
    from sdpgen.fixedpoint.arithmetic import divide

    gcc = require("gcc")
    data = _spec({"word": 32, "rounding": rounding})
    data["model"]["b"] = "1.0 + 0.2*y[k-1]"
    model = spec_from_mapping(data, "m.toml")
    source = write(model, tmp_path, "fixed")
    text = source.read_text()
    assert "fx_long_divide(" in text and "fx_mul(" in text
    (tmp_path / "helpers.c").write_text(
        "#define __ARM_ARCH_6M__ 1 /* the ARMv6-M branches on the host */\n"
        f'#include "{source.name}"\n#include <stdio.h>\n#include <inttypes.h>\n'
        "int main(void)\n{\n    long long n, d;\n    int a, b;\n"
        "    while (scanf(\"%lld %lld %d %d\", &n, &d, &a, &b) == 4) {\n"
        "        unsigned status = 0u;\n        const fx_int q = fx_divide(n, d, &status);\n"
        "        printf(\"%\" PRId32 \" %u %\" PRId64 \"\\n\", q, status, fx_mul(a, b));\n    }\n    return 0;\n}\n"
    )
    run([gcc, "-std=c99", "-O2", "-Wall", "-Werror", "-Wno-unused-function", f"-I{tmp_path}", "helpers.c", "-o", "helpers"], tmp_path)
    rng = np.random.default_rng(16)
    limit, wide = (1 << 31) - 1, (1 << 62) - 1
    edges = [0, 1, -1, 2, -2, limit, -limit, -(limit + 1), 1 << 31, -(1 << 31), (1 << 32) - 1, wide, -wide, 65535, 65536, -65536, 3 << 30]
    cases = [(n, d) for n in edges for d in edges]
    for _ in range(20000):
        d = int(rng.integers(-(1 << 32), 1 << 32)) >> int(rng.integers(0, 32))
        n = int(rng.integers(-(1 << 62), 1 << 62)) >> int(rng.integers(0, 62))
        cases.append((n, d))
        cases.append((d * int(rng.integers(-limit, limit)) + int(rng.integers(-abs(d) - 1, abs(d) + 2)), d))  # near exact quotients
    cases = [(n, d) for n, d in cases if abs(n) <= wide and abs(d) <= wide]
    words = [0, 1, -1, 2, -2, limit, -limit, -(limit + 1), 65535, 65536, -65536]
    factors = [(int(rng.choice(words)), int(rng.integers(-(1 << 31), 1 << 31))) if i % 3 else tuple(int(x) for x in rng.integers(-(1 << 31), 1 << 31, 2)) for i in range(len(cases))]
    lines = "".join(f"{n} {d} {a} {b}\n" for (n, d), (a, b) in zip(cases, factors))
    result = subprocess.run([str(tmp_path / "helpers")], input=lines, capture_output=True, text=True, check=True).stdout.split("\n")
    for (n, d), (a, b), line in zip(cases, factors, result):
        flags = [0]
        expected = divide(n, d, limit, rounding, flags)
        q, status, product = (int(x) for x in line.split())
        assert (q, status) == (expected, flags[0]), (n, d)
        assert product == a * b, (a, b)
    assert len(result) >= len(cases)
