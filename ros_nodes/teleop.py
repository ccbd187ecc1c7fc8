"""The person's commands (teleop) and learning from them: the node's side of aisra.adaptive_policy.

While a command came on ``teleop_topic`` within ``teleop_timeout`` (or ``/joy``, ``joy_topic``,
came with the dead-man button ``joy_deadman_button`` held: axes ``joy_axis_linear`` and
``joy_axis_angular``, full deflection meaning ``max_linear``/``max_angular``; releasing the
button hands back at once), the person drives: their command is the source of the
controller's pipeline in place of the policy's, so the same safety monitor acts on it (clamps,
stop zone, rear check, front blind, clearance sweep; :mod:`aisra.control`), and what it lets
through is published on ``cmd_vel`` (``teleop_forward``; with a ``twist_mux`` giving teleop
priority set it false and the node stays silent meanwhile).
After the command is published, the scan's features and the class nearest to the person's
command (:func:`aisra.adaptive_policy.class_of_command`) update the readout by RLS when
``adapt`` is on.
Services: ``~/adapt`` (SetBool), ``~/revert`` and ``~/save`` (Trigger).
"""

from __future__ import annotations

import datetime as dt
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

from geometry_msgs.msg import Twist, TwistStamped
from sensor_msgs.msg import Joy
from std_srvs.srv import SetBool, Trigger

from aisra.adaptive_policy import AdaptivePolicy, class_of_command, not_adaptable
from aisra.control import UNUSABLE_SCAN, Decision
from aisra.errors import AisraError
from aisra.settings import Settings, learnable_classes

if TYPE_CHECKING:
    from ros_nodes.aisra_node import InferenceNode


class Teleop:
    """Teleop override and on-line learning for ``node`` (an :class:`InferenceNode`)."""

    def __init__(self, node: InferenceNode) -> None:
        self.node = node
        s = node.settings
        self.policy = node.policy if isinstance(node.policy, AdaptivePolicy) else None
        # Why the model cannot adapt (shown in /diagnostics and by ~/adapt), "" when it can.
        self.unavailable = "" if self.policy else not_adaptable(node.policy.meta) or "?"
        self.adapting = bool(s.adapt) and self.policy is not None
        self.learnable = learnable_classes(s.adapt_classes)
        if self.policy is not None and self.policy.rehearsal is None and s.adapt_replay:
            node.get_logger().warning(
                f"{s.model_dir}: no rehearsal buffer (rehearsal.npz), so no rehearsal replay or "
                "check; build one with aisra-train rehearsal DATASET --model MODEL_DIR"
            )
        self._cmd: tuple[float, float] | None = None
        self._cmd_time = -math.inf
        self.teleop_scans = 0
        self.learn_ns = 0
        self.last_refusal = ""
        self.saved = ""
        if s.teleop_topic:
            kind = TwistStamped if s.teleop_stamped else Twist
            self.sub = node.create_subscription(kind, s.teleop_topic, self._on_teleop, 10)
        if s.joy_topic:
            self.joy_sub = node.create_subscription(Joy, s.joy_topic, self._on_joy, 10)
        node.create_service(SetBool, "~/adapt", self._on_adapt)
        node.create_service(Trigger, "~/revert", self._on_revert)
        node.create_service(Trigger, "~/save", self._on_save)

    def configure(self, s: Settings) -> None:
        self.learnable = learnable_classes(s.adapt_classes)
        if self.policy is not None:
            self.policy.configure(s.adapt_forgetting, s.adapt_max_drift)
        if s.adapt != self.node.settings.adapt:
            self.adapting = bool(s.adapt) and self.policy is not None

    def _on_teleop(self, msg: Twist | TwistStamped) -> None:
        t = msg.twist if isinstance(msg, TwistStamped) else msg
        self._cmd = (float(t.linear.x), float(t.angular.z))
        self._cmd_time = time.monotonic()

    def _on_joy(self, msg: Joy) -> None:
        s = self.node.settings
        buttons, axes = list(msg.buttons), list(msg.axes)
        held = 0 <= s.joy_deadman_button < len(buttons) and buttons[s.joy_deadman_button] == 1
        if not held:
            self._cmd = None  # the dead-man button released: the model drives again
            return

        def axis(i: int) -> float:
            v = float(axes[i]) if 0 <= i < len(axes) else 0.0
            return min(max(v, -1.0), 1.0) if math.isfinite(v) else 0.0

        self._cmd = (
            axis(s.joy_axis_linear) * s.max_linear,
            axis(s.joy_axis_angular) * s.max_angular,
        )
        self._cmd_time = time.monotonic()

    def active(self) -> bool:
        if self._cmd is None:
            return False
        if time.monotonic() - self._cmd_time > self.node.settings.teleop_timeout:
            self._cmd = None  # timed out: a longer teleop_timeout set later does not revive it
            return False
        return True

    def command(self) -> tuple[float, float] | None:
        """The person's command for this scan as they gave it, or None when they do not
        drive. It is the source of the controller's pipeline, whose safety monitor acts on it."""
        if not self.active():
            return None
        self.teleop_scans += 1
        return self._cmd

    def learn(self, decision: Decision) -> None:
        """After the command was published: learn this scan as the person's class."""
        if not (self.adapting and self.policy is not None and self.active()):
            return
        if decision.reason == UNUSABLE_SCAN or self.policy.features is None:
            return
        assert self._cmd is not None
        t0 = time.perf_counter_ns()
        c = self.node.settings
        ctl = self.node.controller
        cls = class_of_command(*self._cmd, ctl.table, (c.max_linear, c.max_angular))
        name = ctl.classes[cls]
        if self.learnable and name not in self.learnable:
            return
        result = self.policy.learn(cls)
        if not result.accepted:
            text = (
                f"correction to {name!r} refused: readout drift {result.drift:.3g} would pass "
                f"adapt_max_drift {self.policy.rls.max_drift:g}"
            )
            if text != self.last_refusal:
                self.node.get_logger().warning(text, throttle_duration_sec=5.0)
            self.last_refusal = text
        self.learn_ns = time.perf_counter_ns() - t0

    def _on_adapt(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        if self.policy is None:
            res.success, res.message = False, f"cannot adapt: {self.unavailable}"
            return res
        self.adapting = bool(req.data)
        res.success, res.message = True, "adapting" if self.adapting else "not adapting"
        self.node.get_logger().info(res.message)
        return res

    def _on_revert(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if self.policy is None:
            res.success, res.message = False, "nothing to revert: the model cannot adapt"
            return res
        self.policy.revert()
        res.success, res.message = True, "exported readout restored"
        self.node.get_logger().info(res.message)
        return res

    def _on_save(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if self.policy is None:
            res.success, res.message = False, "nothing to save: the model cannot adapt"
            return res
        s = self.node.settings
        stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        out = Path(s.adapt_save_dir or f"{s.model_dir.rstrip('/')}-adapted-{stamp}")
        try:
            meta = self.policy.save(out)
        except (AisraError, OSError) as e:
            res.success, res.message = False, f"cannot save: {e}"
            return res
        self.saved = str(out)
        res.success, res.message = True, str(out)
        self.node.get_logger().info(f"adapted model saved to {out} sha256 {meta.onnx_sha256}")
        return res

    def diagnostics(self) -> dict[str, str]:
        p = self.policy
        out = {
            "teleop_active": str(self.active()).lower(),
            "teleop_scans": str(self.teleop_scans),
            "adapt": str(self.adapting).lower(),
            "adaptable": str(p is not None).lower(),
        }
        if self.unavailable:
            out["adapt_unavailable"] = self.unavailable
        if p is not None:
            out |= {
                "adapt_updates": str(p.rls.updates),
                "adapt_refused": str(p.rls.refused),
                "adapt_kept": str(p.kept),
                "adapt_undone": str(p.undone),
                "adapt_rehearsal": str(len(p.rehearsal)) if p.rehearsal else "none",
                "adapt_drift": f"{p.rls.drift:.4g}",
                "adapt_corrections": ",".join(f"{k}:{v}" for k, v in p.corrections.items()),
                "adapt_learn_ms": f"{self.learn_ns / 1e6:.3f}",
                "adapt_saved": self.saved,
            }
        return out
