"""Writing files so that a failed or interrupted run leaves nothing under a final name."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def staging_dir(final: str | os.PathLike[str]) -> Path:
    """An empty hidden directory next to ``final`` with the permissions a new directory gets
    (from the umask; ``tempfile.mkdtemp`` alone makes it 0700), to fill and then publish under
    ``final`` by renaming it."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    name = tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".part", dir=final.parent)
    os.chmod(name, 0o777 & ~_umask())
    return Path(name)


def _temp_beside(final: Path) -> Path:
    """An empty hidden file next to ``final``, with the permissions a new file would get."""
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".part", dir=final.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())
    return Path(name)


@contextlib.contextmanager
def atomic_path(final: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``final``; rename it to ``final`` only on success."""
    tmp = _temp_beside(Path(final))
    final = Path(final)
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(final: str | os.PathLike[str], text: str) -> None:
    with atomic_path(final) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(final: str | os.PathLike[str], data: bytes) -> None:
    with atomic_path(final) as tmp:
        tmp.write_bytes(data)


def write_json(final: str | os.PathLike[str], obj: Any) -> None:
    write_text(final, json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n")


class Staging:
    """Several outputs that appear together or not at all.

    ``path(final)`` hands out a temporary path beside ``final``; ``commit()`` renames every one
    to its final name. Leaving the ``with`` block without ``commit()`` (an error, an interrupt)
    removes the temporary files, so no output of a failed run is left under a final name.
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path(self, final: str | os.PathLike[str]) -> Path:
        tmp = _temp_beside(Path(final))
        self._pending.append((tmp, Path(final)))
        return tmp

    def commit(self) -> list[Path]:
        finals = []
        for tmp, final in self._pending:
            os.replace(tmp, final)
            finals.append(final)
        self._pending.clear()
        return finals

    def discard(self) -> None:
        for tmp, _ in self._pending:
            tmp.unlink(missing_ok=True)
        self._pending.clear()

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()
