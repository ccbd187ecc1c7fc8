"""What every AISRA command line shares (standard library only).

One-line errors and exit status 2 (:func:`run_cli`), ``--debug`` for a traceback and ``--quiet``
for no progress bars (:func:`common_options`), subcommands that name their handler
(:func:`add_command`), and argparse types for positive numbers (:func:`positive_int`,
:func:`positive_float`). The progress bars themselves need tqdm, so they live in
``data_tools.progress``.
"""

from __future__ import annotations

import argparse
import math
import sys
import traceback
from collections.abc import Callable, Sequence

from aisra.errors import AisraError

EXIT_USAGE = 2
Handler = Callable[[argparse.Namespace], int]
_HANDLER = "_aisra_handler"


def _number(kind: type[int] | type[float], text: str) -> int | float:
    try:
        value = kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def positive_int(text: str) -> int:
    """argparse ``type=``: an integer > 0."""
    return int(_number(int, text))


def positive_float(text: str) -> float:
    """argparse ``type=``: a finite number > 0."""
    return float(_number(float, text))


def common_options(*, quiet: bool = True) -> argparse.ArgumentParser:
    """The parent parser of a command: ``--debug`` and (with ``quiet``) ``--quiet``."""
    p = argparse.ArgumentParser(add_help=False)
    if quiet:
        p.add_argument("--quiet", action="store_true", help="no progress bars on stderr")
    p.add_argument("--debug", action="store_true", help="show a traceback on errors")
    return p


def add_command(
    sub: argparse._SubParsersAction[argparse.ArgumentParser],
    name: str,
    handler: Handler,
    *,
    help: str,
    parents: Sequence[argparse.ArgumentParser] = (),
    quiet: bool = True,
) -> argparse.ArgumentParser:
    """A subcommand with the common options whose arguments :func:`run_cli` hands ``handler``.

    ``sub`` is what ``parser.add_subparsers()`` returned.
    """
    p = sub.add_parser(name, help=help, parents=[common_options(quiet=quiet), *parents])
    p.set_defaults(**{_HANDLER: handler})
    return p


def _dispatch(args: argparse.Namespace) -> int:
    handler: Handler | None = getattr(args, _HANDLER, None)
    if handler is None:
        raise AisraError("no command given")
    return int(handler(args))


def run_cli(
    parser: argparse.ArgumentParser,
    run: Handler | None = None,
    argv: Sequence[str] | None = None,
) -> int:
    """Parse ``argv`` and call ``run``; an :class:`AisraError` becomes one line and exit 2.

    Without ``run``, the handler of the subcommand given (see :func:`add_command`) is called.
    With ``--debug`` (when the parser has it) the traceback is printed before that line.
    """
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    try:
        return (run or _dispatch)(args)
    except AisraError as e:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; nothing written under a final name", file=sys.stderr)
        return 130
