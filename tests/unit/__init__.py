"""Pure Python: spec errors, expressions, design algebra, analysis maths, API behaviour without a C compiler."""
