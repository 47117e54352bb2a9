"""Frama-C EVA proofs of every example's generated controller, and the report (``make prove``).

Runs ``sdpgen prove`` (through :func:`sdpgen.prove.prove`) on each model file
in ``examples/``, in the arithmetic its ``[codegen] real`` chooses, and writes
``docs/proofs.md``: what is proven and under which assumptions, then per
model the alarms, each property's status and the time EVA took. Everything in
the tables comes from these runs. Exits 1 when a model is not proven.

Usage: ``python examples/assurance/prove.py [--output docs/proofs.md] [MODEL.toml ...]``
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import sdpgen
from sdpgen.prove import EVA_OPTIONS, Proof, prove
from sdpgen.writer import write_text

ROOT = Path(__file__).resolve().parents[2]

INTRO = """# Proofs: absence of run-time errors (Frama-C EVA)

Written by `make prove` (`examples/assurance/prove.py`) from real runs of
`sdpgen prove` on every model file in `examples/`: each controller in its own
arithmetic (`[codegen] real`), with Frama-C's abstract interpreter EVA
(`frama-c {options}`, {version}).

## What is proven

For each model, `sdpgen prove` generates the C exactly as `sdpgen generate`
writes it into a build directory of its own, and writes a driver for the
model's own API. In a loop of {steps} samples the driver calls, chosen
nondeterministically each sample, `NAME_init`, `NAME_init_at`, `NAME_step` or
`NAME_track`, then `NAME_status` (and, in a fixed-point build, every
`NAME_*_from_real` and `NAME_*_to_real`), with **every input of its type**:
for a floating-point build every double (or float), denormals, both
infinities and NaN included; for a fixed-point build every integer of the word
(and every double for the conversions); the measured signals of a scheduled
model too. EVA over-approximates all these executions at once and proves,
over all of them:

* **no run-time error** in the controller: no alarm, i.e. no undefined
  behaviour EVA checks for — out-of-bounds access, uninitialised read, invalid
  pointer, division by zero, signed integer overflow (the fixed-point build:
  saturation is code, never a wrap), a shift of a negative value (a right
  shift is only implementation-defined, and checked too), a float-to-int
  conversion out of range (the direct index of a lookup table);
* `u_finite`: the u of `NAME_step` is finite, whatever came in;
* `u_within_limits`: u within [u_min, u_max] where limits are set;
* `u_rate`: u within du_max of the last applied u where a rate limit is set
  (compared with the bound as the C computes it, rounded; with magnitude
  limits too, when the last applied u is within them, since the magnitude
  limit wins). This one relates two values, u and the last applied u, and
  EVA's floating-point domains are non-relational: on a model with du_max it
  stays *unknown*, and `sdpgen prove` says so (exit 1). No example has a rate
  limit;
* `state_finite_*`: every stored value of `NAME_state` (histories, stored SDP
  values, the previous gains, the last command, the design response) is
  finite after every call — the header's "no value in it is ever non-finite".

A property is proven when EVA gives its assertion the status *valid*; an
*unknown* status means EVA could not decide, and `sdpgen prove` then exits 1
as it does for any alarm. Floating-point intermediates may be non-finite by
design (the code tests them before it stores or returns anything), so the
floating builds run with `-warn-special-float none`; what must be finite is
asserted. The fixed-point step has no floating point, and its conversions
take NaN and infinities by contract.

## Assumptions

* **The input domain** is everything of the parameter types, as above. The
  state is only ever written by the API (caller-owned memory that something
  else overwrites is outside the proof).
* **IEEE 754 arithmetic**, round to nearest, as C99 Annex F describes it: EVA
  analyses the C's semantics. A compiler that does not honour it (e.g.
  `-ffast-math`, `-Ofast`, `-ffinite-math-only`) may reassociate or fold the
  arithmetic: the fault handling still holds there (it rests on bit tests,
  see [Finite-math safety](c-api.md#finite-math-safety)), the proof does not.
* `double` is binary64 and `float` binary32; the fixed-point build's
  integers are two's complement (EVA's x86-64 machine model). Signed
  down-casts (implementation-defined, not undefined) are not part of the check.
* The math library (`atan`, `exp`, `tanh`, ...) behaves as Frama-C's libc
  specifies it.

## How to rerun

    sdpgen prove examples/paper_example.toml          # one model, a summary
    sdpgen prove MODEL.toml --json                    # the figures as JSON
    make prove                                        # every example, this page

`sdpgen prove` exits 0 when proven, 1 on an alarm or an unproven property, 2
on bad input or without frama-c (Debian: `frama-c-base`); see
[the CLI](cli.md#sdpgen-prove).
"""


def _frama_c_version() -> str:
    try:
        text = subprocess.run(["frama-c", "-version"], capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return "version unknown"
    return f"Frama-C {text}" if text else "version unknown"


def _row(proof: Proof) -> str:
    verdict = "proven" if proof.proven else "**not proven**"
    return (
        f"| `{proof.model}` | {proof.real} | {verdict} | {len(proof.alarms)} | "
        f"{proof.count('valid')} / {len(proof.properties)} | {proof.cpu_seconds:.1f} | {proof.seconds:.1f} |"
    )


def _details(proof: Proof) -> list[str]:
    lines = [f"### `{proof.model}` ({proof.real})", ""]
    for alarm in proof.alarms:
        lines.append(f"* alarm `{alarm.file}:{alarm.line}`: {alarm.text}")
    groups: dict[str, list[str]] = {}
    for result in proof.properties:
        kind = "state_finite_*" if result.name.startswith("state_finite_") else result.name
        groups.setdefault(kind, []).append(result.status)
    for kind, statuses in groups.items():
        counts = ", ".join(f"{statuses.count(s)} {s}" for s in ("valid", "unknown", "invalid") if s in statuses)
        lines.append(f"* `{kind}`: {counts}")
    if proof.real == "fixed":
        lines.append(f"* no signed overflow: {'no alarm' if not proof.alarms else 'see the alarms'}")
    return lines + [""]


def report(proofs: list[Proof]) -> str:
    """The text of docs/proofs.md."""
    text = INTRO.format(options=" ".join(EVA_OPTIONS), version=_frama_c_version(), steps=proofs[0].steps if proofs else 1000)
    lines = [
        "## Results", "",
        f"{sum(p.proven for p in proofs)} of {len(proofs)} controllers proven. "
        "Times: frama-c's CPU time and the EVA run's wall time on the machine that wrote this page "
        "(two runs at a time; a fixed-point build without limits asserts no property: its proof is the absence of "
        "alarms, overflow included).", "",
        "| model | real | verdict | alarms | properties valid | CPU (s) | wall (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [_row(proof) for proof in proofs]
    lines.append("")
    for proof in proofs:
        lines += _details(proof)
    return text + "\n" + "\n".join(lines)


def _prove_file(path: Path) -> Proof:
    return prove(sdpgen.load_model(path))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(ROOT / "docs" / "proofs.md"))
    parser.add_argument("--jobs", type=int, default=2, help="EVA runs at a time")
    parser.add_argument("models", nargs="*", help="model files (default: examples/*.toml)")
    arguments = parser.parse_args(argv)
    paths = [Path(path) for path in arguments.models] or sorted((ROOT / "examples").glob("*.toml"))
    with ProcessPoolExecutor(max_workers=max(1, arguments.jobs)) as pool:  # one process per design (SymPy)
        proofs = list(pool.map(_prove_file, paths))
    for proof in proofs:
        print(f"{proof.model} ({proof.real}): {'proven' if proof.proven else 'NOT PROVEN'}, "
              f"{len(proof.alarms)} alarms, {proof.count('valid')}/{len(proof.properties)} valid, {proof.cpu_seconds:.1f} s CPU")
    print(f"wrote {write_text(arguments.output, report(proofs))}")
    return 0 if all(proof.proven for proof in proofs) else 1


if __name__ == "__main__":
    sys.exit(main())
