"""The one table of Cortex-M cores (sdpgen.target.CORES): each label names the FPU gcc is told, and its readers copy nothing."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import sys

import pytest

from sdpgen.target import CORES, Core

from tests.conftest import ROOT


@pytest.mark.parametrize("name", sorted(CORES))
def test_the_label_says_the_fpu_of_the_flags(name):
    core = CORES[name]
    assert core.name == name and "-mthumb" in core.flags
    abi = next(flag.removeprefix("-mfloat-abi=") for flag in core.flags if flag.startswith("-mfloat-abi="))
    fpu = [flag.removeprefix("-mfpu=") for flag in core.flags if flag.startswith("-mfpu=")]
    if core.hard_float:
        assert abi == "hard" and len(fpu) == 1
        named = re.fullmatch(r".* \((\S+), hard float\)", core.label)
        assert named and named.group(1).lower() == fpu[0]  # -mfpu=fpv4-sp-d16: "FPv4-SP-D16"
    else:
        assert abi == "soft" and fpu == [] and core.label.endswith(" (soft float)")
    assert core.v6m == (name == "cortex-m0plus")


def test_the_m4f_is_fpv4_sp_d16():
    assert CORES["cortex-m4f"].label == "Cortex-M4F (FPv4-SP-D16, hard float)"
    assert "-mfpu=fpv4-sp-d16" in CORES["cortex-m4f"].flags


def test_an_entry_names_its_fields():
    core = CORES["cortex-m0plus"]
    with pytest.raises(TypeError):
        Core(core.name, core.label, core.flags, core.unicorn_cpu, True, False, True)  # positional booleans are refused
    assert Core(**dataclasses.asdict(core) | {"flags": core.flags}) == core


def test_the_firmware_report_and_the_step_call_test_read_the_table(monkeypatch):
    spec = importlib.util.spec_from_file_location("firmware_report", ROOT / "examples" / "firmware" / "report.py")
    report = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, report)  # its dataclasses look their module up
    spec.loader.exec_module(report)
    assert report.TARGETS == {CORES[name].label: (list(CORES[name].flags), reals) for name, reals in report.REALS.items()}
    assert set(report.REALS) == set(CORES)
    for path in (ROOT / "examples" / "firmware" / "report.py", ROOT / "tests" / "toolchain" / "test_step_calls.py"):
        assert not re.search(r"-mcpu=|-mfpu=|FPv\d", path.read_text(encoding="utf-8")), path  # no copy of a flag or label
