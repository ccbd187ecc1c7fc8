"""``aisra-sim laser-profile``: fit a laser profile to real bags (registered by :mod:`sim.cli`),
and the ``--laser-profile`` option's resolution for ``record``, ``drive``, ``speed``, ``suite``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from aisra.cli import add_command
from aisra.errors import AisraError
from sim.laser import LaserConfig
from sim.profile import DEFAULT_DARK_RANGE, DEFAULT_DARK_SHARE


def laser_config(spec: str | None, base: LaserConfig | None = None) -> LaserConfig:
    """``base`` (default: the plain LDS-01 model) with the profile ``spec`` (a YAML path or a
    built-in name) applied; ``None`` leaves it unchanged."""
    from sim.profile import apply_profile, load_profile

    base = base or LaserConfig()
    return base if not spec else apply_profile(base, load_profile(spec))


def add_profile_command(sub: Any) -> argparse.ArgumentParser:
    p = add_command(
        sub,
        "laser-profile",
        cmd_laser_profile,
        help="fit a laser profile (invalid returns, noise, layout) to real bags",
    )
    p.add_argument("bags", nargs="+", metavar="BAG", help="ROS 1 .bag files or ROS 2 bag folders")
    p.add_argument("-o", "--output", required=True, help="the profile YAML to write (new)")
    p.add_argument("--name", help="the profile's name (default: the output's stem)")
    p.add_argument("--description", default="", help="a line saying what laser this is")
    p.add_argument("--topic", default="/scan", help="the LaserScan topic (default /scan)")
    p.add_argument(
        "--odom-topic",
        default="/odom",
        help="odometry, to find scans taken standing still (noise); '' for none",
    )
    p.add_argument(
        "--dark-share",
        type=float,
        default=DEFAULT_DARK_SHARE,
        help="share of surfaces that are dark in simulation (not measurable from scans alone)",
    )
    p.add_argument(
        "--dark-range",
        type=float,
        default=DEFAULT_DARK_RANGE,
        help="m beyond which a dark surface returns nothing (0: at any range)",
    )
    return p


def cmd_laser_profile(args: argparse.Namespace) -> int:
    from sim.profile import profile_from_bags, save_profile

    out = Path(args.output)
    if out.exists():
        raise AisraError("exists already; not overwriting", out)
    if out.suffix not in (".yaml", ".yml"):
        raise AisraError("the profile must be a .yaml or .yml file", out)
    profile = profile_from_bags(
        args.bags,
        name=args.name or out.stem,
        topic=args.topic,
        odom_topic=args.odom_topic or None,
        dark_share=args.dark_share,
        dark_range_m=args.dark_range,
        description=args.description,
    )
    save_profile(profile, out)
    st = profile.statistics or {}
    summary = {
        "profile": str(out),
        "name": profile.name,
        "scans": st.get("scans"),
        "beams": st.get("beams"),
        "scan_rate_hz": profile.scan_rate_hz,
        "invalid_share": st.get("invalid_share"),
        "invalid_runs_beams": {k: st["invalid_runs_beams"][k] for k in ("median", "p90")},
        "persistence": st.get("persistence"),
        "always_invalid_beams": st["always_invalid"]["beams"],
        "spurious_far_share": st["spurious_far"]["share"],
        "noise_std_m": st["noise"]["std_m"],
    }
    print(json.dumps(summary))
    return 0


__all__ = ["add_profile_command", "cmd_laser_profile", "laser_config"]
