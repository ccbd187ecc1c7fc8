from __future__ import annotations

import json
import os
import stat

import pytest

from aisra.atomic import Staging, atomic_path, write_json


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    final = tmp_path / "out.txt"
    with pytest.raises(RuntimeError), atomic_path(final) as tmp:
        tmp.write_text("half")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_write_json_gives_a_normal_file(tmp_path):
    final = tmp_path / "sub" / "x.json"
    write_json(final, {"a": 1})
    assert json.loads(final.read_text()) == {"a": 1}
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(final.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in final.parent.iterdir()] == ["x.json"]


def test_staging_commits_all_or_nothing(tmp_path):
    with pytest.raises(KeyError), Staging() as stage:
        stage.path(tmp_path / "a").write_text("a")
        stage.path(tmp_path / "b").write_text("b")
        raise KeyError("interrupted before commit")
    assert list(tmp_path.iterdir()) == []
    with Staging() as stage:
        stage.path(tmp_path / "a").write_text("a")
        stage.path(tmp_path / "b").write_text("b")
        stage.commit()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


def test_a_staging_directory_gets_the_usual_permissions(tmp_path):
    from aisra.atomic import staging_dir

    d = staging_dir(tmp_path / "model")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(d.stat().st_mode) == 0o777 & ~umask  # not mkdtemp's 0700
    assert d.parent == tmp_path and d.name.startswith(".model.") and d.name.endswith(".part")
