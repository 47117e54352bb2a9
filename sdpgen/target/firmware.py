"""Cross-compiled firmware images of a generated controller, for the emulated Cortex-M cores.

Each image is the controller's C and a tiny driver (the state, the inputs and
the output as globals in RAM) linked with ``arm-none-eabi-gcc --specs=nano.specs
-Wl,--gc-sections`` against newlib-nano, libm and libgcc, code at 0 and data at
0x20000000. The linker map says which object or archive every input section
came from, so each executed address can be put down to the controller, libgcc,
libm or libc. Everything is built in the caller's build directory.
"""

from __future__ import annotations

import bisect
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..codegen import environment
from ..compile import run_tool

__all__ = [
    "CROSS_COMPILER", "CORES", "Core", "Firmware", "Disassembly", "build_firmware", "flash_size", "LIBRARIES",
    "OPTIMIZATIONS", "V6M_WIDE", "cross_compiler_version", "driver_source", "write_build_sources",
]

CROSS_COMPILER = "arm-none-eabi-gcc"
OPTIMIZATIONS = ("-Os", "-O2")
#: Where an executed instruction is counted: the generated controller, the compiler's run-time
#: library (soft float, 64-bit integer helpers), the maths library, the C library; "driver" is
#: the PIL driver's own code (never counted inside a step).
LIBRARIES = ("controller", "libgcc", "libm", "libc")
FLASH_BASE, FLASH_SIZE = 0x00000000, 0x00100000
RAM_BASE, RAM_SIZE = 0x20000000, 0x00040000
#: The only 32-bit encodings ARMv6-M has (everything else of Thumb-2 is ARMv7-M and later).
V6M_WIDE = frozenset({"bl", "mrs", "msr", "dmb", "dsb", "isb"})
#: 16-bit Thumb-2 instructions that ARMv6-M lacks.
V6M_MISSING_NARROW = frozenset({"cbz", "cbnz"})

_LINKER_SCRIPT = """\
/* sdpgen PIL image: code and constants at 0, data and stack in RAM; loaded by the emulator
 * as linked (no copy at reset, no start-up code: the emulator calls the driver's functions). */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x%08X, LENGTH = 0x%X
  RAM (rwx)  : ORIGIN = 0x%08X, LENGTH = 0x%X
}
ENTRY(main)
SECTIONS
{
  .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  .data : { *(.data*) . = ALIGN(4); } > RAM
  .bss (NOLOAD) : { *(.bss*) *(COMMON) . = ALIGN(4); } > RAM
  end = .; _end = .; __end__ = .;
  __stack = ORIGIN(RAM) + LENGTH(RAM);
}
""" % (FLASH_BASE, FLASH_SIZE, RAM_BASE, RAM_SIZE)


@dataclass(frozen=True, kw_only=True)
class Core:
    """One emulated core: how to compile for it and which Unicorn model runs it.

    The one table of the cores (:data:`CORES`): the command line's ``--target``
    choices, the PIL runs, ``make bench``, ``make firmware`` and the tests all
    read it. Fields by keyword only, so an entry says what each flag means.
    """

    name: str  # the --target name
    label: str  # for reports: the core and its FPU as gcc's -mfpu names it
    flags: tuple[str, ...]  # arm-none-eabi-gcc flags
    unicorn_cpu: str  # the unicorn.arm_const UC_CPU_ARM_* model
    mclass: bool  # M-profile model (False: a generic A-profile model run in Thumb state)
    hard_float: bool  # an FPU to enable before running
    v6m: bool  # ARMv6-M: executed instructions must be v6-M encodings


CORES: dict[str, Core] = {
    core.name: core
    for core in (
        Core(
            name="cortex-m0plus", label="Cortex-M0+ (soft float)", flags=("-mcpu=cortex-m0plus", "-mthumb", "-mfloat-abi=soft"),
            unicorn_cpu="UC_CPU_ARM_CORTEX_M0", mclass=True, hard_float=False, v6m=True,
        ),
        Core(
            name="cortex-m4f", label="Cortex-M4F (FPv4-SP-D16, hard float)",
            flags=("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"),
            unicorn_cpu="UC_CPU_ARM_CORTEX_M4", mclass=True, hard_float=True, v6m=False,
        ),
        # Unicorn's Cortex-M7 model lacks double-precision VFP: the image runs on the generic
        # ARMv8 model in Thumb state, which executes the same Thumb-2 and VFPv5 encodings.
        Core(
            name="cortex-m7", label="Cortex-M7 (FPv5-D16, hard float)",
            flags=("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"),
            unicorn_cpu="UC_CPU_ARM_MAX", mclass=False, hard_float=True, v6m=False,
        ),
    )
}


#: The PIL driver's functions (the emulator calls them by name).
DRIVER_FUNCTIONS = ("pil_init", "pil_init_at", "pil_step", "pil_track", "pil_read_status", "pil_overwrite")


def driver_source(name: str, real: str, signals: int) -> str:
    """The PIL driver's C (``templates/pil_driver.c.j2``) for a controller ``name`` of ``real`` type with
    ``signals`` measured signals: the state and the samples as globals, one function per thing the host does.

    ``pil_in`` holds y (or y0), r (or u0), the signals, then the applied u of a track."""
    return environment().get_template("pil_driver.c.j2").render(
        name=name,
        value_type=f"{name}_int" if real == "fixed" else f"{name}_real",
        in_size=3 + signals,
        inputs=", ".join(f"pil_in[{index}]" for index in range(2 + signals)),
        applied=2 + signals,
    )


def write_build_sources(workdir: Path, name: str, header: str, source: str, real: str, signals: int) -> None:
    """The controller's NAME.h/NAME.c and the PIL driver, written into the build directory ``workdir``."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / f"{name}.h").write_text(header, encoding="utf-8")
    (workdir / f"{name}.c").write_text(source, encoding="utf-8")
    (workdir / "pil_driver.c").write_text(driver_source(name, real, signals), encoding="utf-8")


@dataclass(frozen=True)
class Disassembly:
    """The image's instructions: address -> (mnemonic, width in bytes), and the IT blocks."""

    instructions: dict[int, tuple[str, int]]
    it_blocks: dict[int, tuple[int, ...]]  # address of an IT -> addresses of the instructions it conditions


@dataclass(frozen=True)
class Firmware:
    """A linked PIL image and what the emulator needs to know about it."""

    core: Core
    optimization: str
    name: str  # the model name
    real: str
    signals: int
    elf: Path
    symbols: dict[str, tuple[int, int]]  # function and object symbols: name -> (address, size)
    regions: tuple[tuple[int, int, str], ...]  # (start, end, library) of every linked input section, sorted
    functions: tuple[tuple[int, int, str], ...]  # (start, end, name) of every function, sorted
    disassembly: Disassembly = field(repr=False)
    segments: tuple[tuple[int, bytes], ...] = field(repr=False)  # (address, bytes) to load

    def library_of(self, address: int) -> str:
        """Which of :data:`LIBRARIES` (or "driver", or "other") the code at ``address`` belongs to."""
        index = bisect.bisect_right(self.regions, (address, float("inf"), "")) - 1
        if index >= 0 and self.regions[index][0] <= address < self.regions[index][1]:
            return self.regions[index][2]
        return "other"

    def function_of(self, address: int) -> str:
        """The function symbol whose range holds ``address`` ("?" if none)."""
        index = bisect.bisect_right(self.functions, (address, float("inf"), "")) - 1
        if index >= 0 and self.functions[index][0] <= address < self.functions[index][1]:
            return self.functions[index][2]
        return "?"


def cross_compiler_version() -> str:
    """The first line of ``arm-none-eabi-gcc --version``."""
    return run_tool([CROSS_COMPILER, "--version"], Path.cwd()).stdout.splitlines()[0]


def _tool(suffix: str) -> str:
    """The binutils program of the cross toolchain (``arm-none-eabi-objdump``...)."""
    path = shutil.which(CROSS_COMPILER)
    sibling = Path(path).with_name(f"arm-none-eabi-{suffix}") if path else None
    return str(sibling) if sibling and sibling.exists() else f"arm-none-eabi-{suffix}"


def _library(origin: str, controller_objects: set[str]) -> str:
    """Classify a map-file input: ``libgcc.a(_muldi3.o)``, ``libm.a(...)``, ``libc_nano.a(...)``, an object."""
    archive = re.match(r"(?:.*/)?([^/()]+)\.a\(", origin)
    if archive:
        base = archive.group(1)
        if base.startswith("libgcc"):
            return "libgcc"
        if base.startswith("libm"):
            return "libm"
        if base.startswith(("libc", "libg", "libnosys")):
            return "libc"
        return "other"
    stem = Path(origin).name
    if stem in controller_objects:
        return "controller"
    return "driver" if stem == "pil_driver.o" else "other"


def map_regions(map_text: str, controller_objects: set[str]) -> tuple[tuple[int, int, str], ...]:
    """(start, end, library) of every non-empty code input section of a GNU ld map file."""
    regions = []
    body = map_text.split("Linker script and memory map", 1)[-1]
    pattern = re.compile(r"^ (\.text\S*|\.rodata\S*)\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S.*)$", re.M)
    for match in pattern.finditer(body):
        start, size = int(match.group(2), 16), int(match.group(3), 16)
        if size:
            regions.append((start, start + size, _library(match.group(4).strip(), controller_objects)))
    return tuple(sorted(regions))


def disassemble(elf: Path, workdir: Path) -> Disassembly:
    """Every instruction of the image's code (objdump), and which instructions each IT conditions."""
    text = run_tool([_tool("objdump"), "-d", "--no-show-raw-insn", elf.name], workdir).stdout
    raw = run_tool([_tool("objdump"), "-d", elf.name], workdir).stdout
    widths = {}
    for match in re.finditer(r"^\s*([0-9a-f]+):\t([0-9a-f]{4})(?: ([0-9a-f]{4}))?\s*\t", raw, re.M):
        widths[int(match.group(1), 16)] = 4 if match.group(3) else 2
    ordered: list[tuple[int, str]] = []
    for match in re.finditer(r"^\s*([0-9a-f]+):\t(\S+)", text, re.M):
        address = int(match.group(1), 16)
        if address in widths:
            ordered.append((address, match.group(2).split(".")[0].lower()))
    instructions = {address: (mnemonic, widths[address]) for address, mnemonic in ordered}
    it_blocks = {}
    for index, (address, mnemonic) in enumerate(ordered):
        if re.fullmatch(r"it[te]{0,3}", mnemonic):
            it_blocks[address] = tuple(entry[0] for entry in ordered[index + 1: index + len(mnemonic)])
    return Disassembly(instructions, it_blocks)


def _elf_contents(elf: Path) -> tuple[dict[str, tuple[int, int]], tuple[tuple[int, int, str], ...], tuple[tuple[int, bytes], ...]]:
    from elftools.elf.elffile import ELFFile

    with open(elf, "rb") as stream:
        image = ELFFile(stream)
        symbols: dict[str, tuple[int, int]] = {}
        functions = []
        for symbol in image.get_section_by_name(".symtab").iter_symbols():
            kind = symbol["st_info"]["type"]
            if kind in ("STT_FUNC", "STT_OBJECT") and symbol.name:
                address = symbol["st_value"] & ~1 if kind == "STT_FUNC" else symbol["st_value"]
                symbols.setdefault(symbol.name, (address, symbol["st_size"]))
                if kind == "STT_FUNC":
                    functions.append((address, address + symbol["st_size"], symbol.name))
        # a function the assembler gave no size (some of libgcc's) ends where the next one starts
        functions.sort()
        functions = [
            (start, end if end > start else (functions[index + 1][0] if index + 1 < len(functions) else start), name)
            for index, (start, end, name) in enumerate(functions)
        ]
        segments = tuple(
            (segment["p_vaddr"], segment.data()) for segment in image.iter_segments()
            if segment["p_type"] == "PT_LOAD" and segment["p_filesz"]
        )
    return symbols, tuple(entry for entry in functions if entry[1] > entry[0]), segments


def _link_flags(core: Core, optimization: str) -> list[str]:
    return [
        *core.flags, "-std=c99", optimization, "-ffunction-sections", "-fdata-sections",
        "--specs=nano.specs", "-nostartfiles", "-Wl,--gc-sections", "-T", "pil.ld",
    ]


def build_firmware(header: str, source: str, name: str, real: str, signals: int, core: Core, optimization: str,
                   workdir: Path) -> Firmware:
    """Compile and link the PIL image of one generated controller in ``workdir``.

    Parameters
    ----------
    header, source : str
        The generated ``NAME.h`` and ``NAME.c``.
    name, real : str
        The model name and its real type ("double", "float", "fixed").
    signals : int
        How many measured signals ``NAME_step`` takes after y and r.
    core : Core
        One of :data:`CORES`.
    optimization : {"-Os", "-O2"}
    workdir : pathlib.Path
        The build directory (made if missing).

    Raises
    ------
    BuildError
        If the cross compiler fails.
    """
    write_build_sources(workdir, name, header, source, real, signals)
    (workdir / "pil.ld").write_text(_LINKER_SCRIPT, encoding="utf-8")
    flags = _link_flags(core, optimization)
    for stem in (name, "pil_driver"):
        run_tool([CROSS_COMPILER, *flags, "-Wall", "-Wextra", "-c", f"{stem}.c", "-o", f"{stem}.o"], workdir)
    # the driver's functions are the roots the emulator calls (-O2 inlines them into main)
    roots = [f"-Wl,--undefined={function}" for function in DRIVER_FUNCTIONS]
    run_tool([CROSS_COMPILER, *flags, *roots, f"{name}.o", "pil_driver.o", "-lm", "-Wl,-Map=pil.map", "-o", "pil.elf"], workdir)
    symbols, functions, segments = _elf_contents(workdir / "pil.elf")
    regions = map_regions((workdir / "pil.map").read_text(encoding="utf-8"), {f"{name}.o"})
    return Firmware(
        core=core, optimization=optimization, name=name, real=real, signals=signals, elf=workdir / "pil.elf",
        symbols=symbols, regions=regions, functions=functions, disassembly=disassemble(workdir / "pil.elf", workdir),
        segments=segments,
    )


def flash_size(header: str, source: str, name: str, real: str, signals: int, core: Core, optimization: str,
               workdir: Path) -> int:
    """Flash (code, constants and initialised data) of a firmware that calls only ``NAME_init`` and
    ``NAME_step``, linked with newlib-nano and --gc-sections, libraries included (no start-up code)."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / f"{name}.h").write_text(header, encoding="utf-8")
    (workdir / f"{name}.c").write_text(source, encoding="utf-8")
    (workdir / "pil.ld").write_text(_LINKER_SCRIPT, encoding="utf-8")
    value = f"{name}_int" if real == "fixed" else f"{name}_real"
    arguments = ", ".join(f"io[{index}]" for index in range(2 + signals))
    (workdir / "flash_main.c").write_text(
        f'#include "{name}.h"\nvolatile {value} io[{3 + signals}];\nint main(void);\n'
        f"int main(void)\n{{\n    {name}_state s;\n    {name}_init(&s);\n"
        f"    for (;;) {{\n        io[{2 + signals}] = {name}_step(&s, {arguments});\n    }}\n}}\n",
        encoding="utf-8",
    )
    flags = _link_flags(core, optimization)
    run_tool([CROSS_COMPILER, *flags, "flash_main.c", f"{name}.c", "-lm", "-o", "flash.elf"], workdir)
    text, data = run_tool([_tool("size"), "flash.elf"], workdir).stdout.splitlines()[1].split()[:2]
    return int(text) + int(data)
