"""``aisra.cli``: the command-line plumbing every tool shares."""

from __future__ import annotations

import argparse

import pytest

from aisra.cli import add_command, common_options, positive_float, positive_int, run_cli
from aisra.errors import AisraError


@pytest.mark.parametrize(
    ("parse", "good", "value"), [(positive_int, "3", 3), (positive_float, "0.5", 0.5)]
)
def test_positive_numbers(parse, good: str, value: float) -> None:  # type: ignore[no-untyped-def]
    assert parse(good) == value
    for bad in ("0", "-2", "x", "nan", "inf", "1.5" if parse is positive_int else "-0.1"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(bad)


def tool() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tool")
    sub = p.add_subparsers(dest="command", required=True)

    def go(args: argparse.Namespace) -> int:
        if args.n == 7:
            raise AisraError("seven is refused", "file.txt")
        return 0 if args.quiet else 5

    g = add_command(sub, "go", go, help="go")
    g.add_argument("--n", type=positive_int, default=1)
    add_command(sub, "info", lambda args: 4, help="info", quiet=False)
    return p


def test_subcommands_dispatch_to_their_handler(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tool(), argv=["go", "--quiet"]) == 0
    assert run_cli(tool(), argv=["go"]) == 5
    assert run_cli(tool(), argv=["info", "--debug"]) == 4
    assert run_cli(tool(), argv=["info", "--quiet"]) == 2  # info has no --quiet
    assert "unrecognized arguments: --quiet" in capsys.readouterr().err


def test_errors_are_one_line_and_debug_adds_the_traceback(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert run_cli(tool(), argv=["go", "--n", "7"]) == 2
    err = capsys.readouterr().err
    assert err == "tool: error: file.txt: seven is refused\n"
    assert run_cli(tool(), argv=["go", "--n", "7", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.endswith("tool: error: file.txt: seven is refused\n")
    assert run_cli(tool(), argv=["go", "--n", "0"]) == 2
    assert "must be positive, got 0" in capsys.readouterr().err


def test_common_options() -> None:
    p = argparse.ArgumentParser(parents=[common_options()])
    assert vars(p.parse_args([])) == {"quiet": False, "debug": False}
    p = argparse.ArgumentParser(parents=[common_options(quiet=False)])
    assert vars(p.parse_args(["--debug"])) == {"debug": True}
