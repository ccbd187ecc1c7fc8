"""The trajectory PNG: the map, the path driven, where it started and where it collided."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aisra.atomic import atomic_path
from sim.engine import COLLISION, STUCK, Episode
from sim.world import World

if TYPE_CHECKING:
    from sim.snapshots import Snapshot

EVENT_STYLES: dict[str, dict[str, Any]] = {
    COLLISION: {"marker": "x", "color": "red", "ms": 7, "mew": 2},
    STUCK: {"marker": "s", "color": "orange", "ms": 5},
}


def draw_map(ax: Any, world: World) -> None:
    """The world's occupancy grid, obstacles dark, in world metres (every figure's background)."""
    x0, x1, y0, y1 = world.extent
    ax.imshow(
        world.occupied,
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap="Greys",
        vmin=0,
        vmax=1.4,
        interpolation="nearest",
    )


def plot_episodes(
    world: World,
    episodes: Sequence[Episode],
    out: Path | str,
    snapshots: Mapping[str, Sequence[Snapshot]] | None = None,
) -> Path:
    """Draw each episode's trajectory over ``world`` (one panel each) and write a PNG.

    ``snapshots`` (driver name: moments, :mod:`sim.snapshots`) are numbered on that driver's
    panel and zoomed into on a row of panels below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(episodes))
    w, h = world.size
    width = 4.6 * n * max(1.0, w / h) ** 0.5
    shown = {k: v for k, v in (snapshots or {}).items() if v}
    if shown:
        (driver, snaps), *_ = shown.items()
        width = max(width, 2.4 * len(snaps))  # a zoomed panel each, side by side
        fig = plt.figure(figsize=(width, 4.8 + 3.0))
        grid = fig.add_gridspec(2, 1, height_ratios=[4.8, 3.0])
        axes = grid[0].subgridspec(1, n).subplots(squeeze=False)
        zoom = grid[1].subgridspec(1, len(snaps)).subplots(squeeze=False)[0]
    else:
        fig, axes = plt.subplots(1, n, figsize=(width, 4.8), squeeze=False)
    for ax, ep in zip(axes[0], episodes, strict=False):
        draw_map(ax, world)
        bounds = [*ep.segments, len(ep.trajectory)]
        for k, (a, b) in enumerate(itertools.pairwise(bounds)):
            seg = ep.trajectory[a:b]
            if len(seg):
                ax.plot(
                    seg[:, 1], seg[:, 2], lw=0.7, color="tab:blue", label="path" if k == 0 else None
                )
                ax.plot(seg[0, 1], seg[0, 2], "o", ms=3, color="tab:green")
        marked = False
        for kind, style in EVENT_STYLES.items():
            events = [e for e in ep.events if e.kind == kind]
            if events:
                xs, ys = [e.x for e in events], [e.y for e in events]
                ax.plot(xs, ys, linestyle="none", label=f"{kind} ({len(events)})", **style)
                marked = True
        s = ep.score()
        ax.set_title(
            f"{ep.driver} in {ep.world}: autonomy {s['autonomy_pct']:.1f}%\n"
            f"{s['distance_m']:.0f} m in {s['elapsed_s'] / 60:.0f} min, "
            f"{s['collisions']} collisions",
            fontsize=9,
        )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        if marked:
            ax.legend(loc="best", fontsize=7, framealpha=0.6)
        if shown and ep.driver == driver:
            from sim.snapshots import draw_snapshots

            draw_snapshots(world, ax, list(zoom), snaps)
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return out
