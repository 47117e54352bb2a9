"""Instructions per step on the Cortex-M cores (processor in the loop); lines for docs/benchmarks.md.

    python bench/target.py          # prints the section

The paper example built as double (``examples/paper_example.toml``), float
(``paper_example_float.toml``) and fixed point (``paper_example_q.toml``),
cross-compiled with ``-Os`` and ``-O2`` for Cortex-M0+ (soft float), Cortex-M4F
(FPv4-SP: double is soft) and Cortex-M7 (FPv5-D16), linked with newlib-nano
and ``--gc-sections``, and run on Unicorn in closed loop with the Python plant
as ``sdpgen verify --target`` runs it (``sdpgen.verify.verify_target_controllers``;
its verdict is in the table, and the function split is that run's). Every
``NAME_step`` is counted from its entry to its return,
callees included, IT-skipped instructions included, and split by where the
code was linked from. The worst case is the observed maximum over a second
run of the same model with input limits (u_min, du_max) and a b_min that
holds the gains at the samples of smallest |b|, with NaN measurements at three samples
(floating point only: an integer has no NaN), so that the limit, held-gain
and fault branches all run.
"""

from __future__ import annotations

import math
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sdpgen.codegen import generate_fixed_sources  # noqa: E402
from sdpgen.contract import FIXED_STATUS_FLAGS  # noqa: E402
from sdpgen.pipeline import fixed_spec, generate  # noqa: E402
from sdpgen.sim import Plant, closed_loop  # noqa: E402
from sdpgen.spec import spec_from_mapping  # noqa: E402
from sdpgen.target import CORES, OPTIMIZATIONS, flash_size, mean_per_step, missing_requirements, target_controllers  # noqa: E402
from sdpgen.verify import verify_target_controllers  # noqa: E402

MODELS = {"double": "paper_example.toml", "float": "paper_example_float.toml", "fixed": "paper_example_q.toml"}
# what the worst-case run adds to the model file's [codegen]: limits the run just reaches (u spans -4.37 .. 0.07,
# its steps reach 0.71) and a b_min just above the smallest |b_tau| of the run (2.3654; b = 2.5 + 0.1 atan(u)),
# so that the gains are held at a few samples: held longer, the paper example's loop diverges
WORST_CASE_CODEGEN = {"u_min": -4.3, "du_max": 0.65, "b_min": 2.3658}
FAULT_SAMPLES = (60, 61, 130)
# Targets of issue 16 (paper example, -Os, mean per step)
M0_FIXED_TARGET, M0_FIXED_AIM, M4F_FLOAT_TARGET, M4F_FLOAT_AIM, M4F_FLASH_AIM = 1800, 1400, 300, 260, 1024


class FaultyPlant:
    """A plant whose measurement fails (NaN) at the given samples."""

    def __init__(self, plant, faults):
        self.plant, self.faults = plant, set(faults)

    def reset(self) -> None:
        self.plant.reset()

    def measure(self, k: int) -> float:
        y = self.plant.measure(k)
        return math.nan if k in self.faults else y

    def apply(self, k: int, u: float) -> None:
        self.plant.apply(k, u)


def _mapping(real: str) -> dict:
    with open(ROOT / "examples" / MODELS[real], "rb") as stream:
        return tomllib.load(stream)


def worst_case_spec(real: str):
    mapping = _mapping(real)
    mapping["codegen"] = {**mapping.get("codegen", {}), **WORST_CASE_CODEGEN}
    return spec_from_mapping(mapping)


CALLS = ("memset", "memcpy")
# where the step goes, function by function (verification run, -Os)
SPLIT_CASES = (("cortex-m0plus", "fixed"), ("cortex-m4f", "float"), ("cortex-m7", "double"))


def measure_row(real: str, core: str, optimization: str, work: Path, shown: int = 8) -> dict:
    """One table row: the verdict and figures of ``verify --target``, the same run's steps function by
    function (memset and memcpy, the largest ``shown``), and the worst-case run's maximum."""
    spec = spec_from_mapping(_mapping(real))
    emulated, host = target_controllers(spec, core, optimization, work / f"{real}-{core}{optimization}")
    verification, _ = verify_target_controllers(spec, emulated, host, core, optimization)
    functions = mean_per_step(emulated.counts, "by_function")  # verify's run, function by function
    firmware = emulated.firmware
    ranked = sorted(functions.items(), key=lambda item: (-item[1], item[0]))[:shown]
    worst = worst_case_spec(real)
    emulated, _ = target_controllers(worst, core, optimization, work / f"worst-{real}-{core}{optimization}")
    plant = Plant.from_model(worst)
    trace = closed_loop(emulated, plant if real == "fixed" else FaultyPlant(plant, FAULT_SAMPLES))
    worst_counts = [count.total for count in emulated.counts]
    worst_calls = {name for count in emulated.counts for name, _ in count.by_function if name in CALLS}
    return {
        "verification": verification,
        "worst_max": max(worst_counts),
        "worst_mean": float(np.mean(worst_counts)),
        "flags": {flag.name: int(np.count_nonzero(trace.status & flag.value)) for flag in FIXED_STATUS_FLAGS},
        "calls": sum(functions.get(name, 0.0) for name in CALLS),
        "call_names": sorted({name for name in CALLS if functions.get(name)} | worst_calls),
        "split": [(name, firmware.library_of(firmware.symbols[name][0]) if name in firmware.symbols else "?", value)
                  for name, value in ranked],
    }


def m4f_flash(work: Path) -> dict[tuple[str, str], int]:
    sizes = {}
    for real in MODELS:
        spec = spec_from_mapping(_mapping(real))
        sources = generate_fixed_sources(fixed_spec(spec)) if real == "fixed" else generate(spec)
        for optimization in OPTIMIZATIONS:
            sizes[(real, optimization)] = flash_size(
                sources.header, sources.source, sources.name, real, len(spec.model.signals), CORES["cortex-m4f"], optimization,
                work / f"flash-{real}{optimization}",
            )
    return sizes


def measure(work: Path) -> dict:
    rows = {}
    for core in CORES:
        for real in MODELS:
            for optimization in OPTIMIZATIONS:
                rows[(core, real, optimization)] = measure_row(real, core, optimization, work)
    return {"rows": rows, "flash": m4f_flash(work)}


def _verdict(value: float, limit: float) -> str:
    return "met" if value <= limit else "MISSED"


def report_lines(results: dict) -> list[str]:
    from sdpgen.target.firmware import cross_compiler_version

    compiler = cross_compiler_version()
    lines = [
        "## Cortex-M: instructions per step on the target (processor in the loop)",
        "",
        " ".join(__doc__.split("\n\n")[2].split()) + f" Compiler: `{compiler}`; emulator: Unicorn "
        "(Cortex-M0 model for the M0+, Cortex-M4 for the M4F, the generic ARMv8 model in Thumb state for the M7, whose "
        "Unicorn model lacks double-precision VFP).",
        "",
        "| core | real | opt | mean | max | worst-case max | worst max / mean | controller | libgcc | libm | libc | memset+memcpy | verify --target |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for (core, real, optimization), row in results["rows"].items():
        verification = row["verification"]
        split = dict(verification.instructions_by_library)
        mean = verification.instructions_mean
        lines.append(
            f"| {CORES[core].label} | {real} | {optimization} | {mean:.1f} | {verification.instructions_max} | {row['worst_max']} | "
            f"{row['worst_max'] / mean:.2f} | " + " | ".join(f"{split.get(name, 0.0):.1f}" for name in ("controller", "libgcc", "libm", "libc"))
            + f" | {row['calls']:.1f} | {verification.verdict} |"
        )
    rows = results["rows"]
    m0_fixed = rows[("cortex-m0plus", "fixed", "-Os")]["verification"].instructions_mean
    m4f_float = rows[("cortex-m4f", "float", "-Os")]["verification"].instructions_mean
    calls = sorted({name for row in rows.values() for name in row["call_names"]})
    calling = {name: [f"{CORES[core].label.split(' (')[0]} {real} {opt}" for (core, real, opt), row in rows.items() if name in row["call_names"]]
               for name in calls}
    float_flags = rows[("cortex-m4f", "float", "-Os")]["flags"]
    fixed_flags = rows[("cortex-m0plus", "fixed", "-Os")]["flags"]
    flash = results["flash"]
    lines += [
        "",
        "*mean*, *max* and the split are over the model file's 200-sample verification run; *worst-case max* is over the",
        "run with limits, held gains and faults (samples with each flag, float: "
        + ", ".join(f"{name} {count}" for name, count in float_flags.items() if name != "SATURATED")
        + "; fixed: " + ", ".join(f"{name} {count}" for name, count in fixed_flags.items() if name not in ("INPUT_FAULT", "NUMERIC_FAULT")) + ").",
        "*memset+memcpy* is what the step spends in those two C-library functions; executed inside a step (either run): "
        + ("; ".join(f"{name} in {len(where)} of {len(rows)} builds ({', '.join(where) if len(where) < len(rows) else 'all'})"
                     for name, where in calling.items()) if calls else "neither") + ".",
        "",
        f"- Cortex-M0+ fixed, -Os: {m0_fixed:.0f} instructions per step (target ≤ {M0_FIXED_TARGET}, aim {M0_FIXED_AIM}): "
        f"{_verdict(m0_fixed, M0_FIXED_TARGET)}",
        f"- Cortex-M4F float, -Os: {m4f_float:.0f} instructions per step (target ≤ {M4F_FLOAT_TARGET}, aim {M4F_FLOAT_AIM}): "
        f"{_verdict(m4f_float, M4F_FLOAT_TARGET)}",
        f"- no memset/memcpy inside a step: {'met' if not calls else 'MISSED (' + ', '.join(calls) + ')'}",
        "- Cortex-M4F flash of a firmware that calls only `NAME_init` and `NAME_step` (newlib-nano, --gc-sections, "
        "libraries included, no start-up code): " + "; ".join(
            f"{real} {optimization} {size} B" for (real, optimization), size in flash.items()
        ) + f"; float -Os against the aim of ≤ {M4F_FLASH_AIM} B: {_verdict(flash[('float', '-Os')], M4F_FLASH_AIM)}",
        "",
        "What was done and where the gaps are (the function splits below show the figures): on ARMv6-M the",
        "fixed-point products are `NAME_mul` (32 x 32 -> 64 from four 16 x 16 products, inline, instead of",
        "libgcc's `__muldi3`) and the law's 64 / 32 division is `NAME_long_divide` (two 16-bit quotient digits)",
        "where the divisor and quotient fit 32 bits; what remains is mostly the full 32 x 32 products, which",
        "narrower formats chosen by the planner would shorten. The floating-point step tests every value it",
        "stores with the comparisons Frama-C EVA reasons with (what `sdpgen prove` needs), also when u came",
        "out finite; on the M4F three comparisons cost more than the bit test, and they are most of the",
        "commit, which is why the M4F float target is missed. Tried without gain: `inline` on `prepare`, 64-bit adds in `NAME_mul`, a signed",
        "decomposition of the product, a shift-and-subtract 64 / 32 loop.",
        "",
    ]
    for core, real in SPLIT_CASES:
        split = rows.get((core, real, "-Os"), {}).get("split", [])
        lines += [
            f"Where a step goes, {CORES[core].label}, {real}, -Os (largest functions, instructions per step, callees apart):",
            "",
            "| function | linked from | instructions/step |",
            "| --- | --- | ---: |",
            *(f"| {name} | {library} | {value:.1f} |" for name, library, value in split),
            "",
        ]
    return lines


def main() -> int:
    missing = missing_requirements()
    if missing:
        print(f"bench/target.py: needs {', '.join(missing)} (pip install 'sdpgen[target]'; make toolchains)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="sdpgen-bench-target-") as scratch:
        print("\n".join(report_lines(measure(Path(scratch)))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
