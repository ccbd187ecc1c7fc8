"""What a dataset's ``report.json`` records for ``model.json``: the laser and the driving.

The laser (:func:`recorded_laser`): the geometry of most of the dataset's scans, so that the node
can map another laser onto it and warn when they differ (:class:`aisra.artifact.TrainingLaser`).

Each class's velocity as the person drove it, the median recorded twist of its train rows. A
model's ``model.json`` gives the node one ``[linear, angular]`` command per class. When the
labels come from a twist (``--labels cmd_vel`` or ``odom``), the dataset records, per class, the
median ``linear.x`` and ``angular.z`` of the label messages that labelled its train rows, so
the robot drives as fast and turns as sharply as the person did. Joystick labels carry no
velocity: their classes keep :data:`aisra.labels.DEFAULT_VELOCITIES`. The test rows are never
looked at.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

# report.json's "velocities": {"source": ..., "classes": {name: {linear, angular, rows}}}
VELOCITIES_KEY = "velocities"


def class_velocities(
    labels: npt.NDArray[np.str_],
    twist: npt.NDArray[np.float64],
    train: npt.NDArray[np.bool_],
) -> dict[str, dict[str, float | int]]:
    """Per class with train rows: the median ``linear`` (m/s) and ``angular`` (rad/s) of the
    rows' twists (``twist``: ``(n, 2)``, linear.x and angular.z) and how many ``rows`` there were.
    Rows whose twist is not finite are left out."""
    out: dict[str, dict[str, float | int]] = {}
    finite = np.isfinite(twist).all(axis=1)
    for name in sorted(set(labels[train].tolist())):
        rows = train & finite & (labels == name)
        n = int(rows.sum())
        if n == 0:
            continue
        lin, ang = np.median(twist[rows], axis=0)
        out[name] = {"linear": round(float(lin), 4), "angular": round(float(ang), 4), "rows": n}
    return out


def recorded_velocities(report: dict[str, Any]) -> dict[str, list[float]]:
    """The ``[linear, angular]`` per class a dataset's ``report.json`` recorded; {} for joystick
    labels or a dataset written before velocities were recorded."""
    block = report.get(VELOCITIES_KEY)
    if not isinstance(block, dict) or not isinstance(block.get("classes"), dict):
        return {}
    return {
        name: [float(v["linear"]), float(v["angular"])]
        for name, v in block["classes"].items()
        if isinstance(v, dict) and "linear" in v and "angular" in v
    }


def recorded_laser(report: dict[str, Any]) -> dict[str, Any] | None:
    """The laser most of a dataset's scans came from (``report.json``'s first ``geometry`` row),
    as ``model.json``'s ``laser``; None for a dataset without one."""
    rows = report.get("geometry")
    if not isinstance(rows, list) or not rows or not isinstance(rows[0], dict):
        return None
    g = rows[0]
    keys = ("beams", "field_of_view_deg", "range_min", "range_max")
    if any(k not in g for k in keys):
        return None
    laser = {k: g[k] for k in keys}
    total = sum(int(r.get("scans", 0)) for r in rows)
    laser["share_of_scans"] = round(int(g.get("scans", 0)) / total, 4) if total else 1.0
    return laser
