"""``prove``: Frama-C EVA over the generated controller (absence of run-time errors and the driver's properties)."""

from __future__ import annotations

import argparse

from ..prove import STEPS, Proof, prove
from ..spec import Spec, with_real
from .shared import add_json_option, add_real_option, model_command, report_verdict

__all__ = ["add_prove", "proof_text"]


def add_prove(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands,
        "prove",
        help="prove the generated C free of run-time errors with Frama-C EVA",
        description=(
            "Generate the C into a build directory, write a driver that calls every entry point "
            "(init, init_at, step, track, status; the conversions of a fixed-point build) with every input "
            f"of its type (NaN and the infinities included) for {STEPS} samples, and run frama-c -eva -eva-precision 2. "
            "Passes (exit 0) when EVA raises no alarm and proves every property: u finite, u within the limits, "
            "the rate limit, every stored value finite; exit 1 otherwise."
        ),
        run=run_prove,
    )
    add_real_option(parser)
    add_json_option(parser, "the result")


def run_prove(arguments: argparse.Namespace, spec: Spec) -> int:
    proof = prove(with_real(spec, arguments.real))
    return report_verdict(proof, proof_text, arguments.json, proof.proven)


def proof_text(proof: Proof) -> str:
    """The human-readable report of ``proof``: a verdict line, the alarms, then each kind of property."""
    verdict = "PROVEN" if proof.proven else "NOT PROVEN"
    lines = [
        f"{proof.model} ({proof.real}): {verdict}: {len(proof.alarms)} alarms, "
        f"{proof.count('valid')} of {len(proof.properties)} properties valid "
        f"(EVA -eva-precision 2, {proof.steps} samples, {proof.cpu_seconds:.1f} s CPU)"
    ]
    if not proof.completed:
        lines.append("  the analysis did not complete (or its log was not understood): nothing is proven")
    lines += [f"  alarm {alarm.file}:{alarm.line}: {alarm.text}" for alarm in proof.alarms]
    groups: dict[str, list[str]] = {}
    for result in proof.properties:
        kind = "state_finite" if result.name.startswith("state_finite_") else result.name
        groups.setdefault(kind, []).append(result.status)
    for kind, statuses in groups.items():
        shown = statuses[0] if len(set(statuses)) == 1 else ", ".join(f"{statuses.count(s)} {s}" for s in ("valid", "unknown", "invalid") if s in statuses)
        count = f" ({len(statuses)} values)" if kind == "state_finite" else ""
        lines.append(f"  {kind}{count}: {shown}")
    if proof.real == "fixed":
        lines.append(f"  no signed overflow: {'valid' if proof.completed and not proof.alarms else 'not proven'} (EVA's overflow alarms)")
    return "\n".join(lines) + "\n"
