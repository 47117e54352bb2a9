"""The command line under abuse: internal errors, option limits, concurrent writers, figure formats, scan grids."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

import sdpgen
from sdpgen import writer
from sdpgen.errors import OutputError, UsageError
from tests.conftest import EXAMPLES
from tests.helpers.cli import assert_one_line_error, sdpgen as run_sdpgen

# A crash inside a stage, injected in a subprocess: the CLI must call it an internal error.
_CRASHING = textwrap.dedent(
    """
    import sys
    import sdpgen.cli.controller_commands as commands
    def crash(*arguments, **keywords):
        raise ZeroDivisionError("injected")
    commands.generate = crash
    from sdpgen.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def _crash(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _CRASHING, *arguments], capture_output=True, text=True)


def test_an_internal_error_exits_4_in_one_line_without_traceback(tmp_path):
    result = _crash("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(tmp_path))
    assert_one_line_error(result, 4, "sdpgen: internal error: ZeroDivisionError: injected")
    assert list(tmp_path.iterdir()) == []


def test_debug_shows_the_traceback_of_an_internal_error(tmp_path):
    result = _crash("--debug", "generate", str(EXAMPLES / "paper_example.toml"), "-o", str(tmp_path))
    assert result.returncode == 4
    assert "Traceback" in result.stderr and "ZeroDivisionError: injected" in result.stderr


def test_exit_codes_are_documented():
    from sdpgen.cli import codes

    assert (codes.EXIT_OK, codes.EXIT_OUT_OF_TOLERANCE, codes.EXIT_BAD_INPUT, codes.EXIT_BUILD_FAILED, codes.EXIT_INTERNAL_ERROR) == (0, 1, 2, 3, 4)


@pytest.mark.parametrize(
    "options, message",
    [
        (("--runs", "4", "--seed", "-1"), "--seed: expected an integer in 0..4294967295, got -1"),
        (("--runs", "4", "--seed", str(2**64)), "--seed: expected an integer in 0..4294967295, got 18446744073709551616"),
        (("--runs", "100000000"), "--runs: expected an integer in 1..10000, got 100000000"),
        (("--runs", "0"), "--runs: expected an integer in 1..10000, got 0"),
        (("--runs", "4", "--noise", "nan"), "--noise: expected a finite number >= 0, got nan"),
        (("--runs", "4", "--noise", "1e400"), "--noise: expected a finite number >= 0, got inf"),
    ],
)
def test_montecarlo_options_are_validated_like_the_model_file(options, message):
    result = run_sdpgen("montecarlo", str(EXAMPLES / "paper_example.toml"), *options)
    assert_one_line_error(result, 2, message)


@pytest.mark.parametrize("grid", ["y=-1.7e308:1.7e308:3,u=0:1:2", "y=0:1:2,u=-1e308:1.7e308:5"])
def test_scan_refuses_a_grid_with_non_finite_points(grid):
    result = run_sdpgen("scan", str(EXAMPLES / "paper_example.toml"), "--grid", grid)
    assert_one_line_error(result, 2, "--grid: ", "not finite")


@pytest.mark.parametrize(
    "grid, problem",
    [
        ("y=0:1", "y needs START:STOP:COUNT, got '0:1'"),
        ("y=0:1:2", "axis u missing"),
        ("y=0:1:2,u=0:1:2,z=0:1:2", "unknown or repeated axis 'z'"),
        ("y=0:1:2,y=0:1:2", "unknown or repeated axis 'y'"),
        ("y", "'y' is not name=START:STOP:COUNT"),
        ("y=a:1:2,u=0:1:2", "y: START and STOP must be numbers"),
        ("y=0:1:2,u=0:nan:2", "u: START and STOP must be finite"),
        ("y=0:1:x,u=0:1:2", "y: COUNT must be an integer, got 'x'"),
        ("y=0:1:2,u=0:1:1001", "u: COUNT must be in 1..1000, got 1001"),
    ],
)
def test_scan_grid_errors_show_the_whole_expected_form(grid, problem):
    result = run_sdpgen("scan", str(EXAMPLES / "paper_example.toml"), "--grid", grid)
    assert_one_line_error(result, 2, f"--grid: {problem}", "(expected y=START:STOP:COUNT,u=START:STOP:COUNT ", f"got {grid!r})")


def test_scan_api_refuses_non_finite_grid_points():
    from sdpgen.analysis import scan

    spec = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    trace = sdpgen.closed_loop(sdpgen.reference_controller(spec), sdpgen.Plant.from_model(spec))
    with pytest.raises(ValueError, match="grid_y"):
        scan(spec, trace, [float("nan")], [0.0])


_WRITER = textwrap.dedent(
    """
    import sys
    from sdpgen import writer
    from sdpgen.codegen import GeneratedSources
    sources = GeneratedSources("m", "m.h", "/* h */\\n" * 200, "m.c", "/* c */\\n" * 200, "")
    for _ in range(int(sys.argv[2])):
        writer.write_sources(sources, sys.argv[1])
    """
)


def test_concurrent_writers_of_one_folder_neither_fail_nor_leave_files(tmp_path):
    writers = [subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path), "300"], stderr=subprocess.PIPE, text=True) for _ in range(2)]
    errors = [process.communicate()[1] for process in writers]
    assert [process.returncode for process in writers] == [0, 0], errors
    assert sorted(path.name for path in tmp_path.iterdir()) == ["m.c", "m.h"]
    assert (tmp_path / "m.h").read_text() == "/* h */\n" * 200


def test_a_failed_second_rename_restores_both_old_files(tmp_path, monkeypatch):
    from sdpgen.codegen import GeneratedSources

    writer.write_sources(GeneratedSources("m", "m.h", "old h", "m.c", "old c", ""), tmp_path)
    real_replace = writer.os.replace
    calls = []

    def failing_replace(source, target):
        calls.append(target)
        if str(target).endswith("m.c") and len([c for c in calls if str(c).endswith("m.c")]) == 1:
            raise OSError(28, "No space left on device")
        return real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", failing_replace)
    with pytest.raises(OutputError, match="No space left"):
        writer.write_sources(GeneratedSources("m", "m.h", "new h", "m.c", "new c", ""), tmp_path)
    assert (tmp_path / "m.h").read_text() == "old h" and (tmp_path / "m.c").read_text() == "old c"
    assert sorted(path.name for path in tmp_path.iterdir()) == ["m.c", "m.h"]


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".pdf", b"%PDF"), (".svg", b"<?xml")])
def test_a_plot_is_written_in_the_format_its_suffix_names(tmp_path, suffix, magic):
    from sdpgen.analysis import plot_sdps

    spec = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    trace = sdpgen.closed_loop(sdpgen.reference_controller(spec), sdpgen.Plant.from_model(spec))
    path = tmp_path / f"sdps{suffix}"
    plot_sdps(trace, str(path))
    assert path.read_bytes().startswith(magic)


def test_an_unknown_plot_suffix_is_refused_before_anything_is_written(tmp_path):
    from sdpgen.analysis import plot_sdps

    spec = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    trace = sdpgen.closed_loop(sdpgen.reference_controller(spec), sdpgen.Plant.from_model(spec))
    with pytest.raises(OutputError, match=r"out\.jpg: unsupported figure format \(expected \.png, \.pdf or \.svg, got '\.jpg'\)"):
        plot_sdps(trace, str(tmp_path / "out.jpg"))
    assert list(tmp_path.iterdir()) == []
    assert issubclass(UsageError, ValueError)


# Issue 22 item 8: option values are numbers in ASCII digits (float() read "１" as 1).
@pytest.mark.parametrize(
    ("arguments", "fragment"),
    [
        (("linearize", "ventilation_fan.toml", "--at", "y=\uff11"), "--at: not a number (expected an ASCII decimal number"),
        (("linearize", "ventilation_fan.toml", "--at", "y=1_0"), "--at: not a number"),
        (("scan", "paper_example.toml", "--grid", "y=\uff10:1:2,u=0:1:2"), "--grid: y: START and STOP must be numbers"),
        (("scan", "paper_example.toml", "--grid", "y=0:1:\u0663,u=0:1:2"), "--grid: y: COUNT must be an integer"),
        (("montecarlo", "paper_example.toml", "--runs", "2", "--param-spread", "\uff11\uff10%"), "--param-spread: not a number"),
    ],
)
def test_option_numbers_in_other_digits_are_refused(arguments, fragment):
    command, model, *rest = arguments
    result = run_sdpgen(command, str(EXAMPLES / model), *rest)
    assert_one_line_error(result, 2, fragment)


def test_a_long_option_value_is_quoted_short():
    result = run_sdpgen("linearize", str(EXAMPLES / "ventilation_fan.toml"), "--at", "y=" + "9" * 100_000 + "x")
    assert_one_line_error(result, 2, "--at: not a number")
    assert len(result.stderr) < 400
