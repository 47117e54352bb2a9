"""Speed and quality of ``sdpgen identify`` (issue 14, items 5 and 9); prints the figures.

    python bench/identification.py [--tanks PATH/estimation.csv]

1. 1024 samples of the synthetic SDP plant of the recovery study, the default
   structure search (n = 1..4, delay = 1..6, scheduling variables): <= 10 s.
2. 10^5 samples, the structure given (n, delay and --sdp): <= 60 s.
3. The cascaded-tanks estimation record (read here with numpy, not by the
   package): identify with the defaults on the first 2/3, free-run simulation
   RMSE on the last 1/3 from the start of the record and started from the
   measured samples just before it (clamped to the output limits the
   identified model carries, as its model file simulates).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sdpgen.identification.data import log_from_arrays  # noqa: E402
from sdpgen.identification.identify import identify  # noqa: E402
from sdpgen.identification.tables import free_run  # noqa: E402

TANKS = Path(__file__).resolve().parents[1] / "examples" / "cascaded_tanks" / "estimation.csv"


def synthetic(N: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = np.zeros(N)
    for k in range(2, N):
        y[k] = (0.5 + 0.3 * np.tanh(y[k - 1])) * y[k - 1] + (0.5 + 0.2 * np.sin(u[k - 2])) * u[k - 1]
    return u, y + rng.normal(0.0, 0.01 * np.std(y), N)


def heldout_rmse(result, u, y, cut: int) -> tuple[float, float]:
    """(RMSE from the start of the record, RMSE of a free run started at cut from measured samples), on y[cut:];
    the free runs clamped to the model's output limits, as the written model file simulates."""
    sdps = result.sdps
    values = [t.v[None, :] for t in sdps]
    limits = getattr(result, "limits", (None, None))
    whole = free_run(result.structure, sdps, values, log_from_arrays(u, y), segments=(1, len(y)), limits=limits)[0, 0]
    L = result.structure.start
    tail = free_run(result.structure, sdps, values, log_from_arrays(u[cut - L:], y[cut - L:]), segments=(1, len(y) - cut + L),
                    limits=limits)[0, 0][L:]
    return float(np.sqrt(np.mean((whole[cut:] - y[cut:]) ** 2))), float(np.sqrt(np.mean((tail - y[cut:]) ** 2)))


def measure(tanks: Path = TANKS) -> dict[str, object]:
    """Every figure of the report, from real runs (times in seconds, RMSE in the data's units)."""
    figures: dict[str, object] = {}
    u, y = synthetic(1024)
    started = time.perf_counter()
    result = identify(u, y)
    figures["search_1024_s"] = time.perf_counter() - started
    figures["search_1024_structure"] = result.structure.label()
    figures["search_1024_relative_rmse"] = result.figures["simulation_rmse"] / float(np.std(y))
    u, y = synthetic(100_000)
    started = time.perf_counter()
    result = identify(u, y, n=1, delay=1, sdp={"a1": "y[k-1]", "b": "u[k-2]"})
    figures["given_100000_s"] = time.perf_counter() - started
    figures["given_100000_relative_rmse"] = result.figures["simulation_rmse"] / float(np.std(y))
    data = np.genfromtxt(tanks, delimiter=",", comments="#", skip_header=2)
    u, y = data[:, 1], data[:, 2]
    cut = 2 * len(y) // 3
    result = identify(u[:cut], y[:cut], source="estimation.csv[:2/3]", name="tanks")
    whole, tail = heldout_rmse(result, u, y, cut)
    figures.update(tanks_cut=cut, tanks_split_structure=result.structure.label(), tanks_split_in_sample=result.figures["simulation_rmse"],
                   tanks_split_from_start=whole, tanks_split_from_measured=tail,
                   tanks_split_limits=getattr(result, "limits", (None, None)),
                   tanks_split_at_limit=int(np.count_nonzero(y[:cut] == np.max(y[:cut]))))
    full = identify(u, y, source="estimation.csv", name="tanks")
    figures.update(tanks_structure=full.structure.label(), tanks_rmse=full.figures["simulation_rmse"], tanks_pole=full.poles[0].real)
    return figures


def _limits_text(limits, at_limit: int) -> str:
    parts = [f"{key} = {value!r}" for key, value in zip(("y_min", "y_max"), limits) if value is not None]
    return f"{', '.join(parts)} ({at_limit} samples at max(y))" if parts else "none"


def report_lines(figures: dict[str, object]) -> list[str]:
    """The identification section of docs/benchmarks.md."""
    search, given = figures["search_1024_s"], figures["given_100000_s"]
    return [
        "## Identification (`sdpgen identify`)",
        "",
        "| case | time | target |",
        "| --- | ---: | --- |",
        f"| 1024 samples of the recovery study's plant, default structure search | {search:.2f} s | ≤ 10 s: {'met' if search <= 10 else 'MISSED'} |",
        f"| 10⁵ samples, structure given | {given:.2f} s | ≤ 60 s: {'met' if given <= 60 else 'MISSED'} |",
        "",
        f"- the search chose {figures['search_1024_structure']}; simulation RMSE / std(y) = {figures['search_1024_relative_rmse']:.4f} "
        f"(10⁵ samples: {figures['given_100000_relative_rmse']:.4f})",
        f"- cascaded tanks, defaults, fitted on samples 0 … {figures['tanks_cut'] - 1}: output saturation detected "
        f"{_limits_text(figures['tanks_split_limits'], figures['tanks_split_at_limit'])}; {figures['tanks_split_structure']}, in-sample "
        f"simulation RMSE {figures['tanks_split_in_sample']:.3f} V; on the last third {figures['tanks_split_from_start']:.3f} V "
        f"(free run from the start), {figures['tanks_split_from_measured']:.3f} V (from the measured samples at {figures['tanks_cut']}); "
        f"target on the benchmark's held-back test record ≤ 0.45 V: "
        f"{'met on this split' if figures['tanks_split_from_start'] <= 0.45 else 'MISSED on this split'}",
        f"- cascaded tanks, whole record: {figures['tanks_structure']}, simulation RMSE {figures['tanks_rmse']:.3f} V, default poles {figures['tanks_pole']:g}",
        "",
    ]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tanks", default=str(TANKS))
    arguments = parser.parse_args()
    print("\n".join(report_lines(measure(Path(arguments.tanks)))))


if __name__ == "__main__":
    main()
