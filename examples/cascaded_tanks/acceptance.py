"""The closed-loop acceptance harness of issue 14, item 3.

A model file (from ``sdpgen identify``, or the hand-made stand-in
``hand_fit.toml``) passes when, with only ``u_min = 0.0`` and ``u_max = 10.0``
added under ``[codegen]``, the controller generated from it, started from
``NAME_init`` (zero history), settles within 0.15 V of each of a series of
set-point steps of 150 samples on the physical simulator of the tanks
(``tanks.TankPlant``, not an SDP model), started nearly empty.

Set points: ``SET_POINTS`` = 3, 5, 7, 4, 6 V. With the fitted constants the
lower tank overflows first (x2max = 9.85 V, while the upper tank would be full
only at y = 10.55 V), so every level below 9.85 V can be held without
overflow; the pump holds 7 V with u = sqrt(7 / 0.695) = 3.2 V, a third of its
range, and the record itself visits 2.9 ... 10 V, so the set points lie where
the model was estimated, with at least 2.8 V of margin to the overflow.
``check_set_points`` recomputes this from the constants.

``settles(model)`` returns a :class:`Acceptance`: per step the final error
(the largest |y - r| over the step's last ``tail`` samples), the overshoot
(the largest excursion beyond the set point in the step's direction, V) and
whether it settled; ``passed`` when every step settled.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import tanks  # noqa: E402  (the simulator beside this file)

SET_POINTS = (3.0, 5.0, 7.0, 4.0, 6.0)  # V
STEP_SAMPLES = 150
TOLERANCE = 0.15  # V
TAIL = 10  # samples at the end of each step over which the final error is taken
START = (0.1, 0.1)  # the tanks' initial levels (x1, x2): nearly empty
U_LIMITS = (0.0, 10.0)


@dataclass(frozen=True)
class StepResult:
    set_point: float
    start: int  # first sample of the step
    stop: int  # one past its last sample
    final_error: float  # max |y - r| over the last `tail` samples, V
    overshoot: float  # max excursion beyond r in the step's direction, V (0 if none)
    settled: bool  # final_error <= tolerance
    u_saturated: float  # fraction of the step's samples with u at a limit


@dataclass
class Acceptance:
    steps: list[StepResult]
    trace: object  # the sdpgen Trace of the whole run
    tolerance: float
    tail: int
    model: object  # the Model actually built (with the limits)
    plant: object = field(default=None)

    @property
    def passed(self) -> bool:
        return all(step.settled for step in self.steps)

    @property
    def worst_final_error(self) -> float:
        return max(step.final_error for step in self.steps)

    def table(self) -> str:
        """The per-step figures as a Markdown table."""
        lines = ["| step | samples | set point (V) | final \\|y − r\\| (V) | overshoot (V) | u at a limit | settled within "
                 f"{self.tolerance:g} V |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for number, step in enumerate(self.steps, start=1):
            lines.append(f"| {number} | {step.start} … {step.stop - 1} | {step.set_point:g} | {step.final_error:.3f} | "
                         f"{step.overshoot:.3f} | {100 * step.u_saturated:.0f} % | {'yes' if step.settled else 'no'} |")
        return "\n".join(lines)


def with_limits(model, u_min: float = U_LIMITS[0], u_max: float = U_LIMITS[1]):
    """The model with only u_min and u_max set under [codegen] (everything else as in the file)."""
    import sdpgen

    if isinstance(model, (str, Path)):
        model = sdpgen.load_model(model)
    return dataclasses.replace(model, codegen=dataclasses.replace(model.codegen, u_min=float(u_min), u_max=float(u_max)))


def reference(set_points=SET_POINTS, step_samples: int = STEP_SAMPLES) -> np.ndarray:
    return np.repeat(np.asarray(set_points, dtype=float), step_samples)


def evaluate(y, r, u, set_points=SET_POINTS, step_samples: int = STEP_SAMPLES, tolerance: float = TOLERANCE,
             tail: int = TAIL, y_start: float | None = None, u_limits=U_LIMITS) -> list[StepResult]:
    """The per-step figures of a run (y, r, u arrays); the step before the first starts from ``y_start`` (default y[0])."""
    y, r, u = (np.asarray(v, dtype=float) for v in (y, r, u))
    results = []
    previous = float(y[0]) if y_start is None else float(y_start)
    for number, set_point in enumerate(set_points):
        start, stop = number * step_samples, (number + 1) * step_samples
        segment = y[start:stop]
        direction = 1.0 if set_point >= previous else -1.0
        final_error = float(np.max(np.abs(segment[-tail:] - r[start:stop][-tail:])))
        overshoot = max(0.0, float(np.max(direction * (segment - set_point))))
        at_limit = np.mean((u[start:stop] <= u_limits[0] + 1e-9) | (u[start:stop] >= u_limits[1] - 1e-9))
        results.append(StepResult(float(set_point), start, stop, final_error, overshoot,
                                  bool(final_error <= tolerance), float(at_limit)))
        previous = set_point
    return results


def check_set_points(set_points=SET_POINTS, constants=None, margin: float = 0.5) -> dict:
    """The reachable steady range from the constants, and that every set point lies below it by ``margin``."""
    reach = tanks.reachable_range(constants)
    inputs = [tanks.input_for(value, constants) for value in set_points]
    ok = all(0.0 < value <= reach["y_max"] - margin for value in set_points) and all(0.0 <= v <= U_LIMITS[1] for v in inputs)
    return {"reachable": reach, "inputs": inputs, "ok": ok}


def settles(model, steps: int = STEP_SAMPLES, set_points=SET_POINTS, *, plant=None, x0=START, noise: float = 0.0,
            seed: int = 0, tolerance: float = TOLERANCE, tail: int = TAIL, workdir=None) -> Acceptance:
    """Run the acceptance test of ``model`` (a model-file path or a loaded Model).

    Adds only u_min = 0, u_max = 10 under [codegen], builds the controller
    (``sdpgen.build``), and runs ``len(set_points)`` set-point steps of
    ``steps`` samples each through ``sdpgen.closed_loop`` (which starts the
    controller from ``NAME_init``) against ``plant`` (default: the physical
    tank simulator from the levels ``x0``, with measurement noise of standard
    deviation ``noise`` V).
    """
    import sdpgen

    limited = with_limits(model)
    controller = sdpgen.build(limited, workdir=workdir)
    if plant is None:
        plant = tanks.TankPlant(x0=x0, noise=noise, seed=seed).plant()
    trace = sdpgen.closed_loop(controller, plant, reference=reference(set_points, steps))
    results = evaluate(trace.y, trace.r, trace.u, set_points, steps, tolerance, tail)
    return Acceptance(results, trace, tolerance, tail, limited, plant)


if __name__ == "__main__":
    path = sys.argv[1] if len(sys.argv) > 1 else HERE / "hand_fit.toml"
    outcome = settles(path)
    print(outcome.table())
    print("passed" if outcome.passed else "FAILED")
