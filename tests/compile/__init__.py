"""Compile and run the generated C with the host compiler: cffi builds, strict compiles, sanitizers, the C harness."""
