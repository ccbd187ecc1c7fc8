"""For tests of the settings schema (:mod:`aisra.settings`): a valid value of each setting that is
not its default, so that every field can be set, written and read back the same."""

from __future__ import annotations

from typing import Any

from aisra.errors import AisraError
from aisra.settings import SettingField, check_value


def non_default(f: SettingField) -> Any:
    """A value of setting ``f`` that its checks accept and that differs from its default."""
    m = f.meta
    if f.type is bool:
        return not f.default
    if f.type is list:
        return ["CUDAExecutionProvider", "CPUExecutionProvider"]
    if m.choices:
        return next(c for c in m.choices if c != f.default)
    if f.type is str:
        return "forward,left" if f.name == "adapt_classes" else "other"
    assert isinstance(f.default, int | float), f.name
    if f.type is int:
        return int(f.default) + 1
    default = float(f.default)
    for value in (default + 0.1, default - 0.1, default / 2, default * 2 + 0.5):
        try:
            check_value(f.name, value)
        except AisraError:
            continue
        if value != default:
            return value
    raise AssertionError(f"no valid value of {f.name} other than its default")


__all__ = ["non_default"]
