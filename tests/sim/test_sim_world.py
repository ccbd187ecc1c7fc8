"""Worlds: collision detection, clearance, free poses, the built-ins and map_server maps."""

from __future__ import annotations

import numpy as np
import pytest

from aisra.errors import AisraError
from sim.world import BUILTIN_WORLDS, World, get_world, load_map_yaml, save_map_yaml


def box_world() -> World:
    """4 m × 4 m, one-cell walls, and a 0.5 m box occupying [2.0, 2.5] × [2.0, 2.5]."""
    grid = np.zeros((80, 80), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[40:50, 40:50] = True
    return World("box", grid, 0.05)


def test_collision_against_a_box_by_hand() -> None:
    w = box_world()
    r = 0.105
    # the box's west face is x = 2.0: a disc centred 0.10 m west of it touches, 0.11 m does not
    assert w.collides(2.0 - 0.10, 2.25, r)
    assert not w.collides(2.0 - 0.11, 2.25, r)
    # the box's corner (2.0, 2.0): the diagonal distance counts, not the axis distance
    d = 0.1 / np.sqrt(2)  # 0.1 m from the corner along the diagonal
    assert w.collides(2.0 - d, 2.0 - d, r)
    e = 0.11 / np.sqrt(2)
    assert not w.collides(2.0 - e, 2.0 - e, r)
    # inside the box and outside the map always collide
    assert w.collides(2.25, 2.25, r)
    assert w.collides(-1.0, 1.0, r)
    assert w.collides(1.0, 10.0, r)


def test_clearance_is_exact_and_bounded_below() -> None:
    w = box_world()
    assert w.clearance(1.5, 2.25) == pytest.approx(0.5)
    assert w.clearance(1.0, 1.0, horizon=2.0) == pytest.approx(0.95)  # the west/south walls
    for x, y in [(1.5, 2.25), (1.0, 1.0), (3.0, 3.2), (2.7, 1.6)]:
        assert w.clearance_bound(x, y) <= w.clearance(x, y, horizon=5.0) + 1e-12


def test_free_poses_keep_their_clearance() -> None:
    w = box_world()
    rng = np.random.default_rng(0)
    for _ in range(50):
        x, y, yaw = w.free_pose(rng, 0.35)
        assert w.clearance(x, y, horizon=1.0) >= 0.35
        assert -np.pi <= yaw <= np.pi
    with pytest.raises(AisraError, match="no free place"):
        w.free_pose(rng, 3.0)


@pytest.mark.parametrize("name", [*sorted(BUILTIN_WORLDS), "clutter:1", "clutter:7"])
def test_builtin_worlds_are_large_enclosed_and_drivable(name: str) -> None:
    w = get_world(name)
    width, height = w.size
    assert max(width, height) >= 10.0
    assert w.occupied[0, :].all() and w.occupied[-1, :].all()  # walled in
    assert w.occupied[:, 0].all() and w.occupied[:, -1].all()
    free_share = float((w.clearance_map >= 0.35).mean())
    assert free_share > 0.1


def test_map_server_round_trip(tmp_path) -> None:
    w = get_world("house")
    yaml_path = save_map_yaml(w, tmp_path / "house.yaml")
    back = load_map_yaml(yaml_path)
    np.testing.assert_array_equal(back.occupied, w.occupied)
    assert back.resolution == w.resolution and back.origin == w.origin
    assert get_world(str(yaml_path)).shape == w.shape


def test_map_server_thresholds_origin_and_unknown(tmp_path) -> None:
    # 3 × 2 image, top row first: free, occupied, unknown / free, free, occupied
    pixels = np.array([[254, 0, 205], [254, 254, 0]], dtype=np.uint8)
    (tmp_path / "m.pgm").write_bytes(b"P5\n3 2\n255\n" + pixels.tobytes())
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.5\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    w = load_map_yaml(tmp_path / "m.yaml")
    # row 0 of the grid is the bottom image row; unknown (205 → p = 0.2) blocks
    np.testing.assert_array_equal(w.occupied, [[False, False, True], [False, True, True]])
    assert w.origin == (-1.0, 2.0)
    assert bool(w.occupied_at(-0.75, 2.25)) is False  # bottom-left cell
    assert bool(w.occupied_at(0.25, 2.25)) is True  # bottom-right cell


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("image: m.pgm\nresolution: 0.05\n", "lacks origin"),
        ("image: none.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", "does not exist"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 1.0]\n", "rotated"),
        ("[1, 2", "not valid YAML"),
    ],
)
def test_bad_map_files_name_the_problem(tmp_path, text: str, message: str) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P5\n1 1\n255\n\x00")
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(AisraError, match=message):
        load_map_yaml(tmp_path / "m.yaml")


def test_unknown_world_name() -> None:
    with pytest.raises(AisraError, match="unknown world 'moon'"):
        get_world("moon")


def test_clutter_worlds_are_seeded_and_connected() -> None:
    from scipy.ndimage import label

    a, b, c = get_world("clutter:3"), get_world("clutter:3"), get_world("clutter:4")
    np.testing.assert_array_equal(a.occupied, b.occupied)
    assert (a.occupied != c.occupied).any()
    # every place with room for the robot belongs to one connected region
    _, n = label(a.clearance_map >= 0.2)
    assert n == 1
    with pytest.raises(AisraError, match="clutter:SEED"):
        get_world("clutter:x")
