"""``python -m sdpgen.cli``: the same as the ``sdpgen`` console script."""

from . import console

console()
