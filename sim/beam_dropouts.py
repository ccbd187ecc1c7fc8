"""Beam dropouts: the simulated laser's invalid returns, drawn from a fitted sensor model
(numpy only). Whole-laser outages in the closed loop are :mod:`studies.laser_outages`.

The model (:class:`DropoutModel`: dead sectors, a latent field persistent in time and
contiguous in bearing, spurious far returns) and the mask drawing (:func:`draw_masks`) live in
:mod:`data_tools.masks`, where they are documented, so that training need not import the
simulator; this module re-exports them and adds the dark surfaces, which need the world: a share
of the world's occupied tiles is "dark" and returns nothing beyond a set range
(:class:`sim.laser.Laser` knows the hit cell).
"""

from __future__ import annotations

import numpy as np

# The masks (dead sectors and latent field) are drawn by data_tools.masks, the one
# implementation that the training augmentation (aisra-train --augment dropout) uses too.
from data_tools.masks import (
    BoolArray,
    DropoutModel,
    DropoutProcess,
    FloatArray,
    dead_at,
    draw_masks,
    share_at,
)

__all__ = [
    "BoolArray",
    "DropoutModel",
    "DropoutProcess",
    "FloatArray",
    "dark_grid",
    "dead_at",
    "draw_masks",
    "share_at",
]


def dark_grid(occupied: BoolArray, resolution: float, model: DropoutModel) -> BoolArray:
    """Which occupied cells are dark: tiles of ``dark_tile_m`` drawn dark with ``dark_share``
    from ``dark_seed`` (row 0 at the bottom, as :class:`sim.world.World`)."""
    ny, nx = occupied.shape
    cells = max(1, round(model.dark_tile_m / resolution))
    ty, tx = -(-ny // cells), -(-nx // cells)
    tiles = np.random.default_rng(model.dark_seed).random((ty, tx)) < model.dark_share
    grid = np.repeat(np.repeat(tiles, cells, axis=0), cells, axis=1)[:ny, :nx]
    return np.asarray(grid & occupied, dtype=bool)
