"""The estimator seam: the registry, the least-squares baseline, and identify's options (issue 21)."""

from __future__ import annotations

import ast
import dataclasses
import json
import tomllib
from pathlib import Path
from typing import get_type_hints

import numpy as np
import pytest

from sdpgen.cli import _parser, main
from sdpgen.errors import SpecError, UsageError
from sdpgen.identification.data import log_from_arrays
from sdpgen.identification.estimators import DEFAULT_ESTIMATOR, ESTIMATORS, estimator
from sdpgen.identification.fit import FitOptions, SdpEstimate
from sdpgen.identification.identify import identify
from sdpgen.identification.least_squares import LeastSquaresTables
from sdpgen.identification.options import IdentifyKeywords, IdentifyOptions
from sdpgen.identification.structure import Structure
from sdpgen.spec import spec_from_mapping

# The true plant: y_k = -a1{w[k-1]} y_{k-1} + b{u[k-2]} u_{k-1}, both SDPs tables on 5 equally spaced
# breakpoints over exactly the range the record visits (w in [0, 1], u in [-2, 2]).
A1_X, A1_V = np.linspace(0.0, 1.0, 5), np.array([-0.3, -0.6, -0.45, -0.8, -0.4])
B_X, B_V = np.linspace(-2.0, 2.0, 5), np.array([0.4, 0.75, 0.5, 0.6, 0.9])
STRUCTURE = Structure(1, 1, (("w", 1), ("u", 2)))
N = 800


def table_record(noise: float = 0.0, seed: int = 11):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 4 + 1), 4)[:N]
    w = np.repeat(rng.uniform(0.0, 1.0, N // 7 + 1), 7)[:N]
    u[10:14], u[40:44] = -2.0, 2.0  # the ends of the visited range are the true breakpoints' ends
    w[20:27], w[60:67] = 0.0, 1.0
    y = np.zeros(N)
    for k in range(2, N):
        a1 = np.interp(w[k - 1], A1_X, A1_V)
        b = np.interp(u[k - 2], B_X, B_V)
        y[k] = -a1 * y[k - 1] + b * u[k - 1]
    measured = y + rng.normal(0.0, noise * np.std(y), N) if noise else y
    return u, w, measured


def test_least_squares_recovers_a_known_table_model_exactly_without_noise():
    u, w, y = table_record()
    fit = LeastSquaresTables()(log_from_arrays(u, y, {"w": w}), STRUCTURE)
    a1, b = fit.curves
    assert (a1.state, b.state) == (("w", 1), ("u", 2))
    assert np.max(np.abs(a1.value - np.interp(a1.x, A1_X, A1_V))) < 1e-9
    assert np.max(np.abs(b.value - np.interp(b.x, B_X, B_V))) < 1e-9
    assert fit.prediction_rmse < 1e-9 and fit.edf == 10.0 and fit.iterations == 1
    assert a1.nvr is None and b.nvr is None  # no random walk, no noise-variance ratio


def test_least_squares_bands_hold_the_truth_at_40_db():
    u, w, y = table_record(noise=0.01)
    fit = LeastSquaresTables()(log_from_arrays(u, y, {"w": w}), STRUCTURE)
    for curve, knots, values in zip(fit.curves, (A1_X, B_X), (A1_V, B_V)):
        truth = np.interp(curve.x, knots, values)
        assert np.mean(np.abs(curve.value - truth) <= 2.0 * curve.se) >= 0.9, curve.name
        assert np.median(2.0 * curve.se) < 0.1 * np.ptp(values), curve.name  # and the band says something


def test_least_squares_differs_from_the_backfitting_between_breakpoints():
    """A smooth SDP: the backfitting follows it, the 5-breakpoint baseline cannot (the two are not one estimator)."""
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-2.0, 2.0, 201), 5)[:1000]
    y = np.zeros(1000)
    for k in range(2, 1000):
        y[k] = 0.5 * y[k - 1] + (0.5 + 0.2 * np.sin(3.0 * u[k - 2])) * u[k - 1]
    log = log_from_arrays(u, y)
    structure = Structure(1, 1, (None, ("u", 2)))
    errors = {}
    for kind in ("RW", "LS"):
        b = estimator(kind)(log, structure, FitOptions()).curves[1]
        errors[kind] = float(np.sqrt(np.mean((b.value - (0.5 + 0.2 * np.sin(3.0 * b.x))) ** 2)))
    assert errors["RW"] < 0.01 < errors["LS"], errors


def test_identify_with_the_least_squares_estimator_writes_the_known_tables():
    u, w, y = table_record()
    result = identify(u, y, signals={"w": w}, n=1, delay=1, sdp={"a1": "w[k-1]", "b": "u[k-2]"}, kind="LS", name="known")
    spec = spec_from_mapping(tomllib.loads(result.text), source="known.toml")
    a1, b = result.sdps
    np.testing.assert_allclose(a1.x, A1_X, atol=1e-12)
    np.testing.assert_allclose(b.x, B_X, atol=1e-12)
    np.testing.assert_allclose(a1.v, A1_V, atol=1e-6)
    np.testing.assert_allclose(b.v, B_V, atol=1e-6)
    assert "table(w[k-1], x=[0.0, 0.25, 0.5, 0.75, 1.0]" in result.text and spec.model.signals == ("w",)
    assert result.figures["simulation_rmse"] < 1e-6 * np.std(y)
    assert [entry["nvr"] for entry in result.as_dict()["sdps"]] == [None, None]
    json.dumps(result.as_dict(), allow_nan=False)  # what --json prints


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_every_registered_estimator_keeps_the_protocol(name):
    u, w, y = table_record(noise=0.01)
    log = log_from_arrays(u, y, {"w": w})
    structure = Structure(2, 1, (("w", 1), None, ("u", 2)))
    for options in (FitOptions(), FitOptions(start=5, screening=True)):
        fit = ESTIMATORS[name].estimate(log, structure, options)
        L = structure.start if options.start is None else options.start
        assert isinstance(fit, SdpEstimate) and fit.structure == structure
        assert fit.values.shape == (N - L, 3) and fit.residual.shape == (N - L,)
        assert [c.name for c in fit.curves] == ["a1", "a2", "b"] and [c.state for c in fit.curves] == list(structure.states)
        for curve in fit.curves:
            assert len(curve.x) == len(curve.value) == len(curve.se) and np.all(np.diff(curve.x) >= 0)
            assert np.all(np.isfinite(curve.value)) and np.all(curve.se >= 0)
        assert len(fit.curves[1].x) == 1  # a constant: one value
        assert np.isfinite(fit.prediction_rmse) and fit.prediction_rmse < 0.1 * np.std(y)


def test_the_command_line_offers_every_registered_estimator(tmp_path, capsys):
    kind = next(action for action in _parser()._subparsers._group_actions[0].choices["identify"]._actions
                if action.dest == "kind")
    assert tuple(kind.choices) == tuple(ESTIMATORS) and kind.default == DEFAULT_ESTIMATOR
    assert all(name in kind.help for name in ESTIMATORS)
    u, w, y = table_record()
    data = tmp_path / "log.csv"
    data.write_text("u,w,y\n" + "".join(f"{a:.17g},{b:.17g},{c:.17g}\n" for a, b, c in zip(u, w, y)))
    out = tmp_path / "known.toml"
    code = main(["identify", str(data), "-o", str(out), "--signals", "w", "--n", "1", "--delay", "1",
                 "--sdp", "a1=w[k-1]", "--sdp", "b=u[k-2]", "--kind", "LS", "--json", "--plot", str(tmp_path / "sdps.png")])
    assert code == 0 and (tmp_path / "sdps.png").read_bytes().startswith(b"\x89PNG")  # a curve without an NVR draws too
    printed = json.loads(capsys.readouterr().out)
    assert printed["structure"] == "n=1 delay=1 a1{w[k-1]} b{u[k-2]}" and printed["sdps"][0]["nvr"] is None
    assert spec_from_mapping(tomllib.loads(out.read_text()), source="known.toml").model.n == 1
    with pytest.raises(SystemExit) as exited:
        main(["identify", str(data), "-o", str(out), "--kind", "XX"])
    assert exited.value.code == 2
    with pytest.raises(UsageError, match=r"kind: expected one of RW, IRW, LS, got 'XX'"):
        identify(u, y, kind="XX")


def test_the_least_squares_breakpoints_are_checked():
    with pytest.raises(UsageError, match="knots: expected an integer >= 2"):
        LeastSquaresTables(knots=1)


def test_identify_keywords_are_the_options_fields():
    assert list(get_type_hints(IdentifyKeywords)) == [field.name for field in dataclasses.fields(IdentifyOptions)]
    assert get_type_hints(IdentifyKeywords) == get_type_hints(IdentifyOptions)


def test_identify_takes_an_options_object_or_keywords():
    u, w, y = table_record(noise=0.01)
    options = IdentifyOptions(n=1, delay=1, sdp={"a1": "w[k-1]", "b": "u[k-2]"}, kind="LS", name="known")
    by_object = identify(u, y, signals={"w": w}, options=options)
    by_keywords = identify(u, y, signals={"w": w}, n=1, delay=1, sdp={"a1": "w[k-1]", "b": "u[k-2]"}, kind="LS", name="known")
    assert by_object.text == by_keywords.text
    overridden = identify(u, y, signals={"w": w}, options=options, name="other")  # a keyword wins over the object
    assert 'name = "other"' in overridden.text
    with pytest.raises(TypeError):
        identify(u, y, nn=1)


def test_identify_writes_the_sample_time_and_the_units():
    u, w, y = table_record(noise=0.01)
    result = identify(u, y, signals={"w": w}, n=1, delay=1, sdp={"a1": "w[k-1]", "b": "u[k-2]"}, kind="LS",
                      sample_time=0.25, units={"y": "m", "u": "V", "w": "rad/s"})
    spec = spec_from_mapping(tomllib.loads(result.text), source="timed.toml")
    assert spec.sample_time == 0.25 and spec.units == (("y", "m"), ("u", "V"), ("w", "rad/s"))
    plain = identify(u, y, signals={"w": w}, n=1, delay=1, sdp={"a1": "w[k-1]", "b": "u[k-2]"}, kind="LS")
    assert "sample_time" not in plain.text and "[units]" not in plain.text
    with pytest.raises(SpecError, match=r"^model identified from <memory>: sample_time: "):
        identify(u, y, signals={"w": w}, n=1, delay=1, sdp={"a1": "w[k-1]", "b": "u[k-2]"}, kind="LS", sample_time=-1.0)


def test_every_identification_parameter_is_typed_and_no_function_takes_more_than_8():
    """Issue 21: identification's signatures are typed (32 % were not) and narrow (identify took 13)."""
    package = Path(__file__).resolve().parents[2] / "sdpgen" / "identification"
    untyped, wide = [], []
    for path in sorted(package.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            arguments = node.args
            parameters = [*arguments.posonlyargs, *arguments.args, *arguments.kwonlyargs,
                          *([arguments.vararg] if arguments.vararg else []), *([arguments.kwarg] if arguments.kwarg else [])]
            if parameters and parameters[0].arg in ("self", "cls"):
                parameters = parameters[1:]
            where = f"{path.name}:{node.lineno} {node.name}"
            untyped += [f"{where}({p.arg})" for p in parameters if p.annotation is None]
            if len(parameters) > 8:
                wide.append(f"{where}: {len(parameters)}")
    assert not untyped and not wide, (untyped, wide)
