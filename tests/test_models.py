"""Identified models: lookup tables, predicted outputs for short lags, measured scheduling signals, [plant]."""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sdpgen
from sdpgen.expr import Table, table_lookup
from sdpgen.pipeline import generate
from sdpgen.verify import verify
from sdpgen.sim import sdp_series
from sdpgen.spec import load_spec, spec_from_mapping

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
INPUT_FAULT = 8


# ---------------------------------------------------------------- lookup tables


def table_model(real="double"):
    """The table example, in either real type (its CSV is found beside the file)."""
    path = EXAMPLES / "identified_tables.toml"
    data = tomllib.loads(path.read_text())
    data["codegen"] = {"real": real}
    return spec_from_mapping(data, str(path))


@pytest.mark.parametrize("real", ["double", "float"])
def test_table_example_follows_the_design_through_c(real):
    verification, trace = verify(table_model(real))
    assert verification.passed, verification
    # the run leaves the breakpoint ranges: b's table ends at y = 3, a1's starts at y = -2
    assert np.max(trace.y) > 2.0 and np.min(trace.y) < -1.0


def test_c_and_python_tables_agree_to_1e_12():
    model = sdpgen.load_model(EXAMPLES / "identified_tables.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    python = sdp_series(model, trace.y, trace.u, shift=model.model.delay)
    controller.reset()
    for k in range(len(trace.y)):
        controller.step(trace.y[k], trace.r[k])
        stored = [row[0] for row in controller._state.sdp]  # each SDP at chi_{k+tau}, computed in C
        assert stored == pytest.approx(list(python[k]), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("x", [(-1.0, 0.0, 1.0, 2.0, 3.0), (-1.0, 0.2, 0.3, 2.0, 3.0)])
def test_table_interpolation_clamps_and_matches_numpy(x):
    table = Table(arg=None, x=x, v=(1.0, -2.0, 0.5, 0.25, 4.0))
    lookup = table_lookup(table)
    points = np.linspace(-3.0, 5.0, 401)
    assert [lookup(p) for p in points] == pytest.approx(list(np.interp(points, x, table.v)), rel=1e-14, abs=1e-14)
    assert lookup(-100.0) == 1.0 and lookup(100.0) == 4.0  # clamped to the end values
    assert math.isnan(lookup(math.nan))
    assert (table.uniform_step is not None) == (x == (-1.0, 0.0, 1.0, 2.0, 3.0))


def test_generated_tables_are_prefixed_static_const_and_indexed_directly_when_uniform():
    sources = generate(sdpgen.load_model(EXAMPLES / "identified_tables.toml"))
    code = sources.source
    assert "static const identified_tables_real identified_tables_table0_x[8]" in code
    assert "static const identified_tables_real identified_tables_table2_slope[5]" in code
    table0 = code.split("static identified_tables_real identified_tables_table0(", 1)[1].split("\n}\n", 1)[0]
    table2 = code.split("static identified_tables_real identified_tables_table2(", 1)[1].split("\n}\n", 1)[0]
    assert "while (high - low > 1)" in table0  # non-uniform breakpoints: binary search
    assert "direct index" in table2 and "while" not in table2  # uniform: direct index
    assert "malloc" not in code
    single = generate(table_model("float"))
    assert "static const identified_tables_real identified_tables_table2_v[6] = { 0.59999999999999998f," in single.source
    assert "typedef float identified_tables_real;" in single.header


def write_model(tmp_path, a1, files=None):
    for name, text in (files or {}).items():
        (tmp_path / name).write_text(text)
    path = tmp_path / "model.toml"
    path.write_text(f'name = "t"\n[model]\nn = 1\ndelay = 1\na = [{json.dumps(a1)}]\nb = 1.0\n[design]\npoles = [0.1, 0.2]\n')
    return path


@pytest.mark.parametrize(
    "expression, files, reason",
    [
        ('table(y[k-1], file="missing.csv")', {}, "table file 'missing.csv': not found"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "x,v\n0,1\n1,oops\n"}, "table file 'a.csv': row 3: not a number"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "0,1\n1,2\n1,3\n"}, "table file 'a.csv': row 3: breakpoints must be strictly increasing"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "0,1\n1,2,3\n"}, "table file 'a.csv': row 2: expected 2 columns"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "0,1\n1,inf\n"}, "table file 'a.csv': row 2: not finite"),
        ('table(y[k-1], file="a.csv")', {"a.csv": "x,v\n0,1\n"}, "needs at least 2 data rows"),
        ("table(y[k-1], x=[0, 1, 2], v=[1, 2])", {}, "x and v differ in length"),
        ("table(y[k-1], x=[0], v=[1])", {}, "needs at least 2 points"),
        ("table(y[k-1], x=[0, 0, 1], v=[1, 2, 3])", {}, "breakpoints must be strictly increasing"),
        ("table(y[k-1], x=[0, 1e400], v=[1, 2])", {}, "not a finite double"),
        ("table(y[k-1], x=[0, y[k-1]], v=[1, 2])", {}, "must hold constant numbers"),
        ("table(y[k-1], x=0, v=[1, 2])", {}, "must be a list of numbers"),
        ("table(y[k-1], y=[0, 1], v=[1, 2])", {}, "table data must be x= and v=, or file="),
    ],
)
def test_table_validation_names_file_field_and_row(tmp_path, expression, files, reason):
    path = write_model(tmp_path, expression, files)
    with pytest.raises(sdpgen.SpecError, match=re.escape(f"{path}: model.a[0]: ") + ".*" + re.escape(reason)) as info:
        load_spec(path)
    assert "\n" not in str(info.value)


def test_table_file_with_header_and_comments_is_read_relative_to_the_model(tmp_path):
    path = write_model(tmp_path, 'table(y[k-1], file="a.csv")', {"a.csv": "# comment\nx,v\n\n0,1\n1,3\n"})
    spec = load_spec(path)
    (table,) = [spec.model.a[0]]
    assert isinstance(table, Table) and table.x == (0.0, 1.0) and table.v == (1.0, 3.0)


# ---------------------------------------------------------------- outputs needed before they are measured


def short_lag_mapping(mode, real="double", plant=None):
    mapping = {
        "name": "short_lags",
        "model": {"n": 2, "delay": 3, "a": ["-0.6 + 0.2*tanh(y[k-1])", "0.1*y[k-2]*sin(u[k-4])"], "b": "1 + 0.2*sin(y[k-1])"},
        "design": {"poles": [0.1, 0.2, 0.3, 0.4, 0.5], "future_outputs": mode},
        "codegen": {"real": real},
        "simulation": {"steps": 120, "reference": [[0, 0.0], [5, 1.0], [60, -0.5]]},
    }
    if plant:
        mapping["plant"] = plant
    return mapping


def test_short_lags_are_an_error_by_default_with_a_hint():
    with pytest.raises(sdpgen.SpecError, match=re.escape('mem.toml: model.a[0]: term y[k-1] at shift delay = 3 needs y[k+2]')) as info:
        spec_from_mapping(short_lag_mapping("error"), "mem.toml")
    assert 'future_outputs = "design" or "model"' in str(info.value)


@pytest.mark.parametrize("mode", ["design", "model"])
def test_u_lags_up_to_tau_stay_an_error_in_every_mode(mode):
    mapping = short_lag_mapping(mode)
    mapping["model"]["b"] = "1 + 0.1*u[k-3]"
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: model.b: term u[k-3] at shift delay = 3 needs u[k]")):
        spec_from_mapping(mapping, "mem.toml")


@pytest.mark.parametrize("mode", ["design", "model"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_both_modes_give_theorem_2_with_zero_mismatch(mode, real):
    verification, _ = verify(spec_from_mapping(short_lag_mapping(mode, real)))
    assert verification.passed and verification.theorem2, verification


def test_sdp_values_that_use_predictions_are_recomputed_each_sample():
    code = generate(spec_from_mapping(short_lag_mapping("model"))).source
    gains = code.split("static void short_lags_gains(", 1)[1].split("\n}\n", 1)[0]
    gains = re.sub(r"/\*.*?\*/", "", gains, flags=re.S)
    # a1 = -0.6 + 0.2 tanh(y[k-1]) is needed at shifts 1 (measured), 2 and 3 (predicted):
    # three tanh per sample, not one value carried across samples
    assert gains.count("tanh(") == 3
    assert "const short_lags_real yhat1 =" in gains and "const short_lags_real yhat2 =" in gains


@st.composite
def short_lag_models(draw):
    n = draw(st.integers(1, 3))
    tau = draw(st.integers(2, 4))
    a = []
    for _ in range(n):
        lag = draw(st.integers(1, tau - 1))
        coefficient = round(draw(st.floats(-0.3, 0.3)), 3)
        constant = round(draw(st.floats(-0.5, 0.5)), 3)
        body = draw(st.sampled_from(["tanh(y[k-{L}])", "sin(y[k-{L}])", "y[k-{L}]/(1 + y[k-{L}]**2)"])).format(L=lag)
        a.append(f"{constant} + {coefficient}*{body}")
    b_lag = draw(st.integers(1, tau))
    b = f"{round(draw(st.floats(1.0, 2.0)), 3)} + 0.2*atan(y[k-{b_lag}])"
    # Non-oscillatory designs (real poles in [0, 0.8]): with negative poles and large input
    # swings the "design" mode amplifies round-off beyond the bound (see the test below).
    poles = [round(draw(st.floats(0.0, 0.8)), 3) for _ in range(n + tau)]
    mode = draw(st.sampled_from(["design", "model"]))
    return {
        "name": "short_lag_random",
        "model": {"n": n, "delay": tau, "a": a, "b": b},
        "design": {"poles": poles, "future_outputs": mode},
        "simulation": {"steps": 60, "reference": [[0, 0.0], [5, 1.0], [35, -0.5]]},
    }


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mapping=short_lag_models())
def test_random_short_lag_models_meet_the_double_bounds(mapping):
    verification, _ = verify(spec_from_mapping(mapping, "random.toml"))
    assert verification.passed, (mapping, verification)


def test_design_mode_amplifies_round_off_where_model_mode_does_not():
    # Found by the property test with poles down to -0.8: the design response is an open-loop
    # guess of the future outputs, so round-off in y is not corrected by the prediction, and on
    # this oscillatory design with large inputs it grows during the transient before it decays.
    mapping = {
        "name": "round_off",
        "model": {"n": 3, "delay": 2, "a": ["0.0", "0.25*sin(y[k-1])", "0.0"], "b": "1.0 + 0.2*atan(y[k-1])"},
        "design": {"poles": [0.0, 0.0, -0.5, -0.75, -0.75]},
        "simulation": {"steps": 200, "reference": [[0, 0.0], [5, 1.0], [35, -0.5]]},
    }
    results = {}
    for mode in ("design", "model"):
        mapping["design"]["future_outputs"] = mode
        verification, trace = verify(spec_from_mapping(mapping))
        assert verification.max_u_error <= verification.u_bound  # the C matches its twin either way
        results[mode] = np.abs(trace.y - trace.y_design)
    assert np.max(results["model"]) < 1e-12
    assert 1e-9 < np.max(results["design"]) < 1e-5  # beyond the double bound, but bounded
    assert np.max(results["design"][-50:]) < 1e-12  # and it decays again


def test_mismatched_plant_both_modes_still_control():
    plant = {"n": 2, "delay": 3, "a": ["-0.65 + 0.2*tanh(y[k-1])", "0.1*y[k-2]*sin(u[k-4])"], "b": "1.1 + 0.2*sin(y[k-1])"}
    errors = {}
    for mode in ("design", "model"):
        verification, trace = verify(spec_from_mapping(short_lag_mapping(mode, plant=plant)))
        assert not verification.theorem2
        assert verification.passed  # C and twin agree; the deviation is only reported
        assert verification.max_y_error > 1e-3  # the mismatch shows
        assert abs(trace.y[-1] - trace.r[-1]) < 1e-3  # integral action still reaches the set point
        errors[mode] = float(np.sqrt(np.mean((trace.y - trace.y_design) ** 2)))
    # On this example (README): the model prediction tracks the design response a little better.
    assert errors["model"] < errors["design"]


# ---------------------------------------------------------------- measured scheduling signals


def test_signal_example_through_c_and_the_api():
    model = sdpgen.load_model(EXAMPLES / "scheduled_fan.toml")
    verification, trace = verify(model)
    assert verification.passed, verification
    assert set(trace.signals) == {"w"} and trace.signals["w"][60] == 2.0
    header = generate(model).header
    assert "scheduled_fan_real scheduled_fan_step(scheduled_fan_state *s, scheduled_fan_real y, scheduled_fan_real r, scheduled_fan_real w);" in header
    assert "void scheduled_fan_track(scheduled_fan_state *s, scheduled_fan_real y, scheduled_fan_real r, scheduled_fan_real w, scheduled_fan_real u_applied);" in header
    controller = sdpgen.build(model)
    with pytest.raises(TypeError, match=r"scheduled_fan.step\(\) takes y, r, w \(signals w\), got 2 values"):
        controller.step(0.0, 1.0)
    # the signal changes the gain: the same y, r with another w gives another u
    controller.reset()
    first = controller.step(0.2, 1.0, 0.0)
    controller.reset()
    assert controller.step(0.2, 1.0, 2.0) != first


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


def test_signal_replay_and_track_agree_between_c_and_twin():
    model = sdpgen.load_model(EXAMPLES / "scheduled_fan.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    u_c = controller.replay(trace.y, trace.r, trace.u, signals=trace.signals)
    u_py = sdpgen.reference_controller(model).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    assert np.array_equal(u_c, trace.u) and np.max(np.abs(u_c - u_py)) < 1e-12
    twin = sdpgen.reference_controller(model)
    controller.init_at(1.0, 0.5, 2.0)
    twin.init_at(1.0, 0.5, 2.0)
    controller.track(1.0, 1.0, 0.5, 2.0)
    twin.track(1.0, 1.0, 0.5, 2.0)
    assert controller.step(1.0, 1.0, 2.0) == pytest.approx(twin.step(1.0, 1.0, 2.0), rel=1e-12)


@pytest.mark.parametrize(
    "signals, field, reason",
    [
        (["y"], "model.signals[0]", "reserved name"),
        (["sin"], "model.signals[0]", "reserved name"),
        (["status"], "model.signals[0]", "reserved name"),
        (["int"], "model.signals[0]", "reserved name"),
        (["trusted"], "model.signals[0]", "reserved name"),  # a local of NAME_step
        (["w", "flags"], "model.signals[1]", "reserved name"),  # a local of the fixed-point NAME_step
        (["v12"], "model.signals[0]", "reserved name"),  # the fixed-point value locals
        (["m_real"], "model.signals[0]", "starts with the model's C prefix"),  # it would shadow the typedef m_real
        (["w", "w"], "model.signals[1]", "declared twice"),
        (["2w"], "model.signals[0]", "not a C identifier"),
        ([3], "model.signals[0]", "not a C identifier"),
    ],
)
def test_signal_names_are_validated(signals, field, reason):
    mapping = {"name": "m", "model": {"n": 1, "delay": 1, "a": [0.5], "b": 1, "signals": signals}, "design": {"poles": [0, 0]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape(f"mem.toml: {field}: {reason}")):
        spec_from_mapping(mapping, "mem.toml")


def test_signal_lags_and_profiles_are_validated():
    base = {"name": "m", "model": {"n": 1, "delay": 2, "a": [0.5], "b": "1 + 0.1*w[k-1]", "signals": ["w"]}, "design": {"poles": [0, 0, 0]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: model.b: term w[k-1] at shift delay = 2 needs w[k+1]")):
        spec_from_mapping(base, "mem.toml")
    base["model"]["b"] = "1 + 0.1*v[k-2]"
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: model.b: invalid expression")):
        spec_from_mapping(base, "mem.toml")
    base["model"]["b"] = "1 + 0.1*w[k-2]"
    base["simulation"] = {"signals": {"v": [[0, 1.0]]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: simulation.signals.v: unknown key")):
        spec_from_mapping(base, "mem.toml")
    base["simulation"] = {"signals": {"w": [[1, 1.0]]}}
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: simulation.signals.w[0]: profile must start at sample 0")):
        spec_from_mapping(base, "mem.toml")
    base["simulation"] = {}
    assert spec_from_mapping(base, "mem.toml").simulation.signals == (("w", ((0, 0.0),)),)


def test_plant_section_is_validated_like_the_model():
    mapping = short_lag_mapping("model", plant={"n": 2, "delay": 3, "a": ["y[k]"], "b": 1})
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: plant.a: wrong number of a-parameters (expected n = 2, got 1)")):
        spec_from_mapping(mapping, "mem.toml")
    mapping["plant"]["a"] = ["y[k]", 0.1]
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: plant.a[0]: term y[k] is not a past value")):
        spec_from_mapping(mapping, "mem.toml")
    mapping["plant"]["extra"] = 1
    with pytest.raises(sdpgen.SpecError, match=re.escape("mem.toml: plant.extra: unknown key")):
        spec_from_mapping(mapping, "mem.toml")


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
