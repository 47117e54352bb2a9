"""The algebraic solution: the shared note's identity, a direct solve of Sigma_k, the paper's equations."""

from __future__ import annotations

import random

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from sdpgen.design import characteristic_polynomial, pole_assignment, sigma_system
from sdpgen.design import shift, signal_symbol


def evaluate_solution(solution, values=None):
    """Evaluate the ordered assignments; returns {symbol: value}."""
    values = dict(values or {})
    for assignment in solution.assignments:
        values[assignment.target] = assignment.value.xreplace(values)
    return values


def random_problem(n, tau, rng, exact=False):
    def number():
        if exact:
            return sp.Rational(rng.randint(-90, 90), rng.randint(1, 30))
        return sp.Float(rng.uniform(-2, 2))

    a = {(m, s): number() for m in range(1, n + 1) for s in range(1, tau + 1)}
    b = {}
    for s in range(1, tau + 1):
        value = number()
        while value == 0:
            value = number()
        b[s] = value
    d = [number() for _ in range(n + tau)]
    return a, b, d


def identity_residuals(n, tau, a, b, d):
    """The shared note's check: for l = 0..N,
    sum_{j=0}^{tau-1} gbar_j a_{l-j}(tau-j) + fbar_{l-tau} = 1 + d_1 + ... + d_l - [l >= tau] D(1)."""
    solution = pole_assignment(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
    values = evaluate_solution(solution)
    gbar = [sp.Integer(1)] + [values[g] for g in solution.gbar]
    fbar = [values[f] for f in solution.fbar]

    def a_of(m, s):
        if m == 0:
            return 1
        if m < 0 or m > n:
            return 0
        return a[(m, s)]

    dc = 1 + sum(d)
    residuals = []
    for l in range(n + tau + 1):
        left = sum(gbar[j] * a_of(l - j, tau - j) for j in range(tau))
        if 0 <= l - tau <= n - 1:
            left += fbar[l - tau]
        right = 1 + sum(d[:l]) - (dc if l >= tau else 0)
        residuals.append(left - right)
    return residuals


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 6), tau=st.integers(1, 6), seed=st.integers(0, 2**32 - 1))
def test_identity_of_the_note_holds_exactly_for_random_problems(n, tau, seed):
    a, b, d = random_problem(n, tau, random.Random(seed), exact=True)
    assert identity_residuals(n, tau, a, b, d) == [0] * (n + tau + 1)


def test_identity_fails_for_a_wrong_solution():
    # The check can fail: perturb one gain and the identity breaks.
    n, tau = 2, 3
    a, b, d = random_problem(n, tau, random.Random(7), exact=True)
    solution = pole_assignment(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
    values = evaluate_solution(solution)
    values[solution.fbar[0]] += 1
    fbar0 = values[solution.fbar[0]]
    gbar = [1] + [values[g] for g in solution.gbar]
    l = tau  # the row where fbar_0 enters
    left = sum(gbar[j] * (1 if l - j == 0 else (a[(l - j, tau - j)] if 1 <= l - j <= n else 0)) for j in range(tau)) + fbar0
    assert left - (1 + sum(d[:l]) - (1 + sum(d))) != 0


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("tau", [1, 2, 3, 4, 5])
def test_recursion_agrees_with_sympy_solving_sigma(n, tau):
    a, b, d = random_problem(n, tau, random.Random(1000 * n + tau), exact=True)
    sigma, beta = sigma_system(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
    v = sigma.LUsolve(beta)
    solution = pole_assignment(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
    values = evaluate_solution(solution)
    f = [values[symbol] / b[tau] for symbol in solution.fbar]
    gbar = [values[symbol] for symbol in solution.gbar]
    k_i = solution.dc_gain / solution.divisor
    assert list(v) == f + gbar + [k_i]
    # b*g scaling (eq. 12) and the divisor
    for i, symbol in enumerate(solution.bg, start=1):
        assert values[symbol] == b[tau - i] * gbar[i - 1]
    assert solution.divisor == b[tau]


def test_sigma_is_singular_exactly_when_b_is_zero():
    # Theorem 1: solvable iff b_tau{chi_{k+tau}} != 0.
    n, tau = 3, 3
    a, b, d = random_problem(n, tau, random.Random(3), exact=True)
    sigma, _ = sigma_system(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
    assert sigma.det() != 0
    b[tau] = sp.Integer(0)
    sigma, _ = sigma_system(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
    assert sigma.det() == 0


def test_symbolic_sigma_solution_for_small_orders():
    # Fully symbolic SDP values: recursion equals Sigma^-1 beta identically.
    for n, tau in [(1, 1), (2, 1), (1, 2), (2, 2), (1, 3)]:
        a = {(m, s): sp.Symbol(f"a{m}_{s}") for m in range(1, n + 1) for s in range(1, tau + 1)}
        b = {s: sp.Symbol(f"b{s}") for s in range(1, tau + 1)}
        d = sp.symbols(f"d1:{n + tau + 1}")
        sigma, beta = sigma_system(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
        v = sigma.LUsolve(beta)
        solution = pole_assignment(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], d)
        values = evaluate_solution(solution)
        ours = [values[f] / b[tau] for f in solution.fbar] + [values[g] for g in solution.gbar]
        ours.append(solution.dc_gain / b[tau])
        for mine, theirs in zip(ours, v):
            assert sp.simplify(mine - theirs) == 0


# ---------------------------------------------------------------- the paper's example, eqs. (16), (17), (19)

N, TAU = 3, 3
D = sp.symbols("d1:7")
A = {(m, s): sp.Symbol(f"a{m}({s})") for m in range(1, 4) for s in range(1, 4)}
B = {s: sp.Symbol(f"b3({s})") for s in range(1, 4)}
G1, G2 = sp.symbols("gbar1 gbar2")


def paper_eq16(a, b):
    """Eqs. (16)-(17) as written cleanly in the shared note, gbar kept as symbols."""
    return {
        "gbar1": -a(1, 3) + 1 + D[0],
        "gbar2": -a(2, 3) - a(1, 2) * G1 + 1 + D[0] + D[1],
        "f0": (-a(1, 1) * G2 - a(2, 2) * G1 - a(3, 3) - D[3] - D[4] - D[5]) / b(3),
        "f1": (-a(2, 1) * G2 - a(3, 2) * G1 - D[4] - D[5]) / b(3),
        "f2": (-a(3, 1) * G2 - D[5]) / b(3),
        "kI": (1 + sum(D)) / b(3),
        "g1": b(2) / b(3) * G1,
        "g2": b(1) / b(3) * G2,
    }


def ours(a, b):
    solution = pole_assignment(N, TAU, a, b, D)
    by_name = {assignment.target.name: assignment.value for assignment in solution.assignments}
    # fbar recursion written out, gbar kept as symbols
    fbar2 = by_name["fbar2"]
    fbar1 = by_name["fbar1"].subs(sp.Symbol("fbar2", real=True), fbar2)
    fbar0 = by_name["fbar0"].subs(sp.Symbol("fbar1", real=True), fbar1)
    rename = {sp.Symbol("gbar1", real=True): G1, sp.Symbol("gbar2", real=True): G2}
    result = {
        "gbar1": by_name["gbar1"],
        "gbar2": by_name["gbar2"],
        "f0": fbar0 / b(3),
        "f1": fbar1 / b(3),
        "f2": fbar2 / b(3),
        "kI": solution.dc_gain / solution.divisor,
        "g1": by_name["bg1"] / b(3),
        "g2": by_name["bg2"] / b(3),
    }
    return {key: value.xreplace(rename) for key, value in result.items()}


def compare_unknowns(mine, paper):
    # gbar_2 refers to gbar_1, whose own form differs by rearrangement: compare
    # gbar_i with the lower gbar replaced by their (paper) definitions.
    lower = {G1: paper["gbar1"]}
    assert sp.expand(mine["gbar1"] - paper["gbar1"]) == 0
    assert sp.expand((mine["gbar2"] - paper["gbar2"]).xreplace(lower)) == 0
    for key in ("f0", "f1", "f2", "kI", "g1", "g2"):
        assert sp.expand(sp.together(mine[key] - paper[key])) == 0, key


def test_paper_eq16_unknown_by_unknown():
    a = lambda m, s: A[(m, s)]
    b = lambda s: B[s]
    compare_unknowns(ours(a, b), paper_eq16(a, b))


def test_paper_eq19_with_the_example_sdps():
    # Exact rationals for the example's coefficients, so expand() compares exactly.
    y = lambda lag: signal_symbol("y", lag)
    u = lambda lag: signal_symbol("u", lag)
    sdps = {
        1: sp.Rational("0.2") * y(3) - sp.Rational("0.7"),
        2: sp.Rational("0.3") * y(4) * u(5),
        3: -sp.Rational("1.2") * y(5) - sp.Rational("0.8"),
    }
    b3 = sp.Rational("0.1") * sp.atan(u(4)) + sp.Rational("2.5")
    a = lambda m, s: shift(sdps[m], s)
    b = lambda s: shift(b3, s)
    mine = ours(a, b)
    big_b = sp.Rational("0.1") * sp.atan(u(1)) + sp.Rational("2.5")
    paper = {
        "gbar1": -(sp.Rational("0.2") * y(0) - sp.Rational("0.7")) + 1 + D[0],
        "gbar2": -sp.Rational("0.3") * y(1) * u(2) - (sp.Rational("0.2") * y(1) - sp.Rational("0.7")) * G1 + 1 + D[0] + D[1],
        "f0": (-(sp.Rational("0.2") * y(2) - sp.Rational("0.7")) * G2 - sp.Rational("0.3") * y(2) * u(3) * G1
               + (sp.Rational("1.2") * y(2) + sp.Rational("0.8")) - D[3] - D[4] - D[5]) / big_b,
        "f1": (-sp.Rational("0.3") * y(3) * u(4) * G2 + (sp.Rational("1.2") * y(3) + sp.Rational("0.8")) * G1 - D[4] - D[5]) / big_b,
        "f2": ((sp.Rational("1.2") * y(4) + sp.Rational("0.8")) * G2 - D[5]) / big_b,
        "kI": (1 + sum(D)) / big_b,
        "g1": b(2) / big_b * G1,
        "g2": b(1) / big_b * G2,
    }
    compare_unknowns(mine, paper)


def test_paper_comparison_detects_a_wrong_index():
    # The comparison is sharp: the paper's f_1 with a_3(1) in place of a_3(2) differs.
    a = lambda m, s: A[(m, s)]
    b = lambda s: B[s]
    paper = paper_eq16(a, b)
    paper["f1"] = (-a(2, 1) * G2 - a(3, 1) * G1 - D[4] - D[5]) / b(3)
    with pytest.raises(AssertionError):
        compare_unknowns(ours(a, b), paper)


# ---------------------------------------------------------------- linear PIP (constant parameters)


def test_linear_model_gives_captain_pipdemo1_gains():
    # CAPTAIN pipdemo1: a = [-0.8], b = 2, delay 2, poles 0.6, 0.7, 0.7.
    d = [sp.Float(c) for c in characteristic_polynomial([0.6, 0.7, 0.7])]
    solution = pole_assignment(1, 2, lambda m, s: sp.Float(-0.8), lambda s: sp.Float(2), d)
    values = evaluate_solution(solution)
    f0 = float(values[solution.fbar[0]] / 2)
    g1 = float(values[solution.bg[0]] / 2)
    k_i = float(solution.dc_gain / solution.divisor)
    assert f0 == pytest.approx(0.067, abs=5e-4)
    assert g1 == pytest.approx(-0.2, abs=5e-4)
    assert k_i == pytest.approx(0.018, abs=5e-4)
    # and to round-off: f0 = 0.067, g1 = -0.2, k_I = 0.018
    assert f0 == pytest.approx(0.067, rel=1e-12)
    assert g1 == pytest.approx(-0.2, rel=1e-12)
    assert k_i == pytest.approx(0.018, rel=1e-12)


def test_characteristic_polynomial():
    assert characteristic_polynomial([0.0] * 4) == (0.0, 0.0, 0.0, 0.0)
    d = characteristic_polynomial([0.2, 0.2, 0.5 + 0.4j, 0.5 - 0.4j, 0.7, 0.7])
    expected = sp.Poly(
        sp.expand((1 - sp.Rational(1, 5) * sp.Symbol("z")) ** 2 * (1 - sp.Rational(7, 10) * sp.Symbol("z")) ** 2
                  * (1 - sp.Symbol("z") + sp.Rational(41, 100) * sp.Symbol("z") ** 2)),
        sp.Symbol("z"),
    ).all_coeffs()[::-1][1:]
    assert d == pytest.approx([float(c) for c in expected], rel=1e-13, abs=1e-15)


@pytest.mark.parametrize(
    "poles",
    [[0.2, 0.2, 0.5 + 0.4j, 0.5 - 0.4j, 0.7, 0.7], [0.3, 0.3, 0.4, 0.5, 0.6], [0.65, 0.35 + 0.1j, 0.35 - 0.1j, -0.2, 1e-9], [0.9] * 12],
)
def test_characteristic_polynomial_is_exact_then_rounded_once(poles):
    # the poles as written (repr), multiplied out exactly, each coefficient rounded to the nearest double
    z = sp.Symbol("z")
    product = sp.Integer(1)
    for pole in poles:
        product *= 1 - (sp.Rational(repr(pole.real)) + sp.I * sp.Rational(repr(pole.imag)) if isinstance(pole, complex) else sp.Rational(repr(pole))) * z
    exact = sp.Poly(sp.expand(product), z).all_coeffs()[::-1][1:]
    assert characteristic_polynomial(poles) == tuple(float(sp.re(c)) for c in exact)


def test_characteristic_polynomial_of_the_paper_example_reads_as_written():
    assert characteristic_polynomial([0.2, 0.2, 0.5 + 0.4j, 0.5 - 0.4j, 0.7, 0.7]) == (-2.8, 3.3, -2.08, 0.7185, -0.12292, 0.008036)
