"""Generated code: golden files, structure, determinism."""
