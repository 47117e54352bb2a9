"""``sdpgen verify --target`` without the extra sdpgen[target] or the cross compiler: one line, exit 2."""

from __future__ import annotations

import sys

import pytest

from sdpgen.cli import EXIT_BAD_INPUT, main
from sdpgen.errors import UsageError
from sdpgen.target import missing_requirements, require_target

from tests.conftest import EXAMPLES


@pytest.mark.parametrize("module, package", [("unicorn", "unicorn"), ("elftools", "pyelftools")])
def test_missing_module_is_one_line_exit_2(monkeypatch, capsys, module, package):
    monkeypatch.setitem(sys.modules, module, None)  # "import module" now raises ImportError
    assert package in missing_requirements()
    code = main(["verify", str(EXAMPLES / "paper_example_float.toml"), "--target", "cortex-m4f"])
    out, err = capsys.readouterr()
    assert code == EXIT_BAD_INPUT and out == ""
    assert err.count("\n") == 1 and err.startswith("sdpgen: error: --target cortex-m4f: needs ")
    assert package in err and "sdpgen[target]" in err and "Traceback" not in err


def test_missing_cross_compiler_is_one_line_exit_2(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing to find
    assert "arm-none-eabi-gcc" in missing_requirements()
    code = main(["verify", str(EXAMPLES / "paper_example_q.toml"), "--target", "cortex-m0plus", "--json"])
    out, err = capsys.readouterr()
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1
    assert "arm-none-eabi-gcc" in err


def test_unknown_core_is_a_usage_error():
    with pytest.raises(UsageError, match=r"--target: unknown core \(expected one of cortex-m0plus, cortex-m4f, cortex-m7, got 'cortex-m3'\)"):
        require_target("cortex-m3")


def test_cli_refuses_an_unknown_core(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["verify", str(EXAMPLES / "paper_example.toml"), "--target", "cortex-a53"])
    assert exit_info.value.code == EXIT_BAD_INPUT
