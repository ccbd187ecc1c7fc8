"""Invalid-return masks drawn from a laser profile's sensor model (numpy only; the one
implementation the simulated laser, :mod:`sim.beam_dropouts`, and the training augmentation,
``aisra-train --augment dropout``, both use).

A :class:`DropoutModel` is the ``model:`` part of a laser profile (:mod:`sim.profile`,
docs/reference/simulator.md "Laser profiles"). Per scan, a beam's return is lost when

- **dead sector**: its bearing lies in one of ``dead_sectors_deg`` (the robot's own body and
  mounts): always invalid;
- **latent field**: a Gaussian field over bearing, ``z_t = ρ·z_{t-1} + √(1-ρ²)·(k ⊛ ε_t)``, with
  ``ε_t`` white noise, ``k`` a circular Gaussian kernel of σ ``bearing_correlation_deg`` with a
  share ``flicker`` of its variance on the beam itself (normalised so that ``z`` has unit
  variance) and ``ρ = time_correlation``, exceeds the beam's threshold
  ``Φ⁻¹(1 − p_beam)``, where ``p_beam`` is ``dropout_by_bearing`` at the beam's bearing. So each
  beam is invalid with probability ``p_beam``; the kernel makes invalid returns contiguous in
  bearing and ``ρ`` makes them persist from scan to scan (an AR(1), i.e. Markov, process per
  beam, correlated across neighbouring beams).

The dark surfaces, glancing surfaces and spurious far returns of the model need a world; they
are the simulated laser's (:mod:`sim.beam_dropouts`, :mod:`sim.laser`). :func:`draw_masks` gives the
masks of dead sectors and field for any beam layout without a world: what a training
augmentation needs.
:func:`parse_model` reads a profile's ``model:`` mapping and :func:`load_model` a profile file
or a built-in profile's name (the YAML files in ``sim/profiles/``, read as data).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError

FORMAT = "aisra-laser-profile/1"
# The built-in profiles ship as package data of sim/ (pyproject.toml); they are read here as
# files, so the training side needs no import of the simulator.
PROFILE_DIR = Path(__file__).resolve().parents[1] / "sim" / "profiles"

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

_NORMAL = NormalDist()


@dataclass(frozen=True)
class DropoutModel:
    """The parameters the simulated laser draws its invalid returns from (see the module)."""

    name: str = "clean"
    # dropout share by bearing: share[k] at bearing start_deg + k·step_deg (nearest wins)
    bearing_start_deg: float = 0.0
    bearing_step_deg: float = 1.0
    dropout_by_bearing: tuple[float, ...] = ()
    time_correlation: float = 0.0  # ρ of the AR(1) latent field, scan to scan
    bearing_correlation_deg: float = 0.0  # σ of the Gaussian kernel along bearing (0: white)
    flicker: float = 0.0  # share of the field's variance that is beam by beam (white)
    dead_sectors_deg: tuple[tuple[float, float], ...] = ()
    dark_share: float = 0.0
    dark_range_m: float = 0.0
    dark_tile_m: float = 0.4
    dark_seed: int = 0
    spurious_share: float = 0.0
    spurious_min_m: float = 2.0
    spurious_max_m: float = 3.5
    noise_std: float | None = None  # m; None keeps the LaserConfig's
    # glancing surfaces: a return whose incidence angle to the surface normal exceeds
    # glancing_deg is lost with probability glancing_share (the simulated laser's, sim.laser)
    glancing_deg: float = 90.0
    glancing_share: float = 0.0

    @property
    def has_field(self) -> bool:
        return any(p > 0 for p in self.dropout_by_bearing)

    @property
    def is_clean(self) -> bool:
        return (
            not self.has_field
            and not self.dead_sectors_deg
            and self.dark_share <= 0
            and self.spurious_share <= 0
            and self.glancing_share <= 0
        )


def _wrap_deg(a: FloatArray) -> FloatArray:
    return (np.asarray(a, dtype=np.float64) + 180.0) % 360.0 - 180.0


def share_at(model: DropoutModel, bearings_deg: FloatArray) -> FloatArray:
    """``dropout_by_bearing`` at each bearing: the nearest tabulated bearing, on the circle.

    Bearings outside the table's field of view (a profile from a 180° laser on a 360° one) take
    the table's mean.
    """
    shares = np.asarray(model.dropout_by_bearing, dtype=np.float64)
    b = np.asarray(bearings_deg, dtype=np.float64)
    if shares.size == 0:
        return np.zeros(b.shape)
    table = model.bearing_start_deg + model.bearing_step_deg * np.arange(shares.size)
    diff = np.abs(_wrap_deg(b[:, None] - table[None, :]))
    nearest = diff.argmin(axis=1)
    out = shares[nearest]
    outside = diff[np.arange(b.size), nearest] > abs(model.bearing_step_deg)
    return np.where(outside, float(shares.mean()), out)


def dead_at(model: DropoutModel, bearings_deg: FloatArray) -> BoolArray:
    """Whether each bearing falls in a dead sector (``[start, end]`` degrees, on the circle)."""
    b = _wrap_deg(bearings_deg)
    dead = np.zeros(b.shape, dtype=bool)
    for lo, hi in model.dead_sectors_deg:
        width = (hi - lo) % 360.0 if hi - lo < 360.0 else 360.0
        dead |= _wrap_deg(b - lo) % 360.0 <= width + 1e-9
    return dead


def _kernel(beams: int, step_deg: float, sigma_deg: float, flicker: float = 0.0) -> FloatArray:
    """Taps ``-h..h`` of a Gaussian kernel along the beams (truncated at 1e-4 of its peak) plus a
    share ``flicker`` of its variance on the beam itself, with unit sum of squares."""
    if sigma_deg <= 0 or beams < 2:
        return np.ones(1)
    h = min(beams // 2, math.ceil(4.3 * sigma_deg / abs(step_deg)))
    lag = np.arange(-h, h + 1) * abs(step_deg)
    k = np.exp(-0.5 * (lag / sigma_deg) ** 2)
    k *= math.sqrt(max(1.0 - flicker, 0.0) / float((k * k).sum()))
    k[h] += math.sqrt(max(flicker, 0.0))
    return np.asarray(k / math.sqrt(float((k * k).sum())), dtype=np.float64)


class DropoutProcess:
    """The dead sectors and the latent field of ``model`` on beams at ``angles`` (rad)."""

    def __init__(self, model: DropoutModel, angles: npt.ArrayLike) -> None:
        a = np.asarray(angles, dtype=np.float64).ravel()
        self.model = model
        self.beams = a.size
        deg = np.degrees(a)
        self.dead: BoolArray = dead_at(model, deg)
        p = np.clip(share_at(model, deg), 0.0, 1.0)
        thr = [math.inf if q <= 0 else -math.inf if q >= 1 else _NORMAL.inv_cdf(1 - q) for q in p]
        self.threshold: FloatArray = np.asarray(thr, dtype=np.float64)
        self.active = model.has_field and self.beams > 0
        step = float(np.degrees(np.median(np.diff(a)))) if self.beams > 1 else 1.0
        self._taps = _kernel(self.beams, step, model.bearing_correlation_deg, model.flicker)
        self._half = (self._taps.size - 1) // 2
        circ = np.zeros(max(self.beams, 1))
        np.add.at(circ, np.arange(-self._half, self._half + 1) % max(self.beams, 1), self._taps)
        self._kfft = np.fft.rfft(circ)  # the same kernel, circular, for many scans at once
        self._white = self._taps.size == 1
        rho = min(max(model.time_correlation, 0.0), 0.9999)
        self.rho = rho
        self._innov = math.sqrt(1.0 - rho * rho)
        self.z: FloatArray | None = None

    def _noise(self, rng: np.random.Generator, n: int | None = None) -> FloatArray:
        shape = (self.beams,) if n is None else (n, self.beams)
        e = rng.standard_normal(shape)
        if self._white:
            return e
        if n is None:  # one scan: a direct circular convolution is faster than the FFT
            h = self._half
            wrapped = np.concatenate([e[self.beams - h :], e, e[:h]]) if h else e
            return np.convolve(wrapped, self._taps, mode="valid")
        return np.fft.irfft(np.fft.rfft(e, axis=-1) * self._kfft, n=self.beams, axis=-1)

    def draw(self, rng: np.random.Generator) -> BoolArray:
        """The next scan's invalid mask (dead sectors and field; not the dark surfaces)."""
        if not self.active:
            return self.dead
        e = self._noise(rng)
        self.z = e if self.z is None else self.rho * self.z + self._innov * e
        return self.dead | (self.z > self.threshold)

    def draw_many(self, n: int, rng: np.random.Generator) -> BoolArray:
        """``n`` consecutive scans' masks, ``(n, beams)``, continuing the process."""
        out = np.empty((n, self.beams), dtype=bool)
        if not self.active:
            out[:] = self.dead
            return out
        e = self._noise(rng, n)
        z = self.z
        for i in range(n):
            z = e[i] if z is None else self.rho * z + self._innov * e[i]
            out[i] = z > self.threshold
        self.z = z
        return out | self.dead

    def reset(self) -> None:
        self.z = None


def draw_masks(
    model: DropoutModel,
    n: int,
    *,
    beams: int = 360,
    angle_min: float = 0.0,
    angle_increment: float | None = None,
    seed: int | np.random.Generator = 0,
    sequence: int = 0,
) -> BoolArray:
    """``n`` invalid-return masks ``(n, beams)`` (True = invalid) from ``model``'s dead sectors
    and latent field, for a laser with that beam layout (angles in radians; default: the full
    circle). ``sequence`` > 0 draws independent runs of that many consecutive scans (persistent
    within a run); 0 draws one run of ``n``. The same seed gives the same masks.
    """
    inc = 2.0 * math.pi / beams if angle_increment is None else angle_increment
    angles = angle_min + inc * np.arange(beams)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    proc = DropoutProcess(model, angles)
    if sequence <= 0:
        return proc.draw_many(n, rng)
    parts = []
    done = 0
    while done < n:
        proc.reset()
        k = min(sequence, n - done)
        parts.append(proc.draw_many(k, rng))
        done += k
    return np.concatenate(parts) if parts else np.zeros((0, beams), dtype=bool)


class BadProfile(Exception):
    """One thing wrong in a profile (the message names it)."""


def _num(v: Any, what: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise BadProfile(f"{what} must be a number, got {v!r}")
    if not lo <= v <= hi:
        raise BadProfile(f"{what} must be in [{lo:g}, {hi:g}], got {v!r}")
    return float(v)


def _map(v: Any, what: str, keys: set[str]) -> dict[str, Any]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise BadProfile(f"{what} must be a mapping, got {type(v).__name__}")
    unknown = sorted(set(map(str, v)) - keys)
    if unknown:
        raise BadProfile(f"unknown key {unknown[0]!r} in {what} (known: {', '.join(sorted(keys))})")
    return v


def parse_model(v: Any, name: str) -> DropoutModel:
    """A :class:`DropoutModel` from a profile's ``model:`` mapping; raises :class:`BadProfile`."""
    keys = {
        "dead_sectors_deg",
        "dropout_by_bearing",
        "time_correlation",
        "bearing_correlation_deg",
        "flicker",
        "dark",
        "spurious",
        "glancing",
        "noise_std_m",
    }
    m = _map(v, "model", keys)
    kw: dict[str, Any] = {"name": name}
    sectors = m.get("dead_sectors_deg") or []
    if not isinstance(sectors, list):
        raise BadProfile("model.dead_sectors_deg must be a list of [start, end] pairs")
    dead = []
    for i, s in enumerate(sectors):
        if not isinstance(s, list) or len(s) != 2:
            raise BadProfile(f"model.dead_sectors_deg[{i}] must be a [start, end] pair, got {s!r}")
        a = _num(s[0], f"model.dead_sectors_deg[{i}][0]", -360, 360)
        b = _num(s[1], f"model.dead_sectors_deg[{i}][1]", -360, 360)
        if b < a:
            raise BadProfile(f"model.dead_sectors_deg[{i}] ends before it starts: {s!r}")
        dead.append((a, b))
    kw["dead_sectors_deg"] = tuple(dead)
    by = _map(
        m.get("dropout_by_bearing"), "model.dropout_by_bearing", {"start_deg", "step_deg", "share"}
    )
    if by:
        shares = by.get("share")
        if not isinstance(shares, list):
            raise BadProfile("model.dropout_by_bearing.share must be a list of shares in [0, 1]")
        kw["dropout_by_bearing"] = tuple(
            _num(x, f"model.dropout_by_bearing.share[{i}]", 0, 1) for i, x in enumerate(shares)
        )
        kw["bearing_start_deg"] = _num(
            by.get("start_deg", 0.0), "model.dropout_by_bearing.start_deg"
        )
        step = _num(by.get("step_deg", 1.0), "model.dropout_by_bearing.step_deg", 1e-6, 360)
        kw["bearing_step_deg"] = step
    kw["time_correlation"] = _num(
        m.get("time_correlation", 0.0), "model.time_correlation", 0, 0.9999
    )
    kw["bearing_correlation_deg"] = _num(
        m.get("bearing_correlation_deg", 0.0), "model.bearing_correlation_deg", 0, 360
    )
    kw["flicker"] = _num(m.get("flicker", 0.0), "model.flicker", 0, 1)
    dark = _map(m.get("dark"), "model.dark", {"share", "range_m", "tile_m", "seed"})
    kw["dark_share"] = _num(dark.get("share", 0.0), "model.dark.share", 0, 1)
    kw["dark_range_m"] = _num(dark.get("range_m", 0.0), "model.dark.range_m", 0)
    kw["dark_tile_m"] = _num(dark.get("tile_m", 0.4), "model.dark.tile_m", 1e-3)
    seed = dark.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BadProfile(f"model.dark.seed must be an integer ≥ 0, got {seed!r}")
    kw["dark_seed"] = seed
    sp = _map(m.get("spurious"), "model.spurious", {"share", "min_m", "max_m"})
    kw["spurious_share"] = _num(sp.get("share", 0.0), "model.spurious.share", 0, 1)
    kw["spurious_min_m"] = _num(sp.get("min_m", 2.0), "model.spurious.min_m", 0)
    kw["spurious_max_m"] = _num(sp.get("max_m", 3.5), "model.spurious.max_m", kw["spurious_min_m"])
    gl = _map(m.get("glancing"), "model.glancing", {"angle_deg", "share"})
    kw["glancing_deg"] = _num(gl.get("angle_deg", 90.0), "model.glancing.angle_deg", 0, 90)
    kw["glancing_share"] = _num(gl.get("share", 0.0), "model.glancing.share", 0, 1)
    noise = m.get("noise_std_m")
    kw["noise_std"] = None if noise is None else _num(noise, "model.noise_std_m", 0, 1)
    return DropoutModel(**kw)


def builtin_profiles() -> list[str]:
    """The names of the built-in laser profiles (``sim/profiles/NAME.yaml``)."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_model(spec: Path | str) -> DropoutModel:
    """The sensor model of a laser profile: a YAML path or a built-in name (``lds01``,
    ``clean``). Anything wrong is one :class:`AisraError` line."""
    import yaml

    text = str(spec)
    path = Path(text)
    if not path.exists():
        if "/" in text or "\\" in text or path.suffix in (".yaml", ".yml"):
            raise AisraError("no such laser profile file", path)
        if text not in builtin_profiles():
            raise AisraError(
                f"unknown laser profile {text!r}: not a file, and the built-in ones are "
                f"{', '.join(builtin_profiles())}"
            )
        path = PROFILE_DIR / f"{text}.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError, IsADirectoryError):
        raise AisraError("bad laser profile: not a YAML file", path) from None
    except OSError as e:
        raise AisraError(f"cannot read: {e.strerror or e}", path) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or "model" not in data:
        raise AisraError(f"bad laser profile: expected format {FORMAT!r} with a model", path)
    name = data.get("name")
    try:
        return parse_model(data["model"], str(name) if name else path.stem)
    except BadProfile as e:
        raise AisraError(f"bad laser profile: {e}", path) from None


__all__ = [
    "FORMAT",
    "PROFILE_DIR",
    "BadProfile",
    "DropoutModel",
    "DropoutProcess",
    "builtin_profiles",
    "dead_at",
    "draw_masks",
    "load_model",
    "parse_model",
    "share_at",
]
