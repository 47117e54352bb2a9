"""Models and status flags that tests of several tiers share."""

from __future__ import annotations

import tomllib

from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES


# The NAME_status flags of the generated C and of the Python twins.
U_LIMIT, RATE_LIMIT, GAINS_HELD, INPUT_FAULT, NUMERIC_FAULT = 1, 2, 4, 8, 16


# ---------------------------------------------------------------- the edge-behaviour models (limits, held gains)


def stable_model(**codegen):
    return spec_from_mapping(
        {
            "name": "stable_plant",
            "model": {"n": 1, "delay": 1, "a": ["-0.7 + 0.1*tanh(y[k-1])"], "b": "0.5 + 0.1*atan(u[k-2])"},
            "design": {"poles": ["0.5+0.3j", "0.5-0.3j"]},
            "codegen": codegen,
            "simulation": {"steps": 80, "reference": [[0, 0.0], [5, 1.0]]},
        }
    )


def b_crossing_model(**codegen):
    return spec_from_mapping(
        {
            "name": "b_crosses_zero",
            "model": {"n": 1, "delay": 1, "a": ["-0.5"], "b": "0.2 + 0.6*sin(u[k-2])"},
            "design": {"poles": [0.5, 0.4]},
            "codegen": {"b_min": 0.05, "u_min": -3.0, "u_max": 3.0, **codegen},
            "simulation": {"steps": 120, "reference": [[0, 0.0], [5, 0.5], [40, -0.3], [80, 0.4]]},
        }
    )


def sdpgen_d(model):
    from sdpgen.design import characteristic_polynomial

    return characteristic_polynomial(model.design.poles)


# ---------------------------------------------------------------- models of the C harness and code generation

B_CROSSING = {
    "name": "b_crosses_zero",
    "model": {"n": 1, "delay": 1, "a": ["-0.5"], "b": "0.2 + 0.6*sin(u[k-2])"},
    "design": {"poles": [0.5, 0.4]},
    "codegen": {"b_min": 0.05, "u_min": -3.0, "u_max": 3.0, "du_max": 0.5},
}


SEVERAL_FUNCTIONS = {
    "name": "several",
    "model": {"n": 2, "delay": 2, "a": ["0.1*sin(y[k-2])", "0.1*tanh(u[k-3])"], "b": "1 + 0.1*atan(u[k-3])*exp(-y[k-3]**2)"},
    "design": {"poles": [0.1, 0.2, 0.3, 0.4]},
}


# Coulomb friction: sign() in an a-parameter and in b, crossing zero both ways in the run
COULOMB = {
    "name": "coulomb",
    "model": {"n": 2, "delay": 1, "a": ["-1.2 + 0.05*sign(y[k-1])", "0.3"], "b": "0.5 + 0.1*sign(y[k-1] - 0.5)"},
    "design": {"poles": [0.5, 0.4, 0.3]},
    "simulation": {"steps": 150, "reference": [[0, 0.0], [10, 1.0], [60, -0.8], [110, 0.3]]},
}


# atan2 of arguments whose signs all change in the run: every quadrant, and at rest the y = 0 edge
# (atan2(0, 0.2)), the origin (atan2(0, 0)) and the x = 0 edge (atan2(-0.1, 0))
ATAN2 = {
    "name": "angle",
    "model": {
        "n": 2,
        "delay": 1,
        "a": ["-0.5 + 0.1*atan2(y[k-1], u[k-2] + 0.2)", "0.05*atan2(y[k-2], u[k-3])"],
        "b": "1.0 + 0.2*atan2(u[k-2] - 0.1, y[k-1])",
    },
    "design": {"poles": [0.5, 0.4, 0.3]},
    "simulation": {"steps": 160, "reference": [[0, 0.0], [10, 1.0], [60, -0.8], [110, 0.3]]},
}


MIXED = {
    "name": "mixed_model",
    "model": {
        "n": 2,
        "delay": 2,
        "a": ["0.1*sin(y[k-2])*tanh(u[k-3]) - 0.4 + pi/10", "exp(-y[k-3]**2)*0.2 + abs(u[k-4])/(1 + u[k-4]**2)"],
        "b": "1.5 + 0.2*atan2(y[k-2], 1 + y[k-3]**2) + 0.1*min(u[k-3], 1) - 0.1*max(sqrt(1 + y[k-2]**2), cosh(0.1*u[k-3]))",
    },
    "design": {"poles": [0.5, "0.3+0.3j", "0.3-0.3j", 0.1]},
}


# ---------------------------------------------------------------- a small fixed-point model, as a mapping


def _spec(fixed: dict | None = None, codegen: dict | None = None, **model) -> dict:
    data = {
        "name": "fx",
        "model": {"n": 1, "delay": 1, "a": ["-0.5 + 0.1*y[k-1]**2"], "b": "1.0 + 0.2*y[k-1]"} | model,
        "design": {"poles": [0.5, 0.4]},
        "codegen": {"real": "fixed"} | (codegen or {}),
        "simulation": {"steps": 120, "reference": [[0, 0.0], [10, 1.0], [60, -0.5]]},
    }
    if fixed is not None:
        data["codegen"]["fixed"] = fixed
    return data


# ---------------------------------------------------------------- lookup tables


def table_model(real="double"):
    """The table example, in either real type (its CSV is found beside the file)."""
    path = EXAMPLES / "identified_tables.toml"
    data = tomllib.loads(path.read_text())
    data["codegen"] = {"real": real}
    return spec_from_mapping(data, str(path))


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


def fuzz_c_against_twin(controller, twin, word: int, seed: int, picks: list[int], shifts: int, steps: int = 3000) -> int:
    """Drive a fixed-point C controller and its twin with integers at and near the word's limits
    (steps, tracks and init_at), asserting they agree bit for bit; returns the union of status flags."""
    import numpy as np

    limit = (1 << (word - 1)) - 1
    rng = np.random.default_rng(seed)
    seen = 0
    for k in range(steps):
        y, r, u = (int(picks[i]) if i < len(picks) else int(rng.integers(-limit, limit + 1)) >> int(rng.integers(0, shifts))
                   for i in rng.integers(0, len(picks) + 3, 3))
        if k % 500 == 499:
            controller.init_at_integer(y, u)
            twin.init_at_integer(y, u)
        elif k % 7 == 3:
            controller.track_integer(y, r, u)
            twin.track_integer(y, r, u)
        else:
            assert controller.step_integer(y, r) == twin.step_integer(y, r), k
        assert controller.status == twin.status, k
        seen |= controller.status
    return seen
