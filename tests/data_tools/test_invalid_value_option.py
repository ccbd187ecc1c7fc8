"""``--invalid-value`` goes through ``aisra.scan.check_invalid_value``, like the core."""

from __future__ import annotations

import math

import pytest

from aisra.errors import AisraError
from data_tools.cli import main
from data_tools.extract import ExtractOptions


@pytest.mark.parametrize("value", [math.nan, math.inf, True, "far", None])
def test_options_refuse_what_the_core_refuses(value: object) -> None:
    words = "--invalid-value: invalid_value must be a finite number or 'range_max'"
    with pytest.raises(AisraError, match=words):
        ExtractOptions(invalid_value=value).check()  # type: ignore[arg-type]


@pytest.mark.parametrize("text", ["nan", "inf", "far"])
def test_the_option_refuses_it(text: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "x.bag", "-o", "out", "--invalid-value", text]) == 2
    err = capsys.readouterr().err
    assert "argument --invalid-value: must be a finite number or range_max" in err


def test_the_option_takes_a_number_or_range_max() -> None:
    from data_tools.cli import build_parser

    for text, value in (("range_max", "range_max"), ("0", 0.0), ("12.5", 12.5)):
        args = build_parser().parse_args(["bag", "x.bag", "-o", "o", "--invalid-value", text])
        assert args.invalid_value == value
