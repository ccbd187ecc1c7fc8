"""Fit, evaluate, export and run the learned forward models of the laser (:mod:`aisra.forward`).

A study, not the product: measured against the copy and rigid baselines, none of these beat
``forward_rigid`` (docs/reference/node.md), so the node ships rigid (``forward_model: rigid``) and
the learned models, their ONNX runner (:class:`OnnxForward`, :func:`load_forward`) and the copy
baseline (:class:`CopyForward`) live here, for :mod:`studies.forward_eval` and
:mod:`studies.laser_outages`.

Self-supervised: any sequence of scans with a motion source (the simulator's commands, or a
bag's ``/odom`` or ``/cmd_vel``) is training data, the target being the next scan.

The learned model (:class:`ESNForward`) is a leaky-integrator reservoir (:mod:`training.esn`'s
``make_reservoir``) driven by the min-pooled scan and the command, with a ridge readout in
float64 predicting the change to the next scan on every beam::

    u(n) = [pool(s(n)) / range_max, v(n) / v_max, ω(n) / ω_max]
    x(n) = (1 − a) x(n−1) + a tanh(W_in u(n) + W x(n−1) + b)
    ŝ(n+1) = clip(base(n) + W_out [x(n); 1])

``base`` is ``s(n)`` (``base_kind="copy"``, the default: the reservoir learns the whole change)
or the rigid-motion prediction (``"rigid"``: it learns a correction to the geometry). The
targets ``s(n+1) − base(n)`` are clipped to ``±target_clip`` (a lost return or revealed space is
not averaged into a bias), ``ridge`` is large (the states are many, the beams are 360). Fed back
on its own predictions, ``ŝ`` replaces ``s`` from the second step on. ``readout="rls"`` learns
``W_out`` on-line instead, by recursive least squares with forgetting (:class:`aisra.rls.RLS`,
the readout the robot adapts on-line; ``P(0) = I / ridge``), one sample at a time through the
training stream in time order, and keeps the weights it ends with.

:class:`MLPForward` is the small network: a torch MLP on the same input ``u(n)`` (no state)
predicting the same clipped change over the same ``base``, trained by Adam on mean squared error;
its weights are copied to numpy to predict.

:func:`evaluate` rolls every predictor out from every start of the held-out time blocks, fed
back for 1, 2, 5, 10 and 25 steps, and reports per-beam absolute error (median, p90, m; over
the beams where the true scan has a return) and the share of front-sector beams whose error
flips the stop-zone decision (nearer than ``stop_distance``, predicted against true).
:func:`rotation_agreement` checks a recording's motion source against its scans (does the
laser turn as the odometry says?), which the rigid base depends on.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.artifact import FORWARD_MODEL_KINDS, MODEL_JSON, MODEL_ONNX, sha256_file
from aisra.atomic import write_json
from aisra.errors import ModelError
from aisra.forward import MIN_PREDICTED_RANGE, rigid_predict
from aisra.labels import BURGER_MAX_ANGULAR, BURGER_MAX_LINEAR
from aisra.scan import canonical_angles
from aisra.settings import Settings
from training.esn import make_reservoir, pool_index

FloatArray = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]
FORWARD_SCHEMA_VERSION = 1
FORWARD_COPY = "forward_copy"
FORWARD_ESN = "forward_esn"
assert FORWARD_MODEL_KINDS == (FORWARD_COPY, "forward_rigid", FORWARD_ESN)
# ONNX names of a forward_esn step graph.
RANGES_IN = "ranges"
BASE_IN = "base"  # the prediction the reservoir's readout corrects (copy or rigid), [1, beams]
COMMAND_IN = "command"
STATE_IN = "state"
NEXT_OUT = "next_ranges"
STATE_OUT = "state_out"
HORIZONS: tuple[int, ...] = (1, 2, 5, 10, 25)


@dataclass
class ScanSequence:
    """Scans ``(n, B)`` (m, invalid = ``range_max``), the command executed after each ``(n, 2)``
    and where a new segment starts (an intervention, a gap, a held-out block)."""

    name: str
    scans: FloatArray
    commands: FloatArray
    starts: npt.NDArray[np.bool_]
    period: float
    range_max: float
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.scans)

    def take(self, mask: npt.NDArray[np.bool_]) -> ScanSequence:
        """The rows in ``mask``; a row after a dropped one starts a segment."""
        idx = np.flatnonzero(mask)
        starts = self.starts[idx].copy()
        if len(idx):
            starts[0] = True
            starts[1:] |= np.diff(idx) > 1
        return ScanSequence(
            self.name,
            self.scans[idx],
            self.commands[idx],
            starts,
            self.period,
            self.range_max,
            dict(self.info),
        )


def segment_ends(starts: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
    """For each row, the index of the last row of its segment."""
    n = len(starts)
    begin = np.flatnonzero(starts)
    end = np.r_[begin[1:], n] - 1
    which = np.cumsum(starts) - 1
    result: npt.NDArray[np.int64] = end[which]
    return result


def block_split(
    seq: ScanSequence, block_seconds: float = 20.0, every: int = 4, offset: int = 3
) -> tuple[ScanSequence, ScanSequence]:
    """Time blocks of ``block_seconds``: every ``every``-th (from ``offset``) is held out."""
    per_block = max(1, round(block_seconds / seq.period))
    block = np.arange(len(seq)) // per_block
    test = block % every == offset % every
    train, held = seq.take(~test), seq.take(test)
    # every block starts afresh (no state carried across a held-out boundary)
    held.starts |= np.r_[True, np.diff(block[test]) != 0]
    train.starts |= np.r_[True, np.diff(block[~test]) != 0]
    return train, held


# -- data ---------------------------------------------------------------------------------


def from_bag(path: Path | str, motion: str = "odom", beams: int = 360) -> ScanSequence:
    """A recording's scans and, at each scan, the latest ``motion`` twist (``odom`` or
    ``cmd_vel``); a gap of more than 3 scan periods starts a segment."""
    from data_tools.extract import ExtractOptions, read_bag
    from data_tools.labelsource import LabelOptions

    opts = ExtractOptions(labels=LabelOptions(kind=motion), beams=beams)  # type: ignore[arg-type]
    data = read_bag(Path(path), Path(path).name, opts, quiet=True)
    stamps = data.scans.stamps
    geom = next(iter(data.scans.geometries))
    range_max = float(geom.range_max)
    lab = data.labels
    order = np.argsort(stamps, kind="stable")
    stamps = stamps[order]
    r = data.scans.ranges[order].astype(np.float64)
    j = np.searchsorted(lab["stamp_ns"].to_numpy(), stamps, side="right") - 1
    ok = j >= 0
    lin = np.where(ok, lab["linear_x"].to_numpy()[np.maximum(j, 0)], 0.0)
    ang = np.where(ok, lab["angular_z"].to_numpy()[np.maximum(j, 0)], 0.0)
    period = float(np.median(np.diff(stamps))) * 1e-9
    gaps = np.r_[True, np.diff(stamps) * 1e-9 > 3 * period]
    seq = ScanSequence(
        Path(path).name,
        r,
        np.c_[lin, ang],
        gaps | ~ok,
        period,
        range_max,
        {"motion": motion, "scans": len(r)},
    )
    return seq.take(ok)


# -- the learned model --------------------------------------------------------------------


class _ScanInput:
    """What the learned models share: the input ``u(n)`` and the base they correct."""

    index_: npt.NDArray[np.int64]
    range_max_: float
    period_: float
    max_linear: float
    max_angular: float
    base_kind: str

    def inputs(self, s: FloatArray, cmd: FloatArray) -> FloatArray:
        pooled = s[:, self.index_].min(axis=2) / self.range_max_
        return np.hstack([pooled, cmd[:, :1] / self.max_linear, cmd[:, 1:2] / self.max_angular])

    def base(self, s: FloatArray, cmd: FloatArray) -> FloatArray:
        """What the model corrects: the rigid-motion prediction, or the current scan."""
        if self.base_kind == "rigid":
            return rigid_predict(s, cmd[:, 0], cmd[:, 1], self.period_, self.range_max_)
        return s


class ESNForward(_ScanInput):
    """The reservoir forward model (module docstring). ``fit`` on a :class:`ScanSequence`."""

    def __init__(
        self,
        units: int = 300,
        leak: float = 0.5,
        spectral_radius: float = 0.9,
        input_scaling: float = 1.0,
        bias_scaling: float = 0.2,
        density: float = 0.1,
        ridge: float = 3000.0,
        pool: int = 36,
        washout: int = 5,
        seed: int = 0,
        base_kind: str = "copy",
        target_clip: float = 0.3,
        max_linear: float = BURGER_MAX_LINEAR,
        max_angular: float = BURGER_MAX_ANGULAR,
        readout: str = "ridge",
        forgetting: float = 0.9995,
    ) -> None:
        if readout not in ("ridge", "rls"):
            raise ValueError(f"readout must be ridge or rls, got {readout!r}")
        self.readout_kind, self.forgetting = readout, forgetting
        self.units, self.leak, self.spectral_radius = units, leak, spectral_radius
        self.input_scaling, self.bias_scaling, self.density = input_scaling, bias_scaling, density
        self.ridge, self.pool, self.washout, self.seed = ridge, pool, washout, seed
        self.max_linear, self.max_angular = max_linear, max_angular
        self.base_kind = base_kind
        self.target_clip = target_clip

    def params(self) -> dict[str, Any]:
        keys = (
            "units",
            "leak",
            "spectral_radius",
            "input_scaling",
            "bias_scaling",
            "density",
            "ridge",
            "pool",
            "washout",
            "seed",
            "max_linear",
            "max_angular",
            "base_kind",
            "target_clip",
            "forgetting",
        )
        return {k: getattr(self, k) for k in keys} | {"readout": self.readout_kind}

    # the pieces of one step, batched over rows
    def features(self, x: FloatArray) -> FloatArray:
        """The readout's input: the state and a constant."""
        return np.hstack([x, np.ones((len(x), 1))])

    def update(self, x: FloatArray, s: FloatArray, cmd: FloatArray) -> FloatArray:
        drive = self.inputs(s, cmd) @ self.W_in_.T + self.b_
        result: FloatArray = (1 - self.leak) * x + self.leak * np.tanh(drive + x @ self.W_.T)
        return result

    def readout(self, x: FloatArray, s: FloatArray, cmd: FloatArray) -> FloatArray:
        out: FloatArray = self.base(s, cmd) + self.features(x) @ self.W_out_
        return np.clip(out, MIN_PREDICTED_RANGE, self.range_max_)

    def states(self, seq: ScanSequence) -> FloatArray:
        """Teacher-forced states ``x(n)`` (after scan n and command n)."""
        x = np.zeros((1, self.units))
        out = np.empty((len(seq), self.units))
        for i in range(len(seq)):
            if seq.starts[i]:
                x = np.zeros((1, self.units))
            x = self.update(x, seq.scans[i : i + 1], seq.commands[i : i + 1])
            out[i] = x[0]
        return out

    def fit(self, seqs: Sequence[ScanSequence]) -> ESNForward:
        beams = seqs[0].scans.shape[1]
        self.beams_ = beams
        self.range_max_ = float(seqs[0].range_max)
        self.period_ = float(seqs[0].period)
        self.index_ = pool_index(beams, self.pool)
        self.W_, self.W_in_, self.b_ = make_reservoir(
            self.units,
            len(self.index_) + 2,
            spectral_radius=self.spectral_radius,
            density=self.density,
            input_scaling=self.input_scaling,
            bias_scaling=self.bias_scaling,
            seed=self.seed,
        )
        A = None
        B = None
        rows = 0
        rls = None
        if self.readout_kind == "rls":
            from aisra.rls import RLS

            rls = RLS(np.zeros((self.units + 1, beams)), self.forgetting, float(self.ridge))
        for seq in seqs:
            X = self.states(seq)
            i = training_rows(seq, self.washout)
            Z = self.features(X[i])
            # clipped: a lost return or revealed space is not something to average into a bias
            D = np.clip(
                seq.scans[i + 1] - self.base(seq.scans[i], seq.commands[i]),
                -self.target_clip,
                self.target_clip,
            )
            rows += len(i)
            if rls is not None:
                for z, d in zip(Z, D, strict=True):
                    rls.update(z, d)
                continue
            A = Z.T @ Z if A is None else A + Z.T @ Z
            B = Z.T @ D if B is None else B + Z.T @ D
        self.rows_fitted_ = rows
        if rls is not None:
            self.W_out_ = np.asarray(rls.W, dtype=np.float64)
            return self
        assert A is not None and B is not None
        pen = np.full(len(A), float(self.ridge))
        pen[-1] = 0.0
        A[np.diag_indices_from(A)] += pen
        self.W_out_ = np.asarray(np.linalg.solve(A, B), dtype=np.float64)
        return self


def training_rows(seq: ScanSequence, washout: int) -> npt.NDArray[np.int64]:
    """The rows with a next scan in their segment, ``washout`` rows or more into it."""
    end = segment_ends(seq.starts)
    n = np.arange(len(seq))
    since = n - np.maximum.accumulate(np.where(seq.starts, n, 0))
    rows: npt.NDArray[np.int64] = np.flatnonzero((n < end) & (since >= washout))
    return rows


class MLPForward(_ScanInput):
    """The small network (module docstring): ``u(n)`` → ``hidden`` ReLU layers → the change
    over ``base`` on every beam. No state: :meth:`states` and :meth:`update` carry nothing."""

    def __init__(
        self,
        hidden: tuple[int, ...] = (128, 128),
        pool: int = 36,
        base_kind: str = "rigid",
        target_clip: float = 0.1,
        epochs: int = 60,
        batch_size: int = 256,
        lr: float = 1e-3,
        weight_decay: float = 1e-5,
        seed: int = 0,
        max_linear: float = BURGER_MAX_LINEAR,
        max_angular: float = BURGER_MAX_ANGULAR,
    ) -> None:
        self.hidden, self.pool = hidden, pool
        self.base_kind, self.target_clip = base_kind, target_clip
        self.epochs, self.batch_size = epochs, batch_size
        self.lr, self.weight_decay = lr, weight_decay
        self.seed, self.max_linear, self.max_angular = seed, max_linear, max_angular
        self.units = 0

    def states(self, seq: ScanSequence) -> FloatArray:
        return np.zeros((len(seq), 0))

    def update(self, x: FloatArray, s: FloatArray, cmd: FloatArray) -> FloatArray:
        return np.zeros((len(s), 0))

    def readout(self, x: FloatArray, s: FloatArray, cmd: FloatArray) -> FloatArray:
        h = self.inputs(s, cmd)
        for i, (w, b) in enumerate(self.layers_):
            h = h @ w + b
            if i < len(self.layers_) - 1:
                h = np.maximum(h, 0.0)
        return np.clip(self.base(s, cmd) + h, MIN_PREDICTED_RANGE, self.range_max_)

    def fit(self, seqs: Sequence[ScanSequence]) -> MLPForward:
        import torch
        from torch import nn

        from training.estimator import torch_threads

        self.beams_ = seqs[0].scans.shape[1]
        self.range_max_ = float(seqs[0].range_max)
        self.period_ = float(seqs[0].period)
        self.index_ = pool_index(self.beams_, self.pool)
        U, D = [], []
        for seq in seqs:
            i = training_rows(seq, 0)
            s, c = seq.scans[i], seq.commands[i]
            U.append(self.inputs(s, c))
            D.append(
                np.clip(seq.scans[i + 1] - self.base(s, c), -self.target_clip, self.target_clip)
            )
        u = torch.tensor(np.vstack(U), dtype=torch.float32)
        d = torch.tensor(np.vstack(D), dtype=torch.float32)
        torch.manual_seed(self.seed)
        sizes = (u.shape[1], *self.hidden, self.beams_)
        mods: list[nn.Module] = []
        for k in range(len(sizes) - 1):
            mods.append(nn.Linear(sizes[k], sizes[k + 1]))
            if k < len(sizes) - 2:
                mods.append(nn.ReLU())
        net = nn.Sequential(*mods)
        opt = torch.optim.Adam(net.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        gen = torch.Generator().manual_seed(self.seed)
        with torch_threads(1):
            for _ in range(self.epochs):
                for idx in torch.randperm(len(u), generator=gen).split(self.batch_size):
                    opt.zero_grad()
                    loss = torch.mean((net(u[idx]) - d[idx]) ** 2)
                    loss.backward()
                    opt.step()
        self.layers_ = [
            (
                m.weight.detach().numpy().T.astype(np.float64),
                m.bias.detach().numpy().astype(np.float64),
            )
            for m in net
            if isinstance(m, nn.Linear)
        ]
        self.rows_fitted_ = len(u)
        self.final_loss_ = float(loss.detach())
        return self


LearnedForward = ESNForward | MLPForward


# -- evaluation ---------------------------------------------------------------------------


def rollouts(
    predictor: str | LearnedForward, seq: ScanSequence, horizon: int
) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Predictions ``(H, N, B)`` fed back for ``horizon`` steps from each of ``N`` starts
    (every row with ``horizon`` more rows in its segment); returns them and the start rows.
    ``predictor``: ``"copy"``, ``"rigid"`` or a fitted :class:`ESNForward` (its state
    teacher-forced on the real scans up to the start) or :class:`MLPForward`."""
    end = segment_ends(seq.starts)
    t0 = np.flatnonzero(np.arange(len(seq)) + horizon <= end)
    out = np.empty((horizon, len(t0), seq.scans.shape[1]))
    s = seq.scans[t0]
    x = None
    if not isinstance(predictor, str):
        X = predictor.states(seq)
        x = np.where(seq.starts[t0][:, None], 0.0, X[np.maximum(t0 - 1, 0)])
    for h in range(horizon):
        cmd = seq.commands[t0 + h]
        if not isinstance(predictor, str):
            assert x is not None
            x = predictor.update(x, s, cmd)
            nxt = predictor.readout(x, s, cmd)
        elif predictor == "rigid":
            nxt = rigid_predict(s, cmd[:, 0], cmd[:, 1], seq.period, seq.range_max)
        else:
            nxt = s
        out[h] = nxt
        s = nxt
    return out, t0


def rotation_agreement(
    seq: ScanSequence, max_shift_deg: int = 30, lag: int = 0
) -> dict[str, float]:
    """Whether the motion source's turning is the laser's: per pair of consecutive scans, the
    rotation (whole canonical beams, within ``±max_shift_deg``) that best matches them (median
    |Δ| over beams with a return in both), against ``ω·period`` from the commands. Returns the
    total |turn| of each (rad), their correlation and the least-squares slope of scan-matched on
    commanded rotation (≈ 1 when they agree; a forward translation biases it a little). ``lag``:
    compare with the command ``lag`` scans later (a motion source late or early)."""
    b = seq.scans.shape[1]
    step = 2 * math.pi / b
    ok = ~seq.starts[1:]
    a, nxt = seq.scans[:-1][ok], seq.scans[1:][ok]
    seen_next = nxt < seq.range_max - 1e-6
    shifts = np.arange(-round(max_shift_deg * b / 360), round(max_shift_deg * b / 360) + 1)
    err = np.full((len(shifts), len(a)), np.inf)
    for i, k in enumerate(shifts):
        moved = np.roll(a, -k, axis=1)
        both = seen_next & (moved < seq.range_max - 1e-6)
        d = np.where(both, np.abs(moved - nxt), np.nan)
        enough = both.sum(axis=1) >= b // 8
        with np.errstate(all="ignore"):
            med = np.nanmedian(d[enough], axis=1) if enough.any() else np.zeros(0)
        err[i, enough] = med
    found = np.isfinite(err).any(axis=0)
    scan = shifts[np.argmin(err, axis=0)][found] * step
    shifted = np.roll(seq.commands[:, 1], -lag)[:-1]
    cmd = shifted[ok][found] * seq.period
    corr = float(np.corrcoef(scan, cmd)[0, 1]) if len(cmd) > 2 and cmd.std() > 0 else math.nan
    slope = float(scan @ cmd / (cmd @ cmd)) if cmd @ cmd > 0 else math.nan
    return {
        "pairs": int(found.sum()),
        "commanded_turn_rad": float(np.abs(cmd).sum()),
        "scan_matched_turn_rad": float(np.abs(scan).sum()),
        "correlation": corr,
        "slope": slope,
    }


def front_mask(beams: int, half_angle: float = Settings().stop_half_angle) -> npt.NDArray[np.bool_]:
    a = canonical_angles(beams)
    return np.abs(np.mod(a + math.pi, 2 * math.pi) - math.pi) <= half_angle + 1e-9


def evaluate(
    seqs: Sequence[ScanSequence],
    models: dict[str, LearnedForward] | None = None,
    horizons: Sequence[int] = HORIZONS,
    stop_distance: float = Settings().stop_distance,
) -> dict[str, dict[str, dict[str, float]]]:
    """``{predictor: {horizon: {median_m, p90_m, mean_m, stop_flip_share, beams}}}`` for the
    copy and rigid baselines and each of ``models``."""
    H = max(horizons)
    result: dict[str, dict[str, dict[str, float]]] = {}
    predictors: dict[str, str | LearnedForward] = {"copy": "copy", "rigid": "rigid"}
    predictors.update(models or {})
    for name, predictor in predictors.items():
        errs: dict[int, list[FloatArray]] = {h: [] for h in horizons}
        flips: dict[int, list[FloatArray]] = {h: [] for h in horizons}
        for seq in seqs:
            pred, t0 = rollouts(predictor, seq, H)
            front = front_mask(seq.scans.shape[1])
            for h in horizons:
                true = seq.scans[t0 + h]
                seen = true < seq.range_max - 1e-6  # beams with a return (not "nothing seen")
                errs[h].append(np.abs(pred[h - 1] - true)[seen])
                flip = (pred[h - 1][:, front] < stop_distance) != (true[:, front] < stop_distance)
                flips[h].append(flip.ravel().astype(np.float64))
        result[name] = {}
        for h in horizons:
            e = np.concatenate(errs[h]) if errs[h] else np.zeros(0)
            f = np.concatenate(flips[h]) if flips[h] else np.zeros(0)
            result[name][str(h)] = {
                "median_m": float(np.median(e)) if len(e) else math.nan,
                "p90_m": float(np.quantile(e, 0.9)) if len(e) else math.nan,
                "mean_m": float(e.mean()) if len(e) else math.nan,
                "stop_flip_share": float(f.mean()) if len(f) else math.nan,
                "beams": len(e),
            }
    return result


def plot_errors(results: dict[str, dict[str, dict[str, dict[str, float]]]], path: Path) -> Path:
    """One column per data set: median (top) and p90 (bottom) error against horizon, one line
    per predictor (baselines dashed), log-log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    fig, axes = plt.subplots(2, n, figsize=(4.6 * n, 7), squeeze=False, sharex=True)
    for col, (title, res) in enumerate(results.items()):
        for row, (key, what) in enumerate((("median_m", "median"), ("p90_m", "p90"))):
            ax = axes[row][col]
            for i, (name, by_h) in enumerate(res.items()):
                hs = [int(h) for h in by_h]
                style = "--" if name in ("copy", "rigid") else "-"
                marker = "s" if name.endswith("+rigid") or name == "rigid" else "o"
                ax.plot(
                    hs,
                    [max(by_h[str(h)][key], 1e-3) for h in hs],
                    style,
                    marker=marker,
                    color=f"C{i}",
                    label=name,
                    lw=2.2 if name in ("copy", "rigid") else 1.2,
                )
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_ylabel(f"per-beam |error| {what} (m)")
            ax.set_title(title if row == 0 else "", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
            if row == 1:
                ax.set_xlabel("horizon (steps fed back)")
    axes[0][0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# -- running an exported model, and the copy baseline ---------------------------------------


@dataclass
class CopyForward:
    """The next scan equals the current one."""

    beams: int = 360
    period: float = 0.2
    range_max: float = 3.5
    kind: str = FORWARD_COPY

    def reset(self) -> None:
        pass

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32:
        return np.clip(np.asarray(ranges, dtype=np.float32), MIN_PREDICTED_RANGE, self.range_max)


class OnnxForward:
    """A ``forward_esn`` directory: ``model.onnx`` (one step, state in and out) + ``model.json``."""

    kind = FORWARD_ESN

    def __init__(self, model_dir: Path | str, meta: dict[str, Any]) -> None:
        import onnxruntime as ort

        path = Path(model_dir) / MODEL_ONNX
        if not path.is_file():
            raise ModelError("no model.onnx here", path)
        if sha256_file(path) != meta.get("onnx_sha256"):
            raise ModelError("SHA-256 does not match model.json's onnx_sha256", path)
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.beams = int(meta["beams"])
        self.period = float(meta["period"])
        self.range_max = float(meta["range_max"])
        self.base = str(meta.get("base", "copy"))
        if self.base not in ("copy", "rigid"):
            raise ModelError(f"forward model base must be copy or rigid, got {self.base!r}", path)
        shape = meta["state"]["shape"]
        self.state_shape = tuple(int(d) for d in shape)
        self.state = np.zeros(self.state_shape, dtype=np.float32)

    def reset(self) -> None:
        self.state = np.zeros(self.state_shape, dtype=np.float32)

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32:
        row = np.asarray(ranges, dtype=np.float32).reshape(1, self.beams)
        cmd = np.array([[linear, angular]], dtype=np.float32)
        base = (
            rigid_predict(row, linear, angular, self.period, self.range_max).astype(np.float32)
            if self.base == "rigid"
            else row
        )
        feed = {RANGES_IN: row, BASE_IN: base, COMMAND_IN: cmd, STATE_IN: self.state}
        nxt, new = self.session.run([NEXT_OUT, STATE_OUT], feed)
        if np.isfinite(new).all():
            self.state = new
        out: F32 = np.clip(
            np.nan_to_num(nxt[0], nan=MIN_PREDICTED_RANGE), MIN_PREDICTED_RANGE, self.range_max
        )
        return out


def read_forward_meta(model_dir: Path | str) -> dict[str, Any]:
    """``model.json`` of a forward model, checked; :class:`ModelError` for anything else."""
    path = Path(model_dir) / MODEL_JSON
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError("no model.json here", path) from None
    except (OSError, json.JSONDecodeError) as e:
        raise ModelError(f"cannot read: {e}", path) from None
    if not isinstance(meta, dict) or meta.get("kind") not in FORWARD_MODEL_KINDS:
        kind = meta.get("kind", "mlp") if isinstance(meta, dict) else None
        raise ModelError(
            f"model kind {kind!r} is not a forward model of the laser "
            f"({', '.join(FORWARD_MODEL_KINDS)}); a policy goes in model_dir",
            path,
        )
    if meta.get("schema_version") != FORWARD_SCHEMA_VERSION:
        raise ModelError(f"forward schema_version must be {FORWARD_SCHEMA_VERSION}", path)
    for key in ("beams", "period", "range_max"):
        value = meta.get(key)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ModelError(f"forward model {key} must be a positive number, got {value!r}", path)
    if meta["kind"] == FORWARD_ESN and not isinstance(meta.get("state"), dict):
        raise ModelError("a forward_esn model needs a state", path)
    return meta


def load_forward(model_dir: Path | str) -> OnnxForward:
    """The learned forward model in a ``forward_esn`` directory (what :func:`export` writes)."""
    meta = read_forward_meta(model_dir)
    if meta["kind"] != FORWARD_ESN:
        raise ModelError(
            f"model kind {meta['kind']!r}: only a learned forward model ({FORWARD_ESN}) is "
            "loaded from a directory; the baselines are CopyForward and aisra.forward.RigidForward",
            Path(model_dir) / MODEL_JSON,
        )
    return OnnxForward(model_dir, meta)


# -- export -------------------------------------------------------------------------------

PARITY_TOLERANCE = 1e-3  # m, float32 onnxruntime against the float64 reference, fed back


def _step_module(model: ESNForward) -> Any:
    import torch
    from torch import nn

    def f32(a: Any) -> torch.Tensor:
        return torch.tensor(np.asarray(a), dtype=torch.float32)

    class ForwardStep(nn.Module):
        W: torch.Tensor
        W_in: torch.Tensor
        b: torch.Tensor
        W_out: torch.Tensor
        index: torch.Tensor
        cmd_scale: torch.Tensor

        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("index", torch.tensor(model.index_.reshape(-1), dtype=torch.long))
            self.register_buffer("W", f32(model.W_.T))
            self.register_buffer("W_in", f32(model.W_in_.T))
            self.register_buffer("b", f32(model.b_))
            self.register_buffer("W_out", f32(model.W_out_))
            self.register_buffer("cmd_scale", f32([1 / model.max_linear, 1 / model.max_angular]))
            self.sectors, self.width = model.index_.shape
            self.rmax = float(model.range_max_)
            self.leak = float(model.leak)

        def forward(self, ranges: Any, base: Any, command: Any, state: Any) -> tuple[Any, Any]:
            s = ranges
            pooled = s[:, self.index].reshape(1, self.sectors, self.width).amin(dim=2) / self.rmax
            c = command * self.cmd_scale
            u = torch.cat([pooled, c], dim=1)
            x = (1 - self.leak) * state + self.leak * torch.tanh(
                u @ self.W_in + self.b + state @ self.W
            )
            z = torch.cat([x, torch.ones(1, 1)], dim=1)
            nxt = torch.clamp(base + z @ self.W_out, MIN_PREDICTED_RANGE, self.rmax)
            return nxt, x

    return ForwardStep().eval()


def onnx_bytes(model: ESNForward) -> bytes:
    import torch

    from training.export import torch_to_onnx

    graph = _step_module(model)
    b = model.beams_
    example = (torch.zeros(1, b), torch.zeros(1, b), torch.zeros(1, 2), torch.zeros(1, model.units))
    inputs, outputs = [RANGES_IN, BASE_IN, COMMAND_IN, STATE_IN], [NEXT_OUT, STATE_OUT]
    return torch_to_onnx(graph, example, inputs, outputs)


def fed_back_parity(
    model_dir: Path, model: ESNForward, seq: ScanSequence, steps: int = 25, starts: int = 8
) -> dict[str, Any]:
    """onnxruntime against the reference on ``starts`` sequences, each warmed up on real scans
    then fed back on its own predictions for ``steps`` steps."""
    runner = OnnxForward(model_dir, read_forward_meta(model_dir))
    end = segment_ends(seq.starts)
    ok = np.flatnonzero((np.arange(len(seq)) + steps <= end) & ~seq.starts)
    picks = ok[np.linspace(0, len(ok) - 1, min(starts, len(ok))).astype(int)] if len(ok) else ok
    worst = 0.0
    for t in picks:
        seg0 = int(np.flatnonzero(seq.starts[: t + 1])[-1])
        runner.reset()
        x = np.zeros((1, model.units))
        for i in range(seg0, t):  # warm-up on real scans
            runner.step(seq.scans[i], *seq.commands[i])
            x = model.update(x, seq.scans[i : i + 1], seq.commands[i : i + 1])
        s_ref = seq.scans[t : t + 1]
        s_onnx = seq.scans[t].astype(np.float32)
        for h in range(steps):
            cmd = seq.commands[t + h : t + h + 1]
            x = model.update(x, s_ref, cmd)
            s_ref = model.readout(x, s_ref, cmd)
            s_onnx = runner.step(s_onnx, float(cmd[0, 0]), float(cmd[0, 1]))
            worst = max(worst, float(np.abs(s_onnx - s_ref[0]).max()))
    return {
        "sequences": len(picks),
        "steps_fed_back": steps,
        "max_abs_diff_m": worst,
        "tolerance_m": PARITY_TOLERANCE,
    }


def export(
    model: ESNForward,
    out_dir: Path | str,
    parity_seq: ScanSequence,
    metrics: dict[str, Any] | None = None,
    training: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write ``model.onnx`` + ``model.json`` (kind ``forward_esn``) and check fed-back parity;
    the directory is removed again when parity fails."""
    import hashlib
    import shutil

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = onnx_bytes(model)
    (out / MODEL_ONNX).write_bytes(data)
    meta: dict[str, Any] = {
        "schema_version": FORWARD_SCHEMA_VERSION,
        "kind": FORWARD_ESN,
        "what": "a forward model of the laser: next preprocessed scan from the scan, the "
        "command about to be executed and the reservoir state; not a policy",
        "beams": int(model.beams_),
        "period": float(model.period_),
        "range_max": float(model.range_max_),
        "invalid_value": "range_max",
        "base": model.base_kind,
        "inputs": {
            RANGES_IN: [1, model.beams_],
            BASE_IN: f"[1, {model.beams_}] the {model.base_kind}"
            " prediction (OnnxForward computes it)",
            COMMAND_IN: "[1, 2] linear m/s, angular rad/s",
            STATE_IN: [1, model.units],
        },
        "outputs": {NEXT_OUT: [1, model.beams_], STATE_OUT: [1, model.units]},
        "state": {
            "input": STATE_IN,
            "output": STATE_OUT,
            "shape": [1, model.units],
            "init": "zeros",
        },
        "params": model.params(),
        "training": training or {},
        "metrics": metrics or {},
        "onnx_sha256": hashlib.sha256(data).hexdigest(),
    }
    write_json(out / MODEL_JSON, meta)
    parity = fed_back_parity(out, model, parity_seq)
    if not parity["max_abs_diff_m"] <= PARITY_TOLERANCE:
        shutil.rmtree(out)
        raise AssertionError(f"ONNX parity failed: {parity}")
    meta["parity"] = parity
    write_json(out / MODEL_JSON, meta)
    return meta
