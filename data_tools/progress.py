"""The progress bars of every AISRA command: tqdm on stderr, off with ``--quiet``.

The one factory the tools share (``aisra-extract``, ``aisra-train``, ``aisra-sim``,
``aisra-bench``). It lives here, not in ``aisra``, because the robot core may not import tqdm;
where tqdm is not installed (a robot with only the runtime) it hands back a bar that does
nothing.
"""

from __future__ import annotations

import sys
from typing import Any


class NoProgress:
    """A stand-in for a tqdm bar: a context manager whose ``update`` does nothing."""

    n = 0

    def __enter__(self) -> NoProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def update(self, n: float = 1) -> None:
        return None

    def set_postfix(self, **values: object) -> None:
        return None

    def close(self) -> None:
        return None


def progress_bar(
    total: float | None, desc: str, *, unit: str, quiet: bool = False, leave: bool = False
) -> Any:
    """A tqdm bar on stderr (disabled when ``quiet``); a :class:`NoProgress` without tqdm.

    ``leave=True`` keeps the finished bar on screen (the bar of a whole run, such as the folds
    of a cross-validation); per-item bars vanish when done.
    """
    try:
        from tqdm import tqdm
    except ImportError:
        return NoProgress()
    return tqdm(
        total=None if total is None else round(total),
        desc=desc,
        unit=unit,
        file=sys.stderr,
        disable=quiet,
        leave=leave,
    )


__all__ = ["NoProgress", "progress_bar"]
