"""Speed and quality of ``sdpgen identify`` (issue 14, items 5 and 9); prints the figures.

    python bench/identification.py [--tanks PATH/estimation.csv]

1. 1024 samples of the synthetic SDP plant of the recovery study, the default
   structure search (n = 1..4, delay = 1..6, scheduling variables): <= 10 s.
2. 10^5 samples, the structure given (n, delay and --sdp): <= 60 s.
3. The cascaded-tanks estimation record (read here with numpy, not by the
   package): identify with the defaults on the first 2/3, free-run simulation
   RMSE on the last 1/3 started from the measured samples just before it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sdpgen.identification.identify import identify  # noqa: E402
from sdpgen.identification.tables import free_run  # noqa: E402

TANKS = "/work/shared/data/cascaded_tanks/estimation.csv"


def synthetic(N: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = np.zeros(N)
    for k in range(2, N):
        y[k] = (0.5 + 0.3 * np.tanh(y[k - 1])) * y[k - 1] + (0.5 + 0.2 * np.sin(u[k - 2])) * u[k - 1]
    return u, y + rng.normal(0.0, 0.01 * np.std(y), N)


def heldout_rmse(result, u, y, cut: int) -> tuple[float, float]:
    """(RMSE from the start of the record, RMSE of a free run started at cut from measured samples), on y[cut:]."""
    sdps = result.sdps
    values = [t.v[None, :] for t in sdps]
    whole = free_run(result.structure, sdps, values, y, u, {}, (1, len(y)))[0, 0]
    L = result.structure.start
    tail = free_run(result.structure, sdps, values, y[cut - L:], u[cut - L:], {}, (1, len(y) - cut + L))[0, 0][L:]
    return float(np.sqrt(np.mean((whole[cut:] - y[cut:]) ** 2))), float(np.sqrt(np.mean((tail - y[cut:]) ** 2)))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tanks", default=TANKS)
    arguments = parser.parse_args()
    u, y = synthetic(1024)
    started = time.perf_counter()
    result = identify(u, y)
    print(f"1024 samples, default search: {time.perf_counter() - started:.2f} s (search {result.figures['seconds_search']:.2f} s), "
          f"chosen {result.structure.label()}, simulation RMSE / std(y) = {result.figures['simulation_rmse'] / np.std(y):.4f}")
    u, y = synthetic(100_000)
    started = time.perf_counter()
    result = identify(u, y, n=1, delay=1, sdp={"a1": "y[k-1]", "b": "u[k-2]"})
    print(f"100000 samples, given structure: {time.perf_counter() - started:.2f} s, "
          f"simulation RMSE / std(y) = {result.figures['simulation_rmse'] / np.std(y):.4f}")
    if Path(arguments.tanks).is_file():
        data = np.genfromtxt(arguments.tanks, delimiter=",", comments="#", skip_header=2)
        u, y = data[:, 1], data[:, 2]
        cut = 2 * len(y) // 3
        started = time.perf_counter()
        result = identify(u[:cut], y[:cut], source="estimation.csv[:2/3]", name="tanks")
        whole, tail = heldout_rmse(result, u, y, cut)
        print(f"cascaded tanks, fit on samples 0..{cut - 1} ({time.perf_counter() - started:.2f} s): {result.structure.label()}, "
              f"in-sample simulation RMSE {result.figures['simulation_rmse']:.3f} V; last 1/3: free run from the start "
              f"{whole:.3f} V, from the measured samples at {cut} {tail:.3f} V")
        started = time.perf_counter()
        full = identify(u, y, source="estimation.csv", name="tanks")
        print(f"cascaded tanks, whole record ({time.perf_counter() - started:.2f} s): {full.structure.label()}, "
              f"simulation RMSE {full.figures['simulation_rmse']:.3f} V, default poles {full.poles[0].real:g}")


if __name__ == "__main__":
    main()
