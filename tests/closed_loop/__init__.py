"""Closed loop against the plant: Theorem 2, verify, property tests."""
