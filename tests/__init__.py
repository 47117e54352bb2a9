"""sdpgen's tests, in tiers: unit, golden, compile, closed_loop, toolchain (see README.md)."""
