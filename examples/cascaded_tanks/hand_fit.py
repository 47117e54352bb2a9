"""Writes hand_fit.toml: a hand-made stand-in SDP model of the cascaded tanks.

Until ``sdpgen.identification.identify`` exists the acceptance harness needs
a model file; this is a deliberately simple one, not the identifier's method:

    y_k = -a1{y_{k-1}} y_{k-1} - a2 y_{k-2} + b{y_{k-1}} u_{k-1}     (n = 2, delay = 1)

with a1 and b piecewise-linear tables on y[k-1] (breakpoints BREAKS) and a2 a
constant. Stage 1: ordinary least squares on the equation error (the model is
linear in the table values). Stage 2: the same coefficients refined by the
free-run simulation error (scipy.optimize.least_squares), from the first two
measured samples. Both RMSEs go into the file's header. The design poles are
chosen by hand (POLES).

Run: ``python examples/cascaded_tanks/hand_fit.py`` (from anywhere).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE / "estimation.csv"
OUTPUT = HERE / "hand_fit.toml"
BREAKS = (3.0, 5.0, 7.0, 10.0)  # y breakpoints of the tables (the record visits 2.9 ... 10)
POLES = (0.85, 0.85, 0.85)  # n + delay = 3, real, well inside the unit circle


def load() -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(DATA, delimiter=",", comments="#", skiprows=2)
    return data[:, 1], data[:, 2]


def hats(x: np.ndarray) -> np.ndarray:
    """The interpolation basis of a clamped piecewise-linear table on BREAKS: (len(x), len(BREAKS))."""
    eye = np.eye(len(BREAKS))
    return np.stack([np.interp(x, BREAKS, eye[j]) for j in range(len(BREAKS))], axis=1)


def unpack(theta: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    m = len(BREAKS)
    return theta[:m], float(theta[m]), theta[m + 1:]


def simulate(theta: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Free run from the first two measured samples."""
    a1, a2, b = unpack(theta)
    s = np.empty(len(y))
    s[:2] = y[:2]
    for k in range(2, len(y)):
        a1k = np.interp(s[k - 1], BREAKS, a1)
        bk = np.interp(s[k - 1], BREAKS, b)
        s[k] = -a1k * s[k - 1] - a2 * s[k - 2] + bk * u[k - 1]
    return s


def fit() -> dict:
    from scipy.optimize import least_squares

    u, y = load()
    phi = hats(y[1:-1])
    regressors = np.hstack([-phi * y[1:-1, None], -y[:-2, None], phi * u[1:-1, None]])
    theta_ls, *_ = np.linalg.lstsq(regressors, y[2:], rcond=None)
    prediction_rmse = float(np.sqrt(np.mean((regressors @ theta_ls - y[2:]) ** 2)))
    ls_sim = float(np.sqrt(np.mean((simulate(theta_ls, u, y)[2:] - y[2:]) ** 2)))
    result = least_squares(lambda th: simulate(th, u, y)[2:] - y[2:], theta_ls, x_scale="jac", max_nfev=2000)
    theta = result.x
    sim_rmse = float(np.sqrt(np.mean(result.fun**2)))
    return {"theta": theta, "theta_ls": theta_ls, "prediction_rmse_ls": prediction_rmse,
            "simulation_rmse_ls": ls_sim, "simulation_rmse": sim_rmse, "samples": len(y)}


def _numbers(values) -> str:
    return "[" + ", ".join(f"{float(v):.10g}" for v in values) + "]"


def write(result: dict, path: Path = OUTPUT) -> str:
    a1, a2, b = unpack(result["theta"])
    x = _numbers(BREAKS)
    text = f"""# HAND-MADE STAND-IN, not the output of `sdpgen identify`: a simple least-squares fit written by
# examples/cascaded_tanks/hand_fit.py so that the acceptance harness (acceptance.py) can be developed
# and tested before the identifier exists.
# Data: examples/cascaded_tanks/estimation.csv ({result['samples']} samples, 4 s; cascaded tanks benchmark,
#   Schoukens, Mattsson, Wigren, Noel 2016, CC BY-SA 4.0).
# Structure: n = 2, delay = 1; a1 and b tables on y[k-1] (breakpoints {', '.join(f'{v:g}' for v in BREAKS)}), a2 constant.
# Fit: equation-error least squares (one-step prediction RMSE {result['prediction_rmse_ls']:.3f} V, its free-run
#   simulation RMSE {result['simulation_rmse_ls']:.3f} V), then refined by the free-run simulation error:
#   simulation RMSE {result['simulation_rmse']:.3f} V on the whole record (no split: a stand-in, not a benchmark entry).
# Design: poles chosen by hand. No input limits here: the acceptance harness adds u_min = 0, u_max = 10.
name = "tanks_hand"

[model]
n = 2
delay = 1
a = ["table(y[k-1], x={x}, v={_numbers(a1)})", "{a2:.10g}"]
b = "table(y[k-1], x={x}, v={_numbers(b)})"

[design]
poles = {_numbers(POLES)}

[simulation]
steps = 300
reference = [[0, 0.0], [10, 5.0], [160, 6.0]]
"""
    path.write_text(text, encoding="utf-8")
    return text


if __name__ == "__main__":
    outcome = fit()
    print(write(outcome))
