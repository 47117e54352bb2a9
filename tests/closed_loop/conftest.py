"""Closed-loop tier: the paper example's model and controller fixtures (from tests.helpers.fixtures)."""

from tests.helpers.fixtures import controller, model  # noqa: F401  (fixtures)
