"""External toolchains and targets: arm-none-eabi, qemu, valgrind, cppcheck, clang, packaging, bench and firmware reports."""
