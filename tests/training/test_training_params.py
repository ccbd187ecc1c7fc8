"""One check per training parameter: the command line, grid files and the estimator agree."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from aisra.errors import AisraError
from training.cli import main
from training.estimator import MLPClassifier
from training.grid import check_grid
from training.params import check_param, parse_hidden

# (parameter, a bad value, the command-line form of it, the words every place uses)
BAD = [
    ("hidden", "16,0", ["--hidden", "16,0"], "hidden takes layer sizes"),
    ("learning_rate", -0.1, ["--lr", "-0.1"], "learning_rate takes positive numbers or null"),
    ("validation_fraction", 1.0, ["--validation-fraction", "1"], "numbers in [0, 1)"),
]


@pytest.mark.parametrize(("key", "value", "argv", "words"), BAD)
def test_a_bad_value_is_refused_alike_everywhere(
    key: str,
    value: object,
    argv: list[str],
    words: str,
    dataset_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace(")", r"\)")):
        check_param(key, value)
    with pytest.raises(AisraError, match=f"not valid; {key} takes"):
        check_grid({key: [value]})
    x = np.random.default_rng(0).random((8, 3), dtype=np.float32)
    with pytest.raises(ValueError, match=f"{key} takes"):
        MLPClassifier(**{key: value}, epochs=1).fit(x, np.arange(8) % 2)
    code = main([str(dataset_dir), "-o", str(tmp_path / "m"), *argv, "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and words in err.strip().splitlines()[-1], err
    assert not (tmp_path / "m").exists()


def test_hidden_from_text_or_list() -> None:
    assert parse_hidden("184,184") == parse_hidden([184, 184]) == (184, 184)
    assert parse_hidden(" 64, ") == (64,)
    for bad in ("", "a,b", [], [0], [True], "1.5", 16):
        with pytest.raises(ValueError, match="hidden takes layer sizes"):
            parse_hidden(bad)


def test_grid_normalises_like_the_command_line() -> None:
    grid = check_grid({"hidden": ["184,184", [64]], "class_weight": ["none", "balanced", None]})
    assert grid == {"hidden": [(184, 184), (64,)], "class_weight": [None, "balanced", None]}
    assert check_param("learning_rate", 1) == 1.0 and isinstance(check_param("epochs", 3), int)
    assert check_param("epochs", np.int64(3)) == 3  # halving's resource values are numpy ints
