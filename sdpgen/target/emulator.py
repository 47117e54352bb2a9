"""The PIL image on an emulated core (Unicorn), with an instruction count of every step.

The emulator loads the image's segments, calls the driver's functions with a
stop address in the link register, and counts each executed instruction's
address. Instructions inside ``pil_step`` but outside the driver are
``NAME_step`` and its callees; they are attributed to the controller, libgcc,
libm or libc by the linked image's address ranges.

Two ways of counting give the same result. Per instruction (a code hook):
Unicorn fires no hook for an instruction that an IT block skips, so such
instructions are counted when their IT executes (an IT block cannot be
entered but through its IT, so each of its instructions that fired fewer
times than the IT was skipped the difference). Per translated block (a
block hook, several times faster): every instruction of the block, by the
disassembly, counts, the skipped ones included, as a block ends at every
branch.
"""

from __future__ import annotations

import bisect
import struct
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

from ..errors import BuildError
from .firmware import FLASH_BASE, FLASH_SIZE, LIBRARIES, RAM_BASE, RAM_SIZE, V6M_MISSING_NARROW, V6M_WIDE, Firmware

__all__ = ["Emulator", "StepCount", "count_instructions", "mean_per_step", "non_v6m"]

# Where the called functions return to: a halfword-aligned address past the image, in flash.
_RETURN = FLASH_BASE + FLASH_SIZE - 0x10
# Far more than any step takes: a runaway loop stops the emulator instead of hanging it.
_INSTRUCTION_LIMIT = 50_000_000


@dataclass(frozen=True)
class StepCount:
    """The instructions of one ``NAME_step`` call, callees included."""

    total: int
    by_library: tuple[tuple[str, int], ...]  # (library, instructions) in LIBRARIES order
    it_skipped: int | None  # instructions skipped inside IT blocks (counted in total); None when counted by blocks
    by_function: tuple[tuple[str, int], ...]  # (function, instructions), largest first

    def library(self, name: str) -> int:
        """The instructions executed in library ``name`` (one of LIBRARIES), 0 if none."""
        return dict(self.by_library).get(name, 0)

    def function(self, name: str) -> int:
        """The instructions executed in function ``name``, 0 if none."""
        return dict(self.by_function).get(name, 0)


def mean_per_step(counts: Sequence[StepCount], part: str) -> dict[str, float]:
    """Instructions per step of each library (``part="by_library"``) or function (``"by_function"``),
    averaged over ``counts``, in the order they first appear (empty without counts)."""
    totals: dict[str, float] = {}
    for count in counts:
        for name, value in getattr(count, part):
            totals[name] = totals.get(name, 0) + value
    return {name: value / len(counts) for name, value in totals.items()}


def count_instructions(firmware: Firmware, executed: Counter) -> StepCount:
    """The executed instructions ``executed`` (address -> hook count) with the IT-skipped ones added,
    attributed by library and by function; the driver's own instructions are left out."""
    counts = Counter(executed)
    skipped = 0
    for address, block in firmware.disassembly.it_blocks.items():
        times = executed.get(address, 0)
        if times:
            for inner in block:
                missing = times - executed.get(inner, 0)
                if missing > 0:
                    counts[inner] += missing
                    skipped += missing
    libraries: Counter = Counter()
    functions: Counter = Counter()
    for address, times in counts.items():
        library = firmware.library_of(address)
        if library == "driver":
            continue
        libraries[library] += times
        functions[firmware.function_of(address)] += times
    return _step_count(libraries, functions, skipped)


def _step_count(libraries: Counter, functions: Counter, skipped: int | None) -> StepCount:
    """A :class:`StepCount` from the instructions counted per library and per function."""
    order = [name for name in LIBRARIES if libraries.get(name)] + sorted(set(libraries) - set(LIBRARIES))
    return StepCount(
        total=sum(libraries.values()),
        by_library=tuple((name, libraries[name]) for name in order),
        it_skipped=skipped,
        by_function=tuple(sorted(functions.items(), key=lambda item: (-item[1], item[0]))),
    )


@dataclass(frozen=True)
class _Block:
    """A translated block's instructions, attributed once: every step that runs it adds these, times its runs."""

    addresses: tuple[int, ...]
    libraries: tuple[tuple[str, int], ...]  # (library, instructions), the driver's left out
    functions: tuple[tuple[str, int], ...]
    it_addresses: tuple[int, ...]  # its ITs and the instructions they condition (the IT-skip correction reads them)


def non_v6m(firmware: Firmware, addresses) -> list[tuple[int, str]]:
    """The executed addresses whose instructions ARMv6-M does not have (32-bit Thumb-2 other than
    BL/MRS/MSR/barriers, CBZ/CBNZ, IT), with their mnemonics; [] for a v6-M-clean run."""
    found = []
    for address in sorted(addresses):
        mnemonic, width = firmware.disassembly.instructions.get(address, ("?", 0))
        if (width == 4 and mnemonic not in V6M_WIDE) or mnemonic in V6M_MISSING_NARROW or mnemonic.startswith("it") or width == 0:
            found.append((address, mnemonic))
    return found


class Emulator:
    """One core running one PIL image: call the driver's functions, count the step.

    Parameters
    ----------
    firmware : Firmware
        From :func:`sdpgen.target.build_firmware`.
    per_instruction : bool
        Count with a hook on every instruction (exact, and says how many an IT block
        skipped), or, faster, with a hook on every translated block, whose instructions
        (the disassembly's, between its start and its end) all count, the IT-skipped ones
        included: the same totals, with ``it_skipped`` unknown (None).
    """

    def __init__(self, firmware: Firmware, per_instruction: bool = True):
        import unicorn
        from unicorn import arm_const

        self.firmware = firmware
        core = firmware.core
        mode = unicorn.UC_MODE_THUMB | (unicorn.UC_MODE_MCLASS if core.mclass else 0)
        self._uc = unicorn.Uc(unicorn.UC_ARCH_ARM, mode)
        self._uc.ctl_set_cpu_model(getattr(arm_const, core.unicorn_cpu))
        self._uc.mem_map(FLASH_BASE, FLASH_SIZE, unicorn.UC_PROT_READ | unicorn.UC_PROT_EXEC)
        self._uc.mem_map(RAM_BASE, RAM_SIZE, unicorn.UC_PROT_READ | unicorn.UC_PROT_WRITE)
        for address, data in firmware.segments:
            self._uc.mem_write(address, data)
        self._uc.mem_write(_RETURN, b"\x00\xbf" * 4)  # nop: never executed, the emulator stops there
        self._arm = arm_const
        self._error = unicorn.UcError
        if core.hard_float:
            self._enable_fpu()
        self._executed: Counter = Counter()
        self.per_instruction = per_instruction
        self._blocks: Counter = Counter()
        self._block_parts: dict[tuple[int, int], _Block] = {}
        self._addresses = sorted(firmware.disassembly.instructions)
        self._it_of = {inner: it for it, block in firmware.disassembly.it_blocks.items() for inner in block}
        if per_instruction:
            self._uc.hook_add(unicorn.UC_HOOK_CODE, self._hook)
        else:
            self._uc.hook_add(unicorn.UC_HOOK_BLOCK, self._block_hook)
        self._executed_total: Counter = Counter()  # per instruction: every address executed in any step so far
        self._blocks_total: Counter = Counter()  # per block: every block run in any step so far
        value = {"double": "<d", "float": "<f"}.get(firmware.real)
        width = firmware.symbols["pil_out"][1]
        self._format = value or {2: "<h", 4: "<i", 8: "<q"}[width]
        self._width = struct.calcsize(self._format)

    def _enable_fpu(self) -> None:
        """CP10/CP11 full access in CPACR (and, on the A-profile model, FPEXC.EN) before any VFP instruction."""
        arm = self._arm
        self._uc.reg_write(arm.UC_ARM_REG_C1_C0_2, self._uc.reg_read(arm.UC_ARM_REG_C1_C0_2) | (0xF << 20))
        if not self.firmware.core.mclass:
            self._uc.reg_write(arm.UC_ARM_REG_FPEXC, 0x40000000)

    def _hook(self, uc, address, size, data) -> None:
        self._executed[address] += 1

    def _block_hook(self, uc, address, size, data) -> None:
        self._blocks[(address, size)] += 1

    @property
    def total_executed(self) -> Counter:
        """Every address executed in any step so far (address -> times)."""
        return self._executed_total + self._expand(self._blocks_total)

    def _part(self, key: tuple[int, int]) -> _Block:
        """The instructions of the block ``key`` (start, size), by the disassembly, attributed once."""
        part = self._block_parts.get(key)
        if part is None:
            start, size = key
            first = bisect.bisect_left(self._addresses, start)
            last = bisect.bisect_left(self._addresses, start + size)
            inside = tuple(self._addresses[first:last]) or (start,)
            its = self.firmware.disassembly.it_blocks
            it_addresses = tuple(address for address in inside if address in its or address in self._it_of)
            libraries: Counter = Counter()
            functions: Counter = Counter()
            for address in inside:
                library = self.firmware.library_of(address)
                if library != "driver":
                    libraries[library] += 1
                    functions[self.firmware.function_of(address)] += 1
            part = self._block_parts[key] = _Block(inside, tuple(libraries.items()), tuple(functions.items()), it_addresses)
        return part

    def _expand(self, blocks: Counter) -> Counter:
        """The executed instructions of ``blocks`` (block -> runs): every instruction of a block."""
        executed: Counter = Counter()
        for key, times in blocks.items():
            for address in self._part(key).addresses:
                executed[address] += times
        return executed

    def _count_blocks(self, blocks: Counter) -> StepCount:
        """The step's count straight from its blocks (block -> runs): what :func:`count_instructions`
        gives on their expansion, the instructions an IT skipped included, without expanding them."""
        libraries: Counter = Counter()
        functions: Counter = Counter()
        conditioned: Counter = Counter()  # the runs of each IT and of each instruction it conditions
        for key, times in blocks.items():
            part = self._part(key)
            for name, count in part.libraries:
                libraries[name] += count * times
            for name, count in part.functions:
                functions[name] += count * times
            for address in part.it_addresses:
                conditioned[address] += times
        its = self.firmware.disassembly.it_blocks
        for address, times in list(conditioned.items()):
            for inner in its.get(address, ()):
                missing = times - conditioned.get(inner, 0)  # an IT block split over two blocks
                library = self.firmware.library_of(inner)
                if missing > 0 and library != "driver":
                    libraries[library] += missing
                    functions[self.firmware.function_of(inner)] += missing
        return _step_count(libraries, functions, None)

    def _run(self, function: str) -> None:
        """Run the driver function ``function`` to its return (the hooks count what it executed)."""
        arm = self._arm
        self._executed = Counter()
        self._blocks = Counter()
        self._uc.reg_write(arm.UC_ARM_REG_SP, RAM_BASE + RAM_SIZE)
        self._uc.reg_write(arm.UC_ARM_REG_LR, _RETURN | 1)
        try:
            self._uc.emu_start(self.firmware.symbols[function][0] | 1, _RETURN, count=_INSTRUCTION_LIMIT)
        except self._error as exc:  # a fault of the emulated core: the image is broken for this core
            pc = self._uc.reg_read(arm.UC_ARM_REG_PC)
            raise BuildError(f"{self.firmware.elf}: {function}: the emulated {self.firmware.core.name} stopped at {pc:#x} ({exc})") from None
        if self._uc.reg_read(arm.UC_ARM_REG_PC) & ~1 != _RETURN:
            raise BuildError(f"{self.firmware.elf}: {function} did not return within {_INSTRUCTION_LIMIT} instructions")

    def call(self, function: str) -> Counter:
        """Run the driver function ``function`` to its return; the addresses it executed, counted."""
        self._run(function)
        if not self.per_instruction:
            self._executed = self._expand(self._blocks)
        return self._executed

    def write_inputs(self, values) -> None:
        """Store y, r and the signals (reals, or integers for fixed point) into ``pil_in``."""
        address = self.firmware.symbols["pil_in"][0]
        self._uc.mem_write(address, b"".join(struct.pack(self._format, value) for value in values))

    def read_output(self):
        """``pil_out``: the u the last step returned (a real, or an integer in fixed point)."""
        data = self._uc.mem_read(self.firmware.symbols["pil_out"][0], self._width)
        return struct.unpack(self._format, bytes(data))[0]

    def read_status(self) -> int:
        """``NAME_status`` (through the driver; not counted)."""
        self.call("pil_read_status")
        return struct.unpack("<I", bytes(self._uc.mem_read(self.firmware.symbols["pil_status"][0], 4)))[0]

    def reset(self) -> None:
        """``NAME_init``: zero history."""
        self.call("pil_init")

    def step(self, values) -> tuple[object, StepCount]:
        """One ``NAME_step`` on ``values`` (y, r, signals): u and the step's instruction count."""
        self.write_inputs(values)
        self._run("pil_step")
        if self.per_instruction:
            self._executed_total.update(self._executed)
            count = count_instructions(self.firmware, self._executed)
        else:  # by blocks: attributed block by block, each block once per emulator (the same figures, far faster)
            self._blocks_total.update(self._blocks)
            count = self._count_blocks(self._blocks)
        return self.read_output(), count

    def overwrite_input(self, value) -> None:
        """``state.u[0] = value``: the input actually applied replaces the computed one."""
        self.write_inputs([value])
        self.call("pil_overwrite")
