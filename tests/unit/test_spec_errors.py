"""Every validation case of the model file, one SpecError each.

Each test writes a model file into ``tmp_path`` (the paper example with one
override), loads it with :func:`sdpgen.load_model` and checks that the
message starts with ``FILE: FIELD: `` and names the reason. Every message is
also checked to be a single line.
"""

from __future__ import annotations

import json
import re
import tomllib

import pytest

from sdpgen import SpecError, load_model
from sdpgen.spec import spec_from_mapping

# ---------------------------------------------------------------- helpers

DELETE = object()

# The paper example, each value as raw TOML text. Section "" is the top level.
BASE: dict[str, dict[str, str]] = {
    "": {"format": "1", "name": '"paper_example"'},
    "model": {
        "n": "3",
        "delay": "3",
        "a": '["0.2*y[k-3] - 0.7", "0.3*y[k-4]*u[k-5]", "-1.2*y[k-5] - 0.8"]',
        "b": '"0.1*atan(u[k-4]) + 2.5"',
    },
    "design": {"poles": '[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7, 0.7]'},
    "codegen": {"real": '"double"'},
    "simulation": {"steps": "200", "reference": "[[0, 0.0], [10, 1.0], [70, 2.0], [130, 0.5]]"},
}

A_TEXT = ["0.2*y[k-3] - 0.7", "0.3*y[k-4]*u[k-5]", "-1.2*y[k-5] - 0.8"]


def s(text: str) -> str:
    """A TOML basic string (JSON escaping is valid TOML for these texts)."""
    return json.dumps(text)


def arr(*items: str) -> str:
    """A TOML array of raw TOML item texts."""
    return "[" + ", ".join(items) + "]"


def a_with(index: int, raw: str) -> str:
    """The example's ``a`` array with entry ``index`` replaced by raw TOML text."""
    items = [s(t) for t in A_TEXT]
    items[index] = raw
    return arr(*items)


def render(overrides: dict[str, object] | None = None) -> str:
    """The example as TOML text, with ``{"section.key": raw | DELETE, "section": DELETE}`` applied.

    A key without a dot is a top-level key; a new key is appended to its section.
    """
    sections = {name: dict(keys) for name, keys in BASE.items()}
    for target, raw in (overrides or {}).items():
        if target in sections and target != "":
            if raw is DELETE:
                del sections[target]
                continue
            raise AssertionError("only DELETE may replace a whole section")
        section, _, key = target.rpartition(".")
        table = sections[section]
        if raw is DELETE:
            del table[key]
        else:
            table[key] = raw  # type: ignore[assignment]
    lines: list[str] = []
    for key, raw in sections.pop("").items():
        lines.append(f"{key} = {raw}")
    for name, keys in sections.items():
        lines.append(f"\n[{name}]")
        for key, raw in keys.items():
            lines.append(f"{key} = {raw}")
    return "\n".join(lines) + "\n"


@pytest.fixture
def model_file(tmp_path):
    """Write a model file and return its path (as given to load_model)."""

    def write(content: str | bytes | dict | None = None, name: str = "model.toml"):
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            text = content if isinstance(content, str) else render(content)
            path.write_text(text, encoding="utf-8")
        return path

    return write


def expect_error(path, field: str, reason: str) -> SpecError:
    """load_model(path) must fail with ``PATH: FIELD: ...reason...`` on one line."""
    prefix = f"{path}: {field}: " if field else f"{path}: "
    with pytest.raises(SpecError, match="^" + re.escape(prefix) + ".*" + reason) as info:
        load_model(path)
    message = str(info.value)
    assert "\n" not in message and "\r" not in message, message
    return info.value


def expect_mapping_error(data: dict, field: str, reason: str, source: str = "mem.toml") -> SpecError:
    with pytest.raises(SpecError, match="^" + re.escape(f"{source}: {field}: ") + ".*" + reason) as info:
        spec_from_mapping(data, source)
    assert "\n" not in str(info.value)
    return info.value


def base_mapping() -> dict:
    return tomllib.loads(render())


# ---------------------------------------------------------------- valid files


def test_valid_example_loads(model_file):
    spec = load_model(model_file())
    assert spec.name == "paper_example"
    assert spec.model.n == 3 and spec.model.delay == 3
    assert spec.design.poles == (0.2, 0.2, 0.5 + 0.4j, 0.5 - 0.4j, 0.7, 0.7)
    assert spec.simulation.reference == ((0, 0.0), (10, 1.0), (70, 2.0), (130, 0.5))


def test_pole_strings_ignore_spaces_and_format_is_optional(model_file):
    path = model_file({"format": DELETE, "design.poles": '[0.2, 0.2, " 0.5 + 0.4j ", "0.5 - 0.4j", 0.7, 0.7]'})
    spec = load_model(path)
    assert spec.format == 1
    assert spec.design.poles[2:4] == (0.5 + 0.4j, 0.5 - 0.4j)


def test_plain_numbers_are_expressions(model_file):
    spec = load_model(model_file({"model.a": "[-0.5, 0.1, 0]", "model.b": "2.5"}))
    assert len(spec.model.a) == 3


def test_spec_from_mapping_defaults_when_optional_sections_absent():
    data = base_mapping()
    del data["codegen"], data["simulation"], data["format"]
    spec = spec_from_mapping(data, "mem.toml")
    assert spec.codegen.real == "double"
    assert spec.simulation.steps == 200
    assert spec.simulation.reference == ((0, 0.0), (10, 1.0))
    assert spec.format == 1
    assert spec.source == "mem.toml"


# ---------------------------------------------------------------- phase 1: reading and TOML


def test_missing_file(tmp_path):
    expect_error(tmp_path / "absent.toml", "", "cannot read the model file")


def test_directory_is_unreadable(tmp_path):
    path = tmp_path / "dir.toml"
    path.mkdir()
    expect_error(path, "", "cannot read the model file")


def test_toml_syntax_error(model_file):
    expect_error(model_file(render() + "steps = = 3\n"), "", "TOML syntax error")


def test_toml_duplicate_key(model_file):
    expect_error(model_file('name = "a"\nname = "b"\n'), "", "TOML syntax error")


def test_not_utf8(model_file):
    raw = render().encode("utf-8").replace(b'"paper_example"', b'"paper\xff"')
    expect_error(model_file(raw), "", "not UTF-8")


# ---------------------------------------------------------------- phase 2: keys


@pytest.mark.parametrize(
    "target, field",
    [
        ("colour", "colour"),
        ("model.m", "model.m"),
        ("design.zeros", "design.zeros"),
        ("codegen.int", "codegen.int"),
        ("simulation.dt", "simulation.dt"),
    ],
)
def test_unknown_key(model_file, target, field):
    expect_error(model_file({target: "1"}), field, r"unknown key .*got '" + re.escape(field.rsplit(".", 1)[-1]) + "'")


@pytest.mark.parametrize(
    "target, field",
    [
        ("name", "name"),
        ("model", "model"),
        ("design", "design"),
        ("model.n", "model.n"),
        ("model.delay", "model.delay"),
        ("model.a", "model.a"),
        ("model.b", "model.b"),
        ("design.poles", "design.poles"),
    ],
)
def test_missing(model_file, target, field):
    expect_error(model_file({target: DELETE}), field, "missing")


def test_section_not_a_table(model_file):
    text = render({"model": DELETE}).replace('name = "paper_example"', 'name = "paper_example"\nmodel = 3')
    expect_error(model_file(text), "model", "expected a table, got integer 3")


def test_codegen_not_a_table(model_file):
    text = render({"codegen": DELETE}).replace('name = "paper_example"', 'name = "paper_example"\ncodegen = "float"')
    expect_error(model_file(text), "codegen", "expected a table")


# ---------------------------------------------------------------- phase 2: types


@pytest.mark.parametrize(
    "target, raw, field, reason",
    [
        ("format", "2", "format", r"expected one of 1, got integer 2"),
        ("format", '"1"', "format", r"got string"),
        ("name", "5", "name", r"expected a string"),
        ("model.n", '"3"', "model.n", r"expected an integer >= 1, got string '3'"),
        ("model.n", "0", "model.n", r"expected an integer >= 1, got integer 0"),
        ("model.n", "true", "model.n", r"got boolean True"),
        ("model.n", "3.0", "model.n", r"got float"),
        ("model.delay", "0", "model.delay", r"expected an integer >= 1, got integer 0"),
        ("model.a", '"0.2*y[k-3]"', "model.a", r"expected an array of n = 3 expressions, got string"),
        ("model.a", arr(s("1"), s("2")), "model.a", r"wrong number of a-parameters \(expected n = 3, got 2\)"),
        ("model.a", arr(s("1"), "true", s("2")), "model.a[1]", r"wrong type .*got boolean True"),
        ("model.a", arr(s("1"), s("2"), "[1, 2]"), "model.a[2]", r"wrong type .*got array"),
        ("model.b", "{ x = 1 }", "model.b", r"expected an expression string or a number, got table"),
        ("model.b", "false", "model.b", r"got boolean"),
        ("design.poles", "0.5", "design.poles", r"expected an array of n \+ delay = 6 poles, got float"),
        ("design.poles", '[0.2, 0.2, "half", 0.5, 0.7, 0.7]', "design.poles[2]", r"not a pole .*got string 'half'"),
        ("design.poles", "[0.2, 0.2, true, 0.5, 0.7, 0.7]", "design.poles[2]", r"not a pole .*got boolean"),
        ("codegen.real", '"long double"', "codegen.real", r"expected one of 'double', 'float', 'fixed', got string 'long double'"),
        ("simulation.steps", "0", "simulation.steps", r"expected an integer in 1\.\.\d+, got integer 0"),
        ("simulation.steps", "200.0", "simulation.steps", r"got float 200\.0"),
        ("simulation.steps", "true", "simulation.steps", r"got boolean"),
        ("simulation.steps", "100000000000", "simulation.steps", r"got integer"),
        ("simulation.reference", "[]", "simulation.reference", r"non-empty array of \[sample, value\] pairs"),
        ("simulation.reference", "[0, 1.0]", "simulation.reference[0]", r"\[sample, value\] pair .*got integer 0"),
        ("simulation.reference", "[[0, 0.0, 1.0]]", "simulation.reference[0]", r"\[sample, value\] pair"),
        ("simulation.reference", "[[0, 0.0], [1.5, 1.0]]", "simulation.reference[1]", r"\[sample, value\] pair"),
        ("simulation.reference", "[[0, 0.0], [5, true]]", "simulation.reference[1]", r"\[sample, value\] pair"),
        ("simulation.reference", "[[1, 0.0], [10, 1.0]]", "simulation.reference[0]", r"start at sample 0 \(expected 0, got 1\)"),
        ("simulation.reference", "[[0, 0.0], [10, 1.0], [10, 2.0]]", "simulation.reference[2]", r"strictly increasing \(expected a sample > 10, got 10\)"),
        ("simulation.reference", "[[0, 0.0], [10, 1.0], [5, 2.0]]", "simulation.reference[2]", r"strictly increasing"),
        ("simulation.reference", "[[0, 0.0], [10, nan]]", "simulation.reference[1]", r"not finite .*got nan"),
        ("simulation.reference", "[[0, 0.0], [10, -inf]]", "simulation.reference[1]", r"not finite"),
    ],
)
def test_wrong_type_or_value(model_file, target, raw, field, reason):
    expect_error(model_file({target: raw}), field, reason)


# ---------------------------------------------------------------- phase 2: the name


@pytest.mark.parametrize(
    "name, reason",
    [
        ("3abc", "not a C identifier"),
        ("my-name", "not a C identifier"),
        ("", "not a C identifier"),
        ("abc\n", "not a C identifier"),
        ("int", "is a C keyword"),
        ("_Bool", "is a C keyword"),
        ("math", "stem of a standard C header"),
        ("stdint", "stem of a standard C header"),
        ("float", "is a C keyword"),
        ("_x", "starts with an underscore"),
    ],
)
def test_bad_name(model_file, name, reason):
    error = expect_error(model_file({"name": s(name)}), "name", reason)
    assert repr(name) in str(error)


# ---------------------------------------------------------------- phase 3: expression syntax


@pytest.mark.parametrize(
    "text, reason",
    [
        ("foo(y[k-3])", r"unknown function 'foo'"),
        ("x", r"unknown name 'x'"),
        ("k", r"unknown name 'k'"),
        ("y", r"signal 'y' needs a lag"),
        ("atan", r"function 'atan' used without arguments"),
        ("y[k-3].real", r"unsupported syntax Attribute"),
        ("math.pi", r"unsupported syntax Attribute"),
        ("__import__('os')", r"unknown function '__import__'"),
        ("(lambda: 1)()", r"only plain function names may be called"),
        ("lambda: 1", r"unsupported syntax Lambda"),
        ("'abc'", r"unsupported constant 'abc'"),
        ("True", r"unsupported constant True"),
        ("y[k-3] < 1", r"unsupported syntax Compare"),
        ("y[k-3] if 1 else 2", r"unsupported syntax IfExp"),
        ("atan2(y[k-3], x=1)", r"function 'atan2' takes no keyword arguments"),
        ("atan2(*y)", r"starred arguments"),
        ("y[2]", r"signal index must be k-L"),
        ("y[k-j]", r"signal index must be k-L"),
        ("y[k-1.5]", r"signal index must be k-L"),
        ("y[k-3][1]", r"may be indexed"),
        ("x[k-3]", r"unknown signal 'x': declare measured signals in \[model\] signals \(expected one of y, u, got 'x'\)"),
        ("T[k-2]*0.1", r"unknown signal 'T': declare measured signals in \[model\] signals"),
        ("sin[k-3]", r"may be indexed"),
        ("y[k-3]^2", r"'\^' is not a power: use \*\* for powers"),
        ("2^y[k-3]", r"use \*\* for powers"),
        ("y[k-100000]", r"lag too large"),
        ("2**2**100", r"integer power too large"),
        ("y[k-3]**65", r"integer power too large \(expected \|exponent\| <= 64, got 65\)"),
        ("y[k-3]**-65", r"integer power too large"),
        ("y[k-3]**65.0", r"integer power too large"),
        ("1e400", r"constant is not a finite double"),
        ("1" + "0" * 400, r"constant is not a finite double"),
        ("1e300*1e300", r"constant sub-expression is not a finite double"),
        ("exp(1000)", r"constant sub-expression is not a finite double"),
        ("log(0) + y[k-3]", r"constant sub-expression is not a finite double"),
        ("1/0", r"constant sub-expression is not a finite double"),
        ("atan2(y[k-3])", r"function 'atan2' takes 2 argument\(s\), got 1"),
        ("min(y[k-3])", r"function 'min' takes at least 2 argument\(s\), got 1"),
        ("1j", r"unsupported constant 1j"),
        ("y[k-3] +", r"syntax error"),
        ("y[k-3] = 1", r"syntax error"),
        ("1\x00", r"invalid expression"),
    ],
)
def test_expression_refused(model_file, text, reason):
    error = expect_error(model_file({"model.a": a_with(0, s(text))}), "model.a[0]", reason)
    assert ": model.a[0]: invalid expression " in str(error)


@pytest.mark.parametrize("text", ["", "   "])
def test_empty_expression(model_file, text):
    expect_error(model_file({"model.a": a_with(1, s(text))}), "model.a[1]", "empty expression")


def test_expression_error_in_b_names_b(model_file):
    expect_error(model_file({"model.b": s("foo(u[k-4])")}), "model.b", "unknown function 'foo'")


def test_expression_too_long(model_file):
    text = "+".join(["y[k-3]"] * 1500)
    expect_error(model_file({"model.a": a_with(2, s(text))}), "model.a[2]", "expression too long")


@pytest.mark.parametrize("raw", ["inf", "-inf", "nan"])
def test_non_finite_toml_number_in_a(model_file, raw):
    expect_error(model_file({"model.a": a_with(0, raw)}), "model.a[0]", "constant is not a finite double")


def test_non_finite_toml_number_in_b(model_file):
    expect_error(model_file({"model.b": "nan"}), "model.b", "constant is not a finite double")


# ---------------------------------------------------------------- phase 4: plant explicit


@pytest.mark.parametrize(
    "text, term, lag",
    [
        ("y[k]", "y[k]", "0"),
        ("u[k-0]", "u[k]", "0"),
        ("y[k+1]", "y[k+1]", "-1"),
        ("0.5*u[k+2] + 1", "u[k+2]", "-2"),
    ],
)
def test_plant_not_explicit(model_file, text, term, lag):
    expect_error(
        model_file({"model.a": a_with(2, s(text))}),
        "model.a[2]",
        re.escape(f"term {term} is not a past value") + r".*" + re.escape(f"got L = {lag})"),
    )


def test_plant_not_explicit_in_b(model_file):
    expect_error(model_file({"model.b": s("2 + u[k]")}), "model.b", r"term u\[k\] is not a past value")


# ---------------------------------------------------------------- phase 5: controller causal


def test_y_lag_below_delay(model_file):
    error = expect_error(
        model_file({"model.a": a_with(0, s("0.2*y[k-2] - 0.7"))}),
        "model.a[0]",
        r"term y\[k-2\] .*needs y\[k\+1\]",
    )
    message = str(error)
    assert "delay = 3" in message
    assert "got 2" in message
    assert "predicted outputs" in message


def test_u_lag_below_delay_plus_one(model_file):
    error = expect_error(
        model_file({"model.b": s("0.1*atan(u[k-3]) + 2.5")}),
        "model.b",
        r"term u\[k-3\] .*needs u\[k\]",
    )
    assert "delay + 1 = 4" in str(error) and "got 3" in str(error)


def test_u_lag_well_below_delay(model_file):
    expect_error(model_file({"model.a": a_with(1, s("u[k-1]"))}), "model.a[1]", r"term u\[k-1\] .*needs u\[k\+2\]")


def test_causality_uses_the_file_delay(model_file):
    # With delay = 1 and n = 5, y[k-1] and u[k-2] are fine, u[k-1] is not.
    poles = arr(*["0.5"] * 6)
    ok = {"model.delay": "1", "model.n": "5", "model.a": arr(*[s("y[k-1]")] * 5), "design.poles": poles, "model.b": s("1 + u[k-2]")}
    assert load_model(model_file(ok)).model.delay == 1
    bad = dict(ok, **{"model.b": s("1 + u[k-1]")})
    expect_error(model_file(bad, name="bad.toml"), "model.b", r"term u\[k-1\]")


# ---------------------------------------------------------------- phase 6: poles


@pytest.mark.parametrize(
    "poles, field, reason",
    [
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7]', "design.poles", r"wrong number of poles \(expected n \+ delay = 6, got 5\)"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7, 0.7, 0.1]', "design.poles", r"expected n \+ delay = 6, got 7"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", nan, 0.7]', "design.poles[4]", r"pole is not finite"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7, inf]', "design.poles[5]", r"pole is not finite"),
        ('[0.2, 0.2, "0.5+nanj", "0.5-0.4j", 0.7, 0.7]', "design.poles[2]", r"pole is not finite"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7, 1.0]', "design.poles[5]", r"not strictly inside the unit circle \(expected \|p\| < 1"),
        ('[0.2, -1, "0.5+0.4j", "0.5-0.4j", 0.7, 0.7]', "design.poles[1]", r"not strictly inside the unit circle"),
        ('[0.2, 0.2, "0.9+0.9j", "0.9-0.9j", 0.7, 0.7]', "design.poles[2]", r"not strictly inside the unit circle"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.3j", 0.7, 0.7]', "design.poles[2]", r"complex pole without its conjugate \(expected 0\.5-0\.4j"),
        ('[0.2, 0.2, 0.7, "0.5-0.4j", 0.7, 0.3]', "design.poles[3]", r"complex pole without its conjugate"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", "0.1+0.1j", 0.7]', "design.poles[4]", r"complex pole without its conjugate"),
        ('[0.2, 0.2, "0.5+0.4j", "0.5+0.4j", 0.7, 0.7]', "design.poles[2]", r"complex pole without its conjugate"),
    ],
)
def test_bad_poles(model_file, poles, field, reason):
    expect_error(model_file({"design.poles": poles}), field, reason)


# ---------------------------------------------------------------- phase 7: assignable at start


@pytest.mark.parametrize(
    "raw, got",
    [
        (s("u[k-4]"), "got 0.0"),
        (s("1/u[k-4]"), "got inf"),
        ("0", "got 0.0"),
        (s("0*y[k-3]"), "got 0.0"),
        (s("log(u[k-4])"), "got -inf"),
        (s("sqrt(u[k-4] - 1)"), "got nan"),
    ],
)
def test_not_assignable_at_start(model_file, raw, got):
    expect_error(model_file({"model.b": raw}), "model.b", r"not pole-assignable at start .*" + re.escape(got))


# ---------------------------------------------------------------- validation order


def test_order_type_error_before_pole_count(model_file):
    path = model_file({"simulation.steps": '"many"', "design.poles": "[0.2, 0.2, 0.7]"})
    expect_error(path, "simulation.steps", "wrong value")


def test_order_causality_before_poles(model_file):
    path = model_file({"model.a": a_with(0, s("y[k-2]")), "design.poles": '[0.2, 0.2, "0.5+0.4j", 0.7, 0.7, 0.7]'})
    expect_error(path, "model.a[0]", "predicted outputs")


def test_order_expression_syntax_before_causality(model_file):
    # a[0] is not causal, but a[1] has a syntax error: phase 3 runs over all fields first.
    path = model_file({"model.a": arr(s("y[k-2]"), s("foo(1)"), s("1"))})
    expect_error(path, "model.a[1]", "unknown function 'foo'")


def test_order_type_error_before_expression_syntax(model_file):
    path = model_file({"model.a": a_with(0, s("foo(1)")), "codegen.real": '"quad"'})
    expect_error(path, "codegen.real", "wrong value")


def test_order_explicit_before_causality(model_file):
    path = model_file({"model.a": a_with(0, s("y[k-2]")), "model.b": s("2 + u[k]")})
    expect_error(path, "model.b", "not a past value")


def test_order_poles_before_assignability(model_file):
    path = model_file({"model.b": "0", "design.poles": "[0.2, 0.2, 0.7]"})
    expect_error(path, "design.poles", "wrong number of poles")


def test_order_name_before_model(model_file):
    path = model_file({"name": s("int"), "model": DELETE})
    expect_error(path, "name", "C keyword")


# ---------------------------------------------------------------- messages are one line


def test_all_messages_are_one_line(model_file):
    cases = [
        {"model.n": '"3"'},
        {"name": s("math")},
        {"model.a": a_with(0, s("foo(y[k-3])"))},
        {"model.a": a_with(0, s("y[k-2]"))},
        {"model.b": s("u[k-3] + 1")},
        {"design.poles": "[0.2]"},
        {"model.b": "0"},
        {"simulation.reference": "[[0, 0.0], [10, nan]]"},
    ]
    texts = [render(case) for case in cases] + [render() + "x = = 1\n", 'a = """\nunterminated']
    for index, text in enumerate(texts):
        path = model_file(text, name=f"case{index}.toml")
        with pytest.raises(SpecError) as info:
            load_model(path)
        message = str(info.value)
        assert message.startswith(f"{path}: ")
        assert len(message.splitlines()) == 1 and "\n" not in message, message


# ---------------------------------------------------------------- bugs found (assert the correct behaviour)


@pytest.mark.parametrize(
    "where, field",
    [
        ("a", "model.a[0]"),
        ("b", "model.b"),
        ("reference", "simulation.reference[1]"),
    ],
)
def test_huge_integer_is_refused_not_overflow(where, field):
    # An integer too large for a double must be a SpecError, not OverflowError.
    huge = 10**400
    data = base_mapping()
    if where == "a":
        data["model"]["a"][0] = huge
    elif where == "b":
        data["model"]["b"] = huge
    else:
        data["simulation"]["reference"][1] = [10, huge]
    expect_mapping_error(data, field, "finite")


def test_huge_integer_in_file_is_refused_not_overflow(model_file):
    path = model_file({"model.a": a_with(0, "1" + "0" * 400)})
    with pytest.raises(SpecError, match="^" + re.escape(f"{path}: ")):
        load_model(path)


def test_integer_beyond_python_digit_limit_is_spec_error(model_file):
    # tomllib raises a plain ValueError (int max str digits); load_model must wrap it.
    path = model_file({"simulation.steps": "1" + "0" * 5000})
    with pytest.raises(SpecError, match="^" + re.escape(f"{path}: ")):
        load_model(path)


def test_deeply_nested_toml_is_spec_error(model_file):
    # tomllib recurses per nesting level; load_model must not leak RecursionError.
    path = model_file({"simulation.reference": "[" * 5000 + "]" * 5000})
    with pytest.raises(SpecError, match="^" + re.escape(f"{path}: ")):
        load_model(path)


def test_unknown_key_with_newline_gives_one_line_message(model_file):
    path = model_file({"simulation." + s("st\neps"): "200"})
    with pytest.raises(SpecError, match=r"(?s)^" + re.escape(f"{path}: ") + r".*unknown key") as info:
        load_model(path)
    assert "\n" not in str(info.value), str(info.value)


@pytest.mark.parametrize("text", ["1/y[k-3]", "log(y[k-3])", "sqrt(y[k-3] - 1)"])
def test_a_parameter_not_finite_at_zero_history(tmp_path, text):
    path = tmp_path / "model.toml"
    path.write_text(render({"model.a": a_with(1, s(text))}))
    with pytest.raises(SpecError, match=re.escape(f"{path}: model.a[1]: zero history is not defined")) as info:
        load_model(path)
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------- [codegen] limits and b_min


@pytest.mark.parametrize(
    "key, raw, field, reason",
    [
        ("codegen.u_min", '"low"', "codegen.u_min", "expected a finite number, got string 'low'"),
        ("codegen.u_max", "inf", "codegen.u_max", "expected a finite number, got float inf"),
        ("codegen.u_min", "nan", "codegen.u_min", "expected a finite number"),
        ("codegen.u_max", "true", "codegen.u_max", "expected a finite number, got boolean True"),
        ("codegen.du_max", "0", "codegen.du_max", "expected a finite number > 0, got integer 0"),
        ("codegen.du_max", "-0.5", "codegen.du_max", "expected a finite number > 0"),
        ("codegen.b_min", "-1e-3", "codegen.b_min", "expected a finite number >= 0"),
        ("codegen.b_min", "inf", "codegen.b_min", "expected a finite number >= 0"),
        ("codegen.u_limit", "1.0", "codegen.u_limit", "unknown key"),
    ],
)
def test_codegen_limits_are_validated(model_file, key, raw, field, reason):
    expect_error(model_file({key: raw}), field, reason)


@pytest.mark.parametrize("low, high", [("1.0", "1.0"), ("2", "-2")])
def test_codegen_limits_out_of_order(model_file, low, high):
    expect_error(model_file({"codegen.u_min": low, "codegen.u_max": high}), "codegen.u_max", re.escape("limits out of order (expected u_max > u_min"))


def test_codegen_limits_are_read():
    data = base_mapping()
    data["codegen"] = {"real": "float", "u_min": -2, "u_max": 3.5, "du_max": 0.25, "b_min": 0.01}
    options = spec_from_mapping(data, "mem.toml").codegen
    assert (options.real, options.u_min, options.u_max, options.du_max, options.b_min) == ("float", -2.0, 3.5, 0.25, 0.01)
    defaults = spec_from_mapping(base_mapping(), "mem.toml").codegen
    assert (defaults.u_min, defaults.u_max, defaults.du_max, defaults.b_min) == (None, None, None, 1e-6)
    data["codegen"] = {"u_max": 1.0}  # a one-sided limit is fine
    assert spec_from_mapping(data, "mem.toml").codegen.u_min is None


# ---------------------------------------------------------------- the hardening corpus: bad inputs, one short line each

# (id, overrides of the example, field, reason): every one a one-line SpecError
# naming the field, never a traceback, never the whole bad value.
HARDENING_CORPUS = [
    ("deep signs", {"model.b": s("2 + " + "-" * 3000 + "u[k-4]")}, "model.b", r"nested too deeply \(expected at most 100 levels"),
    ("deep powers", {"model.b": s("2 + u[k-4]" + "**1" * 2000)}, "model.b", r"nested too deeply"),
    ("deep calls", {"model.b": s("2 + " + "sin(" * 150 + "u[k-4]" + ")" * 150)}, "model.b", r"nested too deeply"),
    ("too many parentheses", {"model.b": s("(" * 250 + "2" + ")" * 250)}, "model.b", r"nested too deeply .*got more than 200 parentheses"),
    ("long unknown name", {"model.b": s("2 + " + "q" * 5000)}, "model.b", r"unknown name 'q{20}\.\.\.'"),
    ("table slope overflows", {"model.a": a_with(0, s("table(y[k-3], x=[0, 1e-320], v=[0, 1])"))}, "model.a[0]", r"table slope between x\[0\] and x\[1\] is not a finite double"),
    ("table span overflows", {"model.a": a_with(0, s("table(y[k-3], x=[-1e308, 1e308], v=[0, 1])"))}, "model.a[0]", r"table x span .* is not a finite double"),
    ("table step inverse overflows", {"model.a": a_with(0, s("table(y[k-3], x=[0, 5e-324, 1e-323], v=[1, 1, 1])"))}, "model.a[0]", r"uniform breakpoint step is not a finite double"),
    ("absolute table file", {"model.a": a_with(0, s('table(y[k-3], file="/etc/passwd")'))}, "model.a[0]", r"table file '/etc/passwd': outside the model file's folder"),
    ("table file above the folder", {"model.a": a_with(0, s('table(y[k-3], file="../a.csv")'))}, "model.a[0]", r"table file '../a.csv': outside the model file's folder"),
    ("table file is a folder", {"model.a": a_with(0, s('table(y[k-3], file=".")'))}, "model.a[0]", r"table file '.': not a regular file"),
    ("model name INFINITY", {"name": s("INFINITY")}, "name", r"declared or reserved by the C standard library: math\.h"),
    ("model name EOF", {"name": s("EOF")}, "name", r"C standard library: stdio\.h"),
    ("signal errno", {"model.signals": '["errno"]'}, "model.signals[0]", r"C standard library: errno\.h"),
    ("signal M_PI", {"model.signals": '["M_PI"]'}, "model.signals[0]", r"C standard library: math\.h \(common extension"),
    ("signal INT32_MAX", {"model.signals": '["INT32_MAX"]'}, "model.signals[0]", r"C standard library: stdint\.h"),
    ("long string constant", {"model.b": s("'" + "q" * 5000 + "'")}, "model.b", r"unsupported constant 'q{19}\.\.\."),
]


@pytest.mark.parametrize("overrides, field, reason", [case[1:] for case in HARDENING_CORPUS], ids=[case[0] for case in HARDENING_CORPUS])
def test_hardening_corpus(model_file, overrides, field, reason):
    error = expect_error(model_file(overrides), field, reason)
    assert len(str(error)) < 400, str(error)


# ---------------------------------------------------------------- issue 22 item 8: ASCII digits and names only

# Python reads these as ASCII: float()/complex() take other scripts' digits, ast takes
# NFKC-equivalent letters for the ASCII name (fullwidth y is y).
FULLWIDTH_HALF = "\uff10.\uff15"  # 0.5 in fullwidth digits
ARABIC_INDIC_HALF = "\u0660.\u0665"  # 0.5 in Arabic-Indic digits


@pytest.mark.parametrize("pole", [FULLWIDTH_HALF, ARABIC_INDIC_HALF, f"{FULLWIDTH_HALF}+0.4j"])
def test_a_pole_in_other_digits_is_refused(model_file, pole):
    poles = f'[0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7, {json.dumps(pole)}]'
    expect_error(model_file({"design.poles": poles}), "design.poles[5]", r"not a pole \(expected a number or a complex literal like \"0.5\+0.4j\" in ASCII digits")


@pytest.mark.parametrize(
    "text, character",
    [
        ("0.2*\uff59[k-3] - 0.7", "\uff59"),  # fullwidth y
        ("0.2*y[k-3] - 0.7 + \uff53\uff49\uff4e(1)", "\uff53"),  # fullwidth sin
        ("0.2*y[k-3] - \u2170", "\u2170"),  # roman numeral one: NFKC 'i'
    ],
)
def test_a_name_in_other_letters_is_refused(model_file, text, character):
    error = expect_error(model_file({"model.a": a_with(0, s(text))}), "model.a[0]", "is not ASCII")
    assert f"character {character!r} (U+{ord(character):04X}) is not ASCII" in str(error)


def test_a_table_file_name_may_hold_other_characters(model_file, tmp_path):
    (tmp_path / "\u00e9t\u00e9.csv").write_text("0,1\n1,2\n")
    path = model_file({"model.a": a_with(0, s('0.2*table(y[k-3], file="\u00e9t\u00e9.csv") - 0.7'))})
    assert load_model(path).name == "paper_example"
