"""Cortex-M builds of the generated examples and the size report (``make firmware``).

Cross-compiles each checked-in example with ``arm-none-eabi-gcc -Os`` for
Cortex-M0+ (soft float; float and double), Cortex-M4F (single-precision FPU,
float) and Cortex-M7 (double-precision FPU, double), with ``-fstack-usage``
and ``-fcallgraph-info=su``, and writes ``docs/firmware.md``: per target and
real type the controller's .text/.data/.bss, ``sizeof(NAME_state)``, the
worst stack frame and the worst call path from ``NAME_step``, and the libm
functions it pulls in. Everything in the report comes from these builds.

Usage: ``python examples/firmware/report.py [--output docs/firmware.md]``
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from sdpgen.target import CORES

ROOT = Path(__file__).resolve().parents[2]
CROSS = "arm-none-eabi-gcc"
# The real types built for each core; its label and flags come from sdpgen's one core table.
REALS = {"cortex-m0plus": ("float", "double", "fixed"), "cortex-m4f": ("float",), "cortex-m7": ("double",)}
TARGETS = {CORES[name].label: (list(CORES[name].flags), reals) for name, reals in REALS.items()}  # label: (flags, reals)
FLAGS = ["-std=c99", "-Os", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffunction-sections", "-fdata-sections"]
LIBM = {
    name + suffix
    for name in ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log", "sqrt", "cbrt", "pow", "fabs", "fmin", "fmax")
    for suffix in ("", "f")
}
# Targets of the firmware issue for the paper example, Cortex-M4F float.
M4F_TEXT_LIMIT, STATE_LIMIT, STACK_LIMIT = 1536, 128, 128


@dataclass(frozen=True)
class FirmwareBuild:
    """What one cross-compiled controller object measures."""

    model: str
    target: str
    real: str
    text: int
    data: int
    bss: int
    state_size: int
    worst_frame: tuple[str, int]  # function, bytes
    step_stack: int  # worst call path from NAME_step, controller functions only
    libm: tuple[str, ...]  # math-library functions referenced
    runtime: tuple[str, ...]  # compiler run-time helpers referenced (soft float, 64-bit integer)
    core_text: int  # .text without the real <-> integer conversion functions (fixed point; else = text)
    core_runtime: tuple[str, ...]  # run-time helpers the controller proper references
    rodata: int  # constant data (lookup tables), counted in .text by size(1)
    image: int  # .text + .data of a linked program that runs init and step, minus an empty program's


def run(command: list[str], cwd: Path) -> str:
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: {result.stderr.strip()}")
    return result.stdout


def _call_graph(ci_text: str) -> tuple[dict[str, int], dict[str, list[str]]]:
    frames: dict[str, int] = {}
    edges: dict[str, list[str]] = {}
    for match in re.finditer(r'node: \{ title: "([^"]+)" label: "([^\\"]+)\\n[^"]*?\\n(\d+) bytes', ci_text):
        frames[match.group(1).rsplit(":", 1)[-1]] = int(match.group(3))
    for match in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', ci_text):
        source = match.group(1).rsplit(":", 1)[-1]
        target = match.group(2).rsplit(":", 1)[-1]
        edges.setdefault(source, [])
        if target not in edges[source]:
            edges[source].append(target)
    return frames, edges


def _worst_path(function: str, frames: dict[str, int], edges: dict[str, list[str]]) -> int:
    # The generated code has no recursion, so the call graph is a DAG.
    callees = [callee for callee in edges.get(function, []) if callee in frames]
    return frames.get(function, 0) + max((_worst_path(callee, frames, edges) for callee in callees), default=0)


def cross_compile(header: Path, source: Path, target: str, real: str, workdir: Path) -> FirmwareBuild:
    """Build one generated controller for one target; measure it."""
    flags, _ = TARGETS[target]
    name = source.stem
    workdir.mkdir(parents=True, exist_ok=True)
    shutil.copy(header, workdir / header.name)
    shutil.copy(source, workdir / source.name)
    obj = f"{name}.o"
    run([CROSS, *flags, *FLAGS, "-fstack-usage", "-fcallgraph-info=su", "-c", source.name, "-o", obj], workdir)
    sizes = run(["arm-none-eabi-size", obj], workdir).splitlines()[1].split()
    text, data, bss = (int(value) for value in sizes[:3])
    (workdir / "probe.c").write_text(f'#include "{header.name}"\nchar {name}_state_size[sizeof({name}_state)];\n')
    run([CROSS, *flags, "-std=c99", "-c", "probe.c", "-o", "probe.o"], workdir)
    probe = run(["arm-none-eabi-nm", "-S", "probe.o"], workdir)
    state_size = int(probe.split()[1], 16)
    frames = {}
    for line in (workdir / f"{name}.su").read_text().splitlines():
        location, size, _ = line.split("\t")
        frames[location.rsplit(":", 1)[-1]] = int(size)
    worst = max(frames.items(), key=lambda item: (item[1], item[0]))
    ci_frames, edges = _call_graph((workdir / f"{name}.ci").read_text())
    undefined = run(["arm-none-eabi-nm", "-u", obj], workdir).split()
    symbols = sorted({word for word in undefined if word != "U"})
    conversion = re.compile(r"\.text\..*_(from|to)_real$")
    sections = [line.split() for line in run(["arm-none-eabi-size", "-A", obj], workdir).splitlines()]
    core_text = sum(int(row[1]) for row in sections if len(row) >= 2 and row[0].startswith(".text") and not conversion.match(row[0]))
    core_helpers: set[str] = set()
    current = ""
    for line in run(["arm-none-eabi-objdump", "-r", obj], workdir).splitlines():
        header_match = re.match(r"RELOCATION RECORDS FOR \[(\.text[^\]]*)\]", line)
        if header_match:
            current = header_match.group(1)
        elif current.startswith(".text") and not conversion.match(current) and line.split()[-1:] and line.split()[-1] in symbols:
            core_helpers.add(line.split()[-1])
    return FirmwareBuild(
        model=name,
        target=target,
        real=real,
        text=text,
        data=data,
        bss=bss,
        state_size=state_size,
        worst_frame=worst,
        step_stack=_worst_path(f"{name}_step", ci_frames, edges),
        libm=tuple(symbol for symbol in symbols if symbol in LIBM),
        runtime=tuple(symbol for symbol in symbols if symbol not in LIBM),
        core_text=core_text,
        core_runtime=tuple(sorted(symbol for symbol in core_helpers if symbol not in LIBM)),
        rodata=sum(int(row[1]) for row in sections if len(row) >= 2 and row[0].startswith(".rodata")),
        image=linked_size(header, source, flags, real, workdir),
    )


def linked_size(header: Path, source: Path, flags: list[str], real: str, workdir: Path) -> int:
    """Flash (.text + .data) a program running init and step adds to an empty one, libraries included.

    Linked with newlib-nano and --gc-sections, so it counts what the controller pulls in:
    soft-float or 64-bit integer helpers, libm, the tables; unused conversions are dropped.
    """
    name = source.stem
    value_type = f"{name}_int" if real == "fixed" else f"{name}_real"
    (workdir / "image_main.c").write_text(
        f'#include "{header.name}"\n'
        f"volatile {value_type} io[3];\n"
        f"int main(void)\n{{\n    {name}_state s;\n    {name}_init(&s);\n"
        f"    for (;;) {{\n        io[2] = {name}_step(&s, io[0], io[1]);\n    }}\n}}\n"
    )
    (workdir / "empty_main.c").write_text("volatile int io[3];\nint main(void)\n{\n    for (;;) {\n        io[2] = io[0] + io[1];\n    }\n}\n")
    link = [CROSS, *flags, "-std=c99", "-Os", "-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections", "--specs=nano.specs", "--specs=nosys.specs"]
    run([*link, "image_main.c", source.name, "-lm", "-o", "image.elf"], workdir)
    run([*link, "empty_main.c", "-o", "empty.elf"], workdir)

    def flash(elf: str) -> int:
        text, data = run(["arm-none-eabi-size", elf], workdir).splitlines()[1].split()[:2]
        return int(text) + int(data)

    return flash("image.elf") - flash("empty.elf")


def generated_sources(model_file: Path, real: str, folder: Path) -> tuple[Path, Path]:
    """Generate a model's C for one real type into ``folder`` with the sdpgen CLI."""
    folder.mkdir(parents=True, exist_ok=True)
    run([sys.executable, "-m", "sdpgen.cli", "generate", str(model_file), "-o", str(folder), "--real", real], ROOT)
    name = next(folder.glob("*.c")).stem
    return folder / f"{name}.h", folder / f"{name}.c"


def build_all(workdir: Path, models: list[Path]) -> list[FirmwareBuild]:
    builds = []
    for model_file in models:
        for target, (_, reals) in TARGETS.items():
            for real in reals:
                folder = workdir / model_file.stem / real
                header, source = generated_sources(model_file, real, folder / "src")
                builds.append(cross_compile(header, source, target, real, folder / re.sub(r"\W+", "_", target)))
    return builds


def compiler_version() -> str:
    return run([CROSS, "--version"], ROOT).splitlines()[0]


def render(builds: list[FirmwareBuild]) -> str:
    lines = [
        "# Firmware builds",
        "",
        "Written by `make firmware` (`examples/firmware/report.py`) from real builds of the",
        f"checked-in example models with `{compiler_version()}`, flags `{' '.join(FLAGS)}`.",
        "Sizes are of the controller object alone (libm and the compiler's soft-float",
        "run-time excluded); stack figures are `-fstack-usage` frames, and the worst",
        "call path from `NAME_step` through the controller's own functions",
        "(`-fcallgraph-info=su`; library callees not included). No heap is used anywhere.",
        "",
        "| model | target | real | .text | .data | .bss | sizeof(state) | worst frame | stack from step | libm | soft-float helpers |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | --- | ---: | --- | --- |",
    ]
    for build in builds:
        lines.append(
            f"| {build.model} | {build.target} | {build.real} | {build.text} B | {build.data} B | {build.bss} B | "
            f"{build.state_size} B | {build.worst_frame[0]}: {build.worst_frame[1]} B | {build.step_stack} B | "
            f"{', '.join(build.libm) or 'none'} | {len(build.runtime)} |"
        )
    lines += [
        "",
        "## Fixed point on a core without an FPU (Cortex-M0+)",
        "",
        "`real = \"fixed\"` (32-bit Q formats, 64-bit intermediates) against the soft-float builds of the",
        "same model. *controller code* is its .text without the real <-> integer conversion functions (host-side",
        "helpers a firmware does not call); *linked image* is the flash a program running `NAME_init` and",
        "`NAME_step` adds to an empty program (newlib-nano, `--gc-sections`), libgcc and libm included:",
        "what the controller really costs in flash.",
        "",
        "| model | real | controller code (.text) | tables (.rodata) | run-time helpers it calls | libm | linked image | image / fixed |",
        "| --- | --- | ---: | ---: | --- | --- | ---: | ---: |",
    ]
    for model in sorted({build.model for build in builds}):
        m0 = {build.real: build for build in builds if build.model == model and build.target.startswith("Cortex-M0+")}
        if "fixed" not in m0:
            continue
        for real in ("fixed", "float", "double"):
            build = m0[real]
            lines.append(
                f"| {model} | {real} | {build.core_text} B | {build.rodata} B | {', '.join(build.core_runtime) or 'none'} | {', '.join(build.libm) or 'none'} | "
                f"{build.image} B | {build.image / m0['fixed'].image:.2f} |"
            )
    lines += ["", "## Targets (paper example, Cortex-M4F, float)", ""]
    for build in builds:
        if build.model.startswith("paper_example") and build.target.startswith("Cortex-M4F") and build.real == "float":
            checks = [
                (".text", build.text, M4F_TEXT_LIMIT),
                ("sizeof(state)", build.state_size, STATE_LIMIT),
                ("stack from NAME_step", build.step_stack, STACK_LIMIT),
            ]
            for label, value, limit in checks:
                verdict = "met" if value <= limit else "MISSED"
                lines.append(f"- {build.model} {label}: {value} B (target ≤ {limit} B): {verdict}")
            lines.append(f"- heap: none (no allocation in the generated code); .data + .bss = {build.data + build.bss} B")
            break
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "docs" / "firmware.md")
    arguments = parser.parse_args(argv)
    models = [ROOT / "examples" / name for name in ("paper_example.toml", "paper_deadbeat.toml")]
    with tempfile.TemporaryDirectory(prefix="sdpgen-firmware-") as scratch:
        builds = build_all(Path(scratch), models)
    arguments.output.parent.mkdir(parents=True, exist_ok=True)
    arguments.output.write_text(render(builds), encoding="utf-8")
    print(f"wrote {arguments.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
