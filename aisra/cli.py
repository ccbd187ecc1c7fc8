"""What every AISRA command line shares: one-line errors, exit status 2, ``--debug``."""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Callable, Sequence

from aisra.errors import AisraError

EXIT_USAGE = 2


def run_cli(
    parser: argparse.ArgumentParser,
    run: Callable[[argparse.Namespace], int],
    argv: Sequence[str] | None = None,
) -> int:
    """Parse ``argv`` and call ``run``; an :class:`AisraError` becomes one line and exit 2.

    With ``--debug`` (when the parser has it) the traceback is printed before that line.
    """
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    try:
        return run(args)
    except AisraError as e:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; nothing written under a final name", file=sys.stderr)
        return 130
