"""The simulated laser's invalid returns, drawn from a fitted sensor model (numpy only).

A :class:`DropoutModel` is the ``model:`` part of a laser profile (:mod:`sim.profile`). Per scan,
a beam's return is lost when any of these holds:

- **dead sector**: its bearing lies in one of ``dead_sectors_deg`` (the robot's own body and
  mounts): always invalid;
- **latent field**: a Gaussian field over bearing, ``z_t = ρ·z_{t-1} + √(1-ρ²)·(k ⊛ ε_t)``, with
  ``ε_t`` white noise, ``k`` a circular Gaussian kernel of σ ``bearing_correlation_deg`` with a
  share ``flicker`` of its variance on the beam itself (normalised so that ``z`` has unit
  variance) and ``ρ = time_correlation``, exceeds the beam's threshold
  ``Φ⁻¹(1 − p_beam)``, where ``p_beam`` is ``dropout_by_bearing`` at the beam's bearing. So each
  beam is invalid with probability ``p_beam``; the kernel makes invalid returns contiguous in
  bearing and ``ρ`` makes them persist from scan to scan (an AR(1), i.e. Markov, process per
  beam, correlated across neighbouring beams);
- **dark surface** (:class:`sim.laser.Laser`, which knows the hit cell): the world's occupied
  cells are grouped in square tiles of ``dark_tile_m``; each tile is dark with probability
  ``dark_share`` (drawn once per world from ``dark_seed``, so every driver sees the same dark
  walls), and a dark surface returns nothing when it is farther than ``dark_range_m`` (0: at
  any range);

and independently a beam reports a **spurious far return**, uniform in
``[spurious_min_m, spurious_max_m]``, with probability ``spurious_share``, whatever it saw.

:func:`draw_masks` gives invalid-return masks (dead sectors + field) for any beam layout
without a world: what a training augmentation needs. The model and the mask drawing live in
:mod:`data_tools.masks` (so that training need not import the simulator); this module re-exports
them and adds the dark surfaces.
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
