"""The online-solve baseline: the generated controller with its algebraic solution replaced.

Σ_k and β_k are built numerically each sample from the same stored SDP values
(the same shift reuse, the same fault handling and law), then solved by
Gaussian elimination with partial pivoting — what earlier SDP/PIP work did
at every sample. Only the ``NAME_gains`` body differs from the generated C.
"""

from __future__ import annotations

from dataclasses import replace

import sympy as sp

from sdpgen.codegen import (
    CPrinter,
    GeneratedSources,
    Statement,
    floating_routine,
    gains_locals,
    render_floating_routine,
    symbol_names,
    table_function_names,
)
from sdpgen.design import characteristic_polynomial, sigma_system
from sdpgen.pipeline import design_spec
from sdpgen.spec import Spec


def online_sources(spec: Spec) -> GeneratedSources:
    """C sources of ``NAME_online``: the same controller, Σ_k solved numerically each sample."""
    spec = replace(spec, name=f"{spec.name}_online")
    design = design_spec(spec)
    model = design.model
    n, tau = model.n, model.delay
    total = n + tau
    routine = floating_routine(design)
    real = f"{model.name}_real"

    # Keep the SDP part of NAME_gains (up to the algebraic solution), mark its locals used.
    kept: list[Statement] = []
    for statement in routine.gains_statements:
        if statement.comment.startswith("pole assignment"):
            break
        kept.append(statement)
    local_names = [s.code.split(" = ")[0].split()[-1] for s in kept if s.code.startswith("const ")]
    kept += [Statement(f"(void){name};") for name in local_names]

    names = symbol_names(design) | gains_locals(design)
    printer = CPrinter(model.real, names, table_function_names(model))

    def value(sdp, s):
        return sdp.expression if sdp.constant else sp.Symbol(f"{sdp.label}_k{s}", real=True)

    d = [sp.Float(c) for c in characteristic_polynomial(spec.design.poles)]
    sigma, beta = sigma_system(n, tau, lambda m, s: value(model.a[m - 1], s), lambda s: value(model.b, s), d)
    body = [Statement("", f"Sigma_k v = beta_k built numerically ({total} x {total}) and solved by Gaussian elimination")]
    body.append(Statement(f"{real} sigma[{total}][{total}] = {{{{0}}}};"))
    body.append(Statement(f"{real} beta[{total}];"))
    body.append(Statement(f"{real} v[{total}];"))
    body.append(Statement("int i, j, c;"))
    for i in range(total):
        for j in range(total):
            entry = sp.sympify(sigma[i, j])
            if entry != 0:
                body.append(Statement(f"sigma[{i}][{j}] = {printer.doprint(entry)};"))
        body.append(Statement(f"beta[{i}] = {printer.doprint(sp.sympify(beta[i]))};"))
    lines = [
        f"for (c = 0; c < {total}; ++c) {{",
        "    int pivot = c;",
        f"    for (i = c + 1; i < {total}; ++i) {{",
        "        if (fabs(sigma[i][c]) > fabs(sigma[pivot][c])) {",
        "            pivot = i;",
        "        }",
        "    }",
        "    if (pivot != c) {",
        f"        for (j = 0; j < {total}; ++j) {{",
        f"            const {real} swap = sigma[c][j];",
        "            sigma[c][j] = sigma[pivot][j];",
        "            sigma[pivot][j] = swap;",
        "        }",
        "        {",
        f"            const {real} swap = beta[c];",
        "            beta[c] = beta[pivot];",
        "            beta[pivot] = swap;",
        "        }",
        "    }",
        f"    for (i = c + 1; i < {total}; ++i) {{",
        f"        const {real} factor = sigma[i][c] / sigma[c][c];",
        f"        for (j = c; j < {total}; ++j) {{",
        "            sigma[i][j] -= factor * sigma[c][j];",
        "        }",
        "        beta[i] -= factor * beta[c];",
        "    }",
        "}",
        f"for (i = {total - 1}; i >= 0; --i) {{",
        f"    {real} acc = beta[i];",
        f"    for (j = i + 1; j < {total}; ++j) {{",
        "        acc -= sigma[i][j] * v[j];",
        "    }",
        "    v[i] = acc / sigma[i][i];",
        "}",
    ]
    body += [Statement(line) for line in lines]
    b_tau = printer.doprint(value(model.b, tau))
    body.append(Statement("", "results: fbar_i = b(tau) f_i, b(tau-i) gbar_i, b(tau)"))
    for row, stored in enumerate(design.sdps):
        body.append(Statement(f"sample->sdp[{row}] = {stored.fresh.name};"))
    if design.design_filter is not None:
        body.append(Statement("sample->yd = yd_new;"))
    for i in range(n):
        body.append(Statement(f"sample->gains.fbar[{i}] = {b_tau} * v[{i}];"))
    for i in range(1, tau):
        body.append(Statement(f"sample->gains.bg[{i - 1}] = {printer.doprint(value(model.b, tau - i))} * v[{n + i - 1}];"))
    body.append(Statement(f"sample->gains.divisor = {b_tau};"))
    return render_floating_routine(replace(routine, gains_statements=tuple(kept + body)))
