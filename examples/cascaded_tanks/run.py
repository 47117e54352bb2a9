"""The cascaded tanks end to end (issue 14, item 7): identify -> design with u limits 0 ... 10 V ->
generate -> closed loop against the physical simulator -> docs/figures/cascaded_tanks.png and .md.

Run from the repository root: ``python examples/cascaded_tanks/run.py`` (``--refit`` also refits
the simulator's constants, about 20 s; ``--output DIR`` puts the figure and report elsewhere).

1. Identify: ``sdpgen.identification.identify(u, y, name=..., source=...)`` on estimation.csv with
   its defaults, its ``.text`` (the model file) written to ``identified.toml`` beside this script.
   If the identifier is not importable yet, the hand-made stand-in ``hand_fit.toml`` is used and
   the report says so.
2. Design: the file's own design, with only ``u_min = 0.0`` and ``u_max = 10.0`` added under
   ``[codegen]``.
3. Generate: ``sdpgen.build`` generates the C, compiles it and imports it.
4. Closed loop from NAME_init against ``tanks.TankPlant`` (the benchmark description's equations
   with overflow, constants fitted to the record), set-point steps of 150 samples
   (``acceptance.SET_POINTS``), noise-free; the same run with 0.01 V sensor noise is reported too.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import acceptance  # noqa: E402
import tanks  # noqa: E402

IDENTIFIED = HERE / "identified.toml"
HAND = HERE / "hand_fit.toml"
NAME = "cascaded_tanks"


def identify_model() -> tuple[Path, str]:
    """(model file, how it was obtained)."""
    try:
        from sdpgen.identification import identify
    except ImportError:
        return HAND, "`sdpgen.identification.identify` is not importable yet; **fallback: the hand-made stand-in `hand_fit.toml`** was used"
    u, y = tanks.load_record()
    result = identify(u, y, name=NAME, source="examples/cascaded_tanks/estimation.csv")
    IDENTIFIED.write_text(result.text, encoding="utf-8")
    return IDENTIFIED, "`sdpgen.identification.identify` with its defaults, written to `identified.toml`"


def figure(outcome, path: Path, title: str) -> None:
    from sdpgen.writer import pyplot

    plt = pyplot()

    trace = outcome.trace
    t = trace.k * tanks.SAMPLE_TIME
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    top.plot(t, trace.r, "k--", lw=1.0, label="set point r")
    top.plot(t, trace.y, lw=1.4, label="level y (physical simulator)")
    top.fill_between(t, trace.r - outcome.tolerance, trace.r + outcome.tolerance, color="0.85", lw=0,
                     label=f"±{outcome.tolerance:g} V")
    top.axhline(tanks.CONSTANTS["x2max"], color="tab:red", lw=0.8, ls=":", label="lower tank overflows")
    top.set_ylabel("y (V)")
    top.set_ylim(0.0, 10.5)
    top.legend(loc="upper left", fontsize=8, ncol=2)
    top.set_title(title, fontsize=10)
    bottom.plot(t, trace.u, color="tab:green", lw=1.2, label="pump voltage u")
    for limit in acceptance.U_LIMITS:
        bottom.axhline(limit, color="tab:red", lw=0.9, ls="--")
    bottom.text(t[-1], acceptance.U_LIMITS[1], "u_max = 10 V", ha="right", va="top", fontsize=8, color="tab:red")
    bottom.text(t[-1], acceptance.U_LIMITS[0], "u_min = 0 V", ha="right", va="bottom", fontsize=8, color="tab:red")
    bottom.set_ylim(-0.5, 10.5)
    bottom.set_ylabel("u (V)")
    bottom.set_xlabel("time (s)")
    bottom.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--refit", action="store_true", help="refit the simulator's constants first")
    args = parser.parse_args(argv)

    if args.refit:
        constants, fit_rmse = tanks.fit_constants()
        tanks.CONSTANTS.clear()
        tanks.CONSTANTS.update(constants)
    fit_rmse = tanks.rmse()
    model_path, how = identify_model()
    check = acceptance.check_set_points()
    outcome = acceptance.settles(model_path)
    noisy = acceptance.settles(model_path, noise=0.01, seed=7)
    spec = outcome.model

    args.output.mkdir(parents=True, exist_ok=True)
    png = args.output / "cascaded_tanks.png"
    figure(outcome, png, f"{spec.name} (n = {spec.model.n}, delay = {spec.model.delay}) on the physical tank simulator, "
           f"u limited to 0 … 10 V")
    c = tanks.CONSTANTS
    reach = check["reachable"]
    lines = [
        "# Cascaded tanks: identified model, generated controller, physical simulator",
        "",
        "Written by `examples/cascaded_tanks/run.py` (issue 14, item 7); figure:",
        "[`cascaded_tanks.png`](cascaded_tanks.png). Data: the estimation record of the Cascaded Tanks",
        "benchmark (Schoukens, Mattsson, Wigren, Noël 2016; CC BY-SA 4.0; see",
        "[`examples/cascaded_tanks/README.md`](../../examples/cascaded_tanks/README.md)).",
        "",
        "## The physical simulator",
        "",
        "dx1/dt = −k1√x1 + k4 u, dx2/dt = k2√x1 − k3√x2 (+ k5 k4 u while the upper tank overflows), y = x2,",
        "both levels saturating (x1max, x2max); RK4, 8 steps per 4 s sample, u held and clamped to 0 … 10 V.",
        "Constants fitted to the whole estimation record by the free-run simulation error (bounded",
        "`scipy.optimize.least_squares`, 4 starts; k2 = k1 fixes the unmeasured upper level's scale):",
        "",
        "| k1 | k2 | k3 | k4 | k5 | x1max | x2max | x1(0) | x2(0) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        "| " + " | ".join(f"{c[key]:.4g}" for key in ("k1", "k2", "k3", "k4", "k5", "x1max", "x2max", "x1_0", "x2_0")) + " |",
        "",
        f"**Free-run simulation RMSE on the estimation record: {fit_rmse:.3f} V** (1024 samples).",
        "",
        f"Reachable steady levels without overflow: 0 … {reach['y_max']:.2f} V (the lower tank overflows",
        f"first; the upper one would be full at y = {reach['y_upper_full']:.2f} V); y = {reach['gain']:.3f} u² at rest.",
        "",
        "## The closed loop",
        "",
        f"Model: {how}.",
        f"Design: the file's poles {', '.join(f'{complex(p).real:g}' if complex(p).imag == 0 else str(p) for p in spec.design.poles)}",
        "with only `u_min = 0.0` and `u_max = 10.0` added under `[codegen]`; `sdpgen.build` generated and",
        "compiled the C; the controller starts from `NAME_init`, the tanks from x1 = x2 = 0.1 V.",
        f"Set points {', '.join(f'{v:g}' for v in acceptance.SET_POINTS)} V, {acceptance.STEP_SAMPLES} samples",
        f"({acceptance.STEP_SAMPLES * tanks.SAMPLE_TIME:g} s) each, held by u = "
        f"{', '.join(f'{v:.2f}' for v in check['inputs'])} V at rest.",
        f"Final error: the largest |y − r| over the last {outcome.tail} samples of each step.",
        "",
        "Noise-free:",
        "",
        outcome.table(),
        "",
        f"**{'Every step settled' if outcome.passed else 'NOT every step settled'} within {outcome.tolerance:g} V.**",
        "",
        "With white sensor noise of 0.01 V (seed 7; the final error includes the noise):",
        "",
        noisy.table(),
        "",
        f"**{'Every step settled' if noisy.passed else 'NOT every step settled'} within {noisy.tolerance:g} V.**",
        "",
    ]
    (args.output / "cascaded_tanks.md").write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))
    return 0 if outcome.passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
