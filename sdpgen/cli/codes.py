"""The exit codes of the ``sdpgen`` command line (documented in docs/cli.md)."""

EXIT_OK = 0  # success
EXIT_OUT_OF_TOLERANCE = 1  # verify ran and the closed loop is out of tolerance
EXIT_BAD_INPUT = 2  # SpecError, DesignError, a malformed option, an unwritable output
EXIT_BUILD_FAILED = 3  # BuildError: the C compiler failed
EXIT_INTERNAL_ERROR = 4  # a bug in sdpgen: one line "sdpgen: internal error: ...", the traceback with --debug

__all__ = ["EXIT_OK", "EXIT_OUT_OF_TOLERANCE", "EXIT_BAD_INPUT", "EXIT_BUILD_FAILED", "EXIT_INTERNAL_ERROR"]
