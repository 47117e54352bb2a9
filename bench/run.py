"""Benchmarks (``make bench``) -> docs/benchmarks.md and docs/figures/benchmarks.png.

Instruction counts come from valgrind's callgrind, per ``NAME_step`` call,
over a recorded closed-loop run replayed by ``bench/driver.c`` (gcc -O2,
``--toggle-collect`` on the step function, lazy binding off); the
math-library part is counted separately and excluded from the ratios.
Compared: the generated controller, the online-solve baseline
(``bench/online_solve.py``: Sigma_k built and solved by Gaussian elimination
every sample) and, for the paper example, a hand-written controller
(``bench/handwritten``). Times are medians of repeated runs on this machine.
The Cortex-M section counts instructions on the target ISA instead, by
emulating the linked firmware (``bench/target.py``, ``sdpgen.target``).
"""

from __future__ import annotations

import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import sdpgen  # noqa: E402
import identification  # noqa: E402
import target  # noqa: E402
from online_solve import online_sources  # noqa: E402
from sdpgen.pipeline import generate  # noqa: E402
from sdpgen.spec import spec_from_mapping, with_real  # noqa: E402
from sdpgen.writer import pyplot  # noqa: E402

FLAGS = ["-std=c99", "-O2", "-g"]


def synthetic(n: int, tau: int, name: str = "synthetic") -> sdpgen.Model:
    """A synthetic SDP model: every a_m and b state dependent, bounded, causal."""
    a = [f"{0.3 / (m + 1):.4f}*tanh(y[k-{tau + (m % 2)}]) - {0.5 / (m + 1):.4f}" for m in range(n)]
    b = f"1 + 0.2*atan(u[k-{tau + 1}])"
    poles = [round(0.1 + 0.7 * i / (n + tau), 4) for i in range(n + tau)]
    return spec_from_mapping({
        "name": name, "model": {"n": n, "delay": tau, "a": a, "b": b}, "design": {"poles": poles},
        "simulation": {"steps": 300, "reference": [[0, 0.0], [10, 1.0], [150, -0.5]]},
    })


def record(model, folder: Path) -> Path:
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    path = folder / "trace.txt"
    path.write_text("".join(f"{float(y)!r} {float(r)!r} {float(u)!r}\n" for y, r, u in zip(trace.y, trace.r, trace.u)))
    return path


def driver(header: Path, source: Path, name: str, folder: Path, fixed: bool = False) -> Path:
    binary = folder / f"driver_{name}"
    subprocess.run(
        ["gcc", *FLAGS, f"-DMODEL={name}", f'-DMODEL_HEADER="{header.name}"', f"-I{header.parent}", *(["-DFIXED_POINT"] if fixed else []),
         str(ROOT / "bench" / "driver.c"), str(source), "-o", str(binary), "-lm"],
        check=True, capture_output=True, text=True,
    )
    return binary


def write_sources(sources, folder: Path) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / sources.header_name).write_text(sources.header)
    (folder / sources.source_name).write_text(sources.source)
    return folder / sources.header_name, folder / sources.source_name


def breakdown(binary: Path, trace: Path, function: str, steps: int) -> list[tuple[str, float]]:
    """Instructions per step of each function called inside ``function`` (exclusive costs)."""
    out = binary.with_suffix(".callgrind")
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", f"--toggle-collect={function}", str(binary), str(trace)],
        check=True, capture_output=True, text=True, env=dict(os.environ, LD_BIND_NOW="1"),
    )
    annotated = subprocess.run(["callgrind_annotate", "--threshold=100", str(out)], check=True, capture_output=True, text=True).stdout
    rows = []
    for match in re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+[^:\n]*:(\S+) \[", annotated, re.M):
        rows.append((match.group(2), int(match.group(1).replace(",", "")) / steps))
    return rows


def instructions(binary: Path, trace: Path, function: str, steps: int) -> tuple[float, float]:
    """(instructions per step outside libm, libm instructions per step) inside ``function``."""
    out = binary.with_suffix(".callgrind")
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", f"--toggle-collect={function}", str(binary), str(trace)],
        check=True, capture_output=True, text=True, env=dict(os.environ, LD_BIND_NOW="1"),
    )
    annotated = subprocess.run(["callgrind_annotate", "--threshold=100", str(out)], check=True, capture_output=True, text=True).stdout
    total = int(re.search(r"([\d,]+)\s+\(100\.0%\)\s+PROGRAM TOTALS", annotated).group(1).replace(",", ""))
    libm = sum(int(match.group(1).replace(",", "")) for match in re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+.*libm\.so", annotated, re.M))
    return (total - libm) / steps, libm / steps


def measure(model, folder: Path) -> dict[str, float]:
    folder.mkdir(parents=True, exist_ok=True)
    trace = record(model, folder)
    steps = len(trace.read_text().splitlines())
    results = {}
    for variant, sources in (("generated", generate(model)), ("online", online_sources(model))):
        header, source = write_sources(sources, folder / variant)
        binary = driver(header, source, sources.name, folder / variant)
        results[variant], results[f"{variant}_libm"] = instructions(binary, trace, f"{sources.name}_step", steps)
    return results


def real_types(model, trace: Path, folder: Path) -> dict[str, tuple[float, float]]:
    """Instructions per step (no libm, libm) of one model built as double, float and fixed point,
    replaying the same recorded run."""
    steps = len(trace.read_text().splitlines())
    counts = {}
    for real in ("double", "float", "fixed"):
        sources = generate(with_real(model, real))
        header, source = write_sources(sources, folder / real)
        binary = driver(header, source, sources.name, folder / real, fixed=real == "fixed")
        counts[real] = instructions(binary, trace, f"{sources.name}_step", steps)
    return counts


def codegen_time(n: int, tau: int, folder: Path, repeats: int = 3) -> tuple[float, float]:
    """Median wall time of `sdpgen generate` and its peak memory (MiB)."""
    spec_file = folder / f"gen_{n}_{tau}.toml"
    model = synthetic(n, tau)
    from sdpgen.analysis import model_file_text

    spec_file.write_text(model_file_text(model))
    script = (
        "import resource, sys, time; from sdpgen.cli import main; start = time.perf_counter();"
        "code = main(['generate', sys.argv[1], '-o', sys.argv[2]]); elapsed = time.perf_counter() - start;"
        "print(elapsed, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, file=sys.stderr); sys.exit(code)"
    )
    times, memory = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        result = subprocess.run([sys.executable, "-c", script, str(spec_file), str(folder / "out")], capture_output=True, text=True, check=True)
        times.append(time.perf_counter() - start)
        memory.append(float(result.stderr.split()[-1]))
    return statistics.median(times), max(memory)


def throughput(steps: int = 20000) -> float:
    model = sdpgen.load_model(ROOT / "examples" / "paper_example.toml")
    controller = sdpgen.build(model)
    reference = np.where(np.arange(steps) % 400 < 200, 1.0, 0.5)
    rates = []
    for _ in range(3):
        start = time.perf_counter()
        sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model), reference=reference)
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def fit_exponent(x: list[float], y: list[float]) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main() -> int:
    for tool in ("valgrind", "callgrind_annotate", "gcc"):
        if not shutil.which(tool):
            print(f"bench: {tool} not found (make toolchains installs it)", file=sys.stderr)
            return 2
    missing = target.missing_requirements()
    if missing:
        print(f"bench: {', '.join(missing)} not found (make venv installs unicorn and pyelftools, make toolchains the cross compiler)", file=sys.stderr)
        return 2
    lines = ["# Benchmarks", "", "Written by `make bench` (`bench/run.py`) from real runs on this machine. " + __doc__.split("\n\n")[1].replace("\n", " "), ""]
    with tempfile.TemporaryDirectory(prefix="sdpgen-bench-") as scratch:
        work = Path(scratch)
        paper = sdpgen.load_model(ROOT / "examples" / "paper_example.toml")
        counts = measure(paper, work / "paper")
        hand_dir = work / "paper" / "hand"
        hand_dir.mkdir(parents=True)
        binary = driver(ROOT / "bench" / "handwritten" / "paper_example_hand.h", ROOT / "bench" / "handwritten" / "paper_example_hand.c", "paper_example_hand", hand_dir)
        trace = work / "paper" / "trace.txt"
        counts["hand"], counts["hand_libm"] = instructions(binary, trace, "paper_example_hand_step", len(trace.read_text().splitlines()))
        online_ratio = counts["online"] / counts["generated"]
        hand_ratio = counts["generated"] / counts["hand"]
        lines += [
            "## Paper example (n = 3, τ = 3): instructions per `NAME_step`",
            "",
            "| controller | instructions/step (no libm) | libm instructions/step |",
            "| --- | ---: | ---: |",
            f"| generated (algebraic solution) | {counts['generated']:.1f} | {counts['generated_libm']:.1f} |",
            f"| online solve (Σ_k by Gaussian elimination) | {counts['online']:.1f} | {counts['online_libm']:.1f} |",
            f"| hand-written (bench/handwritten) | {counts['hand']:.1f} | {counts['hand_libm']:.1f} |",
            "",
            f"- online solve / generated = {online_ratio:.2f} (target ≥ 10): {'met' if online_ratio >= 10 else 'MISSED'}",
            f"- generated / hand-written = {hand_ratio:.2f} (target ≤ 1.25): {'met' if hand_ratio <= 1.25 else 'MISSED'}",
            f"- the hand-written controller, with the same checks, is {counts['online'] / counts['hand']:.2f}× cheaper than the online solve",
            "",
            "Where the generated step's instructions go (callgrind, exclusive, per step):",
            "",
            "| function | instructions/step |",
            "| --- | ---: |",
        ]
        paper_dir = work / "paper" / "generated"
        paper_binary = next(paper_dir.glob("driver_*"))
        lines += [f"| {name} | {cost:.1f} |" for name, cost in breakdown(paper_binary, trace, "paper_example_step", len(trace.read_text().splitlines()))]
        lines += [
            "",
            "At N = 6 Gaussian elimination is cheap (about 1600 instructions), and most of a step is the",
            "bookkeeping the firmware contract requires of both controllers alike: input and numeric fault",
            "checks, the held-gain test, status flags, history shifts; the scaling table below shows from which",
            "N on the ratio passes 10. What was done about the paper-example target: no C library call in the",
            "step (the sample written before it is read, gain sets copied member by member, history shifts",
            "written out) and NAME_gains inline. What the proofs cost: `sdpgen prove` shows every stored value",
            "finite only if the commit tests each SDP value and gain before storing it, in the comparisons",
            "Frama-C EVA reasons with (`x == x && x <= MAX && -x <= MAX`), instead of trusting them when u came",
            "out finite; that commit is the largest function above. The remaining gap to 10x is those checks,",
            "so it is reported as missed rather than met by dropping them.",
            "",
        ]
        by_real = real_types(paper, trace, work / "paper" / "reals")
        fixed_total = sum(by_real["fixed"])
        lines += [
            "## Fixed point against floating point (paper example, host x86-64)",
            "",
            "The same recorded run replayed through the generated step built three ways: `real = \"double\"`,",
            "`\"float\"` and `\"fixed\"` (32-bit Q formats, 64-bit intermediates, atan as a 257-entry table).",
            "On the host every build has a hardware FPU, so this is the fixed-point code's own cost; on a",
            "core without an FPU (Cortex-M0+) the floating-point builds also pay for software floating point,",
            "see docs/firmware.md for sizes there and the Cortex-M section below for instructions per step.",
            "",
            "| real | instructions/step (no libm) | libm instructions/step | total | fixed / this |",
            "| --- | ---: | ---: | ---: | ---: |",
        ]
        for real, (own, libm) in by_real.items():
            lines.append(f"| {real} | {own:.1f} | {libm:.1f} | {own + libm:.1f} | {fixed_total / (own + libm):.2f} |")
        lines.append("")
        lines += target.report_lines(target.measure(work / "target"))
        rows = []
        for total in (4, 8, 16, 32):
            for n, tau in sorted({(total // 2, total - total // 2), (max(1, total // 4), total - max(1, total // 4)), (total - max(1, total // 4), max(1, total // 4))}):
                model = synthetic(n, tau, f"scale_{n}_{tau}")
                result = measure(model, work / f"scale_{n}_{tau}")
                rows.append((total, n, tau, result["generated"], result["online"]))
        lines += [
            "## Scaling in N = n + τ",
            "",
            "Synthetic models: every a_m = c_m tanh(y[k-τ-(m mod 2)]) - e_m and b = 1 + 0.2 atan(u[k-τ-1]).",
            "",
            "| N | n | τ | n·τ | generated | online solve | online / generated |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for total, n, tau, gen, online in rows:
            lines.append(f"| {total} | {n} | {tau} | {n * tau} | {gen:.0f} | {online:.0f} | {online / gen:.1f} |")
        passing = [total for total in sorted({r[0] for r in rows}) if all(r[4] / r[3] >= 10 for r in rows if r[0] >= total)]
        lines += ["", f"- online / generated ≥ 10 for every split from N = {passing[0]} on" if passing else "- online / generated stays below 10 for some split at every N measured"]
        exponent_n = fit_exponent([r[0] for r in rows], [r[3] for r in rows])
        exponent_online = fit_exponent([r[0] for r in rows], [r[4] for r in rows])
        exponent_ntau = fit_exponent([r[1] * r[2] for r in rows], [r[3] for r in rows])
        lines += [
            "",
            f"- fitted growth of generated instructions/step: N^{exponent_n:.2f}; against n·τ: (n·τ)^{exponent_ntau:.2f}",
            f"- fitted growth of the online solve: N^{exponent_online:.2f} (Gaussian elimination is cubic)",
            f"- target: growth no worse than proportional to n·τ, i.e. exponent ≤ 1 against n·τ: "
            f"{exponent_ntau:.2f}, {'met' if exponent_ntau <= 1.0 else 'MISSED'}",
            "",
            "![cost against N](figures/benchmarks.png)",
            "",
        ]
        plt = pyplot()

        figure, axes = plt.subplots(figsize=(7, 4))
        axes.loglog([r[0] for r in rows], [r[3] for r in rows], "o", label="generated")
        axes.loglog([r[0] for r in rows], [r[4] for r in rows], "s", label="online solve")
        axes.set_xlabel("N = n + tau")
        axes.set_ylabel("instructions per step (libm excluded)")
        axes.grid(alpha=0.3, which="both")
        axes.legend()
        axes.set_title("Cost per control step against the model order")
        figure.tight_layout()
        (ROOT / "docs" / "figures").mkdir(parents=True, exist_ok=True)
        figure.savefig(ROOT / "docs" / "figures" / "benchmarks.png", dpi=110)
        plt.close(figure)

        lines += ["## Code generation time (`sdpgen generate`, process start-up included)", "", "| N | n = τ | median wall time | peak memory |", "| ---: | ---: | ---: | ---: |"]
        timings = {}
        for total in (6, 10, 20, 40):
            seconds, memory = codegen_time(total // 2, total - total // 2, work)
            timings[total] = seconds
            lines.append(f"| {total} | {total // 2} | {seconds:.2f} s | {memory:.0f} MiB |")
        growth = fit_exponent(list(timings), list(timings.values()))
        lines += [
            "",
            f"- N = 20: {timings[20]:.2f} s (target ≤ 3 s): {'met' if timings[20] <= 3 else 'MISSED'}; "
            f"N = 40: {timings[40]:.2f} s (target ≤ 30 s): {'met' if timings[40] <= 30 else 'MISSED'}; fitted growth N^{growth:.2f} (polynomial)",
            "",
        ]
        rate = throughput()
        lines += [
            "## Verification throughput",
            "",
            f"Closed-loop samples per second through cffi (paper example, Python plant, median of 3 runs of 20000 samples): "
            f"{rate:,.0f} (target ≥ 10⁴): {'met' if rate >= 1e4 else 'MISSED'}",
            "",
        ]
    lines += identification.report_lines(identification.measure())
    (ROOT / "docs" / "benchmarks.md").write_text("\n".join(lines), encoding="utf-8")
    print("wrote docs/benchmarks.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
