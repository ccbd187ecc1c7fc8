"""Reading a YAML file of the simulator's (a suite, a map, a node parameter file): one place for
the errors, each a one-line :class:`aisra.errors.AisraError` naming the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from aisra.errors import AisraError


def read_yaml(path: Path | str, kind: str) -> Any:
    """The document in ``path`` (``yaml.safe_load``); ``kind`` names it in errors ("suite
    file", "map", "parameter file")."""
    import yaml

    p = Path(path)
    try:
        return yaml.safe_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise AisraError(f"no such {kind}", p) from None
    except (OSError, UnicodeDecodeError) as e:
        raise AisraError(f"cannot read the {kind}: {e}", p) from None
    except yaml.YAMLError as e:
        raise AisraError(f"not valid YAML: {str(e).splitlines()[0]}", p) from None


__all__ = ["read_yaml"]
