"""A physical simulator of the cascaded tanks (the benchmark description's eqs. 1-3, with overflow).

Not an SDP model: the plant the generated controllers are judged against
(issue 14, items 3 and 7). State x1 (upper tank), x2 (lower tank), input u
(pump voltage, clamped to the pump's range 0 ... 10 V), output y = x2::

    dx1/dt = -k1 sqrt(x1) + k4 u
    dx2/dt =  k2 sqrt(x1) - k3 sqrt(x2) + k5 * overflow
    y      =  x2

Overflow. The upper tank holds at most x1max: when it is full and the pump
delivers more than it drains (k4 u > k1 sqrt(x1max)), x1 stays at x1max and
the lower tank receives, besides the drain k2 sqrt(x1max), a fraction k5 of
the pump's flow k4 u (the water spilling over the rim; the rest leaves the
system). That is the brief's form; the alternative "a fraction k5 of the
excess k4 u - k1 sqrt(x1max)" (no jump in the lower tank's inflow when the
upper tank fills) was fitted too and reached 0.45 V against 0.42 V, with k5
at its bound 1, so the data prefer the brief's form. The lower tank holds
at most x2max: y saturates there (near 10 V in the record).

Gauge. The upper level is never measured, so its scale is not identifiable:
x1 -> s x1 with (k1, k2, k4, x1max, x1(0)) -> (k1 sqrt(s), k2 / sqrt(s),
k4 s, s x1max, s x1(0)) gives the same y. The fit fixes the scale by k2 = k1
(x1 in the units in which the upper tank's outflow is the lower tank's
inflow); k5 is then a true fraction in [0, 1].

Integration: classical RK4 with a fixed step of ``SAMPLE_TIME / SUBSTEPS``
over each 4 s sample with the input held (zero-order hold); after each step
the levels are clamped to [0, x1max] and [0, x2max] (a projected RK4: the
right-hand side already stops a full tank from rising).

``CONSTANTS`` below are the fitted values; ``fit_constants()`` regenerates
them from ``estimation.csv`` (free-run simulation error, bounded
``scipy.optimize.least_squares``, several starts) and ``python tanks.py``
prints them and the fit RMSE. ``FIT_RMSE`` is what they reached.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE / "estimation.csv"
SAMPLE_TIME = 4.0  # s
SUBSTEPS = 8  # RK4 steps per sample (0.5 s)
U_MIN, U_MAX = 0.0, 10.0  # the pump's physical range, V

# Fitted by fit_constants() on estimation.csv (all 1024 samples, free run from the fitted initial state).
CONSTANTS: dict[str, float] = {
    "k1": 0.046761340511811196,
    "k2": 0.046761340511811196,
    "k3": 0.04758069299597138,
    "k4": 0.03966086446988617,
    "k5": 0.6114648151248517,
    "x1max": 10.926755640327311,
    "x2max": 9.851834903334597,
    "x1_0": 5.230895022225133,
    "x2_0": 5.168267958674096,
}
FIT_RMSE = 0.4169  # free-run simulation RMSE of CONSTANTS on estimation.csv, V

FREE = ("k1", "k3", "k4", "k5", "x1max", "x2max", "x1_0", "x2_0")  # k2 = k1 (the gauge)


def load_record(path: Path = DATA) -> tuple[np.ndarray, np.ndarray]:
    """(u, y) of the estimation record."""
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    return data[:, 1].copy(), data[:, 2].copy()


def _rates(c: dict[str, float]):
    k1, k2, k3, k4, k5 = c["k1"], c["k2"], c["k3"], c["k4"], c["k5"]
    x1max, x2max = c["x1max"], c["x2max"]
    drain_full = k1 * math.sqrt(x1max)

    def rates(x1: float, x2: float, u: float) -> tuple[float, float]:
        x1 = min(max(x1, 0.0), x1max)
        x2 = min(max(x2, 0.0), x2max)
        s1 = math.sqrt(x1)
        inflow = k4 * u
        if x1 >= x1max and inflow > drain_full:
            d1 = 0.0
            spill = k5 * inflow
        else:
            d1 = inflow - k1 * s1
            spill = 0.0
        d2 = k2 * s1 - k3 * math.sqrt(x2) + spill
        if x2 >= x2max and d2 > 0.0:
            d2 = 0.0
        return d1, d2

    return rates


def _advance(rates, c: dict[str, float], x1: float, x2: float, u: float, substeps: int = SUBSTEPS) -> tuple[float, float]:
    """The state one sample later, u held; projected RK4."""
    h = SAMPLE_TIME / substeps
    x1max, x2max = c["x1max"], c["x2max"]
    for _ in range(substeps):
        a1, a2 = rates(x1, x2, u)
        b1, b2 = rates(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2, u)
        c1, c2 = rates(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2, u)
        d1, d2 = rates(x1 + h * c1, x2 + h * c2, u)
        x1 = min(max(x1 + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1), 0.0), x1max)
        x2 = min(max(x2 + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2), 0.0), x2max)
    return x1, x2


def simulate(u, constants: dict[str, float] | None = None, x0: tuple[float, float] | None = None, substeps: int = SUBSTEPS) -> np.ndarray:
    """Free-run y_0 ... y_{N-1} for inputs u_0 ... u_{N-1} (y_k = x2 at t = 4k; u clamped to 0 ... 10 V)."""
    c = CONSTANTS if constants is None else constants
    rates = _rates(c)
    x1, x2 = (c["x1_0"], c["x2_0"]) if x0 is None else x0
    y = np.empty(len(u))
    for k, uk in enumerate(u):
        y[k] = x2
        x1, x2 = _advance(rates, c, x1, x2, min(max(float(uk), U_MIN), U_MAX), substeps)
    return y


def steady_state(u: float, constants: dict[str, float] | None = None) -> tuple[float, float]:
    """(x1, x2) at rest under a constant u (with both overflows)."""
    c = CONSTANTS if constants is None else constants
    u = min(max(u, U_MIN), U_MAX)
    inflow = c["k4"] * u
    drain_full = c["k1"] * math.sqrt(c["x1max"])
    if inflow <= drain_full:
        x1 = (inflow / c["k1"]) ** 2
        into_lower = c["k2"] * math.sqrt(x1)
    else:
        x1 = c["x1max"]
        into_lower = c["k2"] * math.sqrt(x1) + c["k5"] * inflow
    x2 = min((into_lower / c["k3"]) ** 2, c["x2max"])
    return x1, x2


def reachable_range(constants: dict[str, float] | None = None) -> dict[str, float]:
    """The steady levels the pump can hold without either tank overflowing.

    ``y_max``: the highest rest level with the upper tank below x1max and the
    lower below x2max; ``u_at_y_max``: the input that holds it. Set points
    above y_max are held only with a tank at its limit (overflowing).
    """
    c = CONSTANTS if constants is None else constants
    y_upper_full = (c["k2"] / c["k3"]) ** 2 * c["x1max"]  # lower level when the upper tank is just full
    y_max = min(y_upper_full, c["x2max"])
    gain = (c["k2"] * c["k4"] / (c["k1"] * c["k3"])) ** 2  # y = gain * u^2 without overflow
    return {"y_min": 0.0, "y_max": y_max, "u_at_y_max": math.sqrt(y_max / gain), "gain": gain,
            "y_upper_full": y_upper_full, "x2max": c["x2max"]}


def input_for(y: float, constants: dict[str, float] | None = None) -> float:
    """The constant u that holds the lower level at y (below overflow)."""
    return math.sqrt(y / reachable_range(constants)["gain"])


class TankPlant:
    """The tanks as ``f(k, y_past, u_past) -> y_k`` for ``sdpgen.Plant.from_function``.

    y_0 is the initial lower level; y_k (k >= 1) is x2 after u_{k-1}
    (clamped to 0 ... 10 V) held over the previous 4 s. ``noise``: the
    standard deviation of white measurement noise added to y (V), drawn
    from ``numpy.random.default_rng(seed)``, restarted at k = 0, so every
    closed loop sees the same noise. Samples must come in order from 0
    (``closed_loop`` resets the plant, which starts at k = 0 again).
    """

    def __init__(self, x0: tuple[float, float] = (0.1, 0.1), constants: dict[str, float] | None = None,
                 noise: float = 0.0, seed: int = 0):
        self.constants = dict(CONSTANTS if constants is None else constants)
        self.x0 = (float(x0[0]), float(x0[1]))
        self.noise = float(noise)
        self.seed = seed
        self._rates = _rates(self.constants)
        self._k = -1
        self.state = self.x0
        self.u_applied: list[float] = []

    def __call__(self, k: int, y_past, u_past) -> float:
        if k == 0:
            self.state = self.x0
            self._rng = np.random.default_rng(self.seed)
            self.u_applied = []
        elif k != self._k + 1:
            raise ValueError(f"TankPlant: sample {k} out of order (expected {self._k + 1})")
        else:
            u = min(max(float(u_past[0]), U_MIN), U_MAX)
            self.u_applied.append(u)
            self.state = _advance(self._rates, self.constants, *self.state, u)
        self._k = k
        y = self.state[1]
        if self.noise:
            y += self.noise * float(self._rng.standard_normal())
        return y

    def plant(self):
        """This simulator as an sdpgen plant."""
        import sdpgen

        return sdpgen.Plant.from_function(self)


# ---------------------------------------------------------------- the fit


def _constants_from(theta) -> dict[str, float]:
    c = dict(zip(FREE, (float(value) for value in theta)))
    c["k2"] = c["k1"]
    return {key: c[key] for key in ("k1", "k2", "k3", "k4", "k5", "x1max", "x2max", "x1_0", "x2_0")}


def rmse(constants: dict[str, float] | None = None, path: Path = DATA) -> float:
    """Free-run simulation RMSE on the record (all samples, from the constants' initial state), V."""
    u, y = load_record(path)
    return float(np.sqrt(np.mean((simulate(u, constants) - y) ** 2)))


def fit_constants(path: Path = DATA, starts: int = 4, seed: int = 1, verbose: bool = False) -> tuple[dict[str, float], float]:
    """Fit the constants to the record by the free-run simulation error; (constants, RMSE).

    Bounded (every constant positive, k5 <= 1, levels within 0 ... 20 V)
    ``scipy.optimize.least_squares`` from a physically reasoned start and
    ``starts - 1`` random perturbations of it; the best is kept.
    """
    from scipy.optimize import least_squares

    u, y = load_record(path)
    # Reasoned start: time constants ~ 100 s, static gain y = g u^2 with g ~ mean(y)/mean(u)^2,
    # overflow near the record's top; x2(0) the first measurement.
    k = 0.05
    g = float(np.mean(y) / np.mean(u) ** 2)
    base = np.array([k, k, k * math.sqrt(g), 0.5, 10.0, 10.0, float(y[0]), float(y[0])])
    lower = np.array([1e-4, 1e-4, 1e-4, 0.0, 1.0, 5.0, 0.0, 0.0])
    upper = np.array([1.0, 1.0, 1.0, 1.0, 30.0, 12.0, 30.0, 12.0])
    rng = np.random.default_rng(seed)

    def residual(theta):
        return simulate(u, _constants_from(theta)) - y

    best = None
    for start in range(starts):
        theta0 = base.copy() if start == 0 else np.clip(base * np.exp(rng.normal(0.0, 0.3, base.size)), lower + 1e-6, upper - 1e-6)
        theta0[3] = 0.5 if start == 0 else float(rng.uniform(0.1, 0.9))
        # A coarse difference step first (the overflow switches make the cost kinked), then a fine one.
        result = least_squares(residual, theta0, bounds=(lower, upper), x_scale="jac", diff_step=1e-2, max_nfev=400)
        result = least_squares(residual, result.x, bounds=(lower, upper), x_scale="jac", diff_step=1e-3, max_nfev=400)
        value = float(np.sqrt(np.mean(result.fun**2)))
        if verbose:
            print(f"start {start}: RMSE {value:.4f} V after {result.nfev} evaluations")
        if best is None or value < best[1]:
            best = (_constants_from(result.x), value)
    return best


if __name__ == "__main__":
    constants, value = fit_constants(verbose=True)
    print("CONSTANTS = {" + ", ".join(f'"{key}": {number:.6g}' for key, number in constants.items()) + "}")
    print(f"FIT_RMSE = {value:.4f}")
    print(reachable_range(constants))
