"""``aisra-node-lifecycle``: the inference node as a managed (lifecycle) node, as Nav2's are.

The same node as :mod:`ros_nodes.aisra_node` (the same parameters, topics, services and scan
path: :class:`LifecycleInferenceNode` is an :class:`~ros_nodes.aisra_node.InferenceNode`), run
one start-up phase per ``rclpy.lifecycle`` transition, driven through the ``lifecycle_msgs``
services (``~/change_state``, ``~/get_state``: ``ros2 lifecycle set /aisra_inference
configure``, or Nav2's lifecycle manager):

- start: declare and check the parameters (a bad one exits 2, as the plain node); unconfigured;
- **configure**: load and check the model, make the controller and the laser's mounting, open
  the publishers (a model that cannot load fails the transition: back to unconfigured, the
  reason logged);
- **activate**: subscribe to ``scan`` (and teleop), start the watchdog and the diagnostics,
  serve ``~/enable``; the ready line (:data:`ros_nodes.interface.READY_MESSAGE`);
- **deactivate**: stop all that, then publish one zero velocity (when engaged): no command goes
  out while inactive;
- **cleanup**: release the model and close the publishers: unconfigured again;
- **shutdown** (from any state): a zero velocity if configured and engaged, then as cleanup.

Live parameters set while the node is not active are checked and used from activation on. On
SIGINT/SIGTERM an active node publishes a zero velocity, as the plain one does. The plain node
stays the default; this one is the console script ``aisra-node-lifecycle``, the colcon
executable ``aisra_lifecycle_node`` and the launch file's ``lifecycle:=true``.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Sequence
from typing import Any

from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle import Node as LifecycleNode

from aisra.errors import AisraError
from aisra.settings import Settings
from ros_nodes.aisra_node import InferenceNode, run_node
from ros_nodes.interface import NODE_NAME

UNCONFIGURED_MESSAGE = f"{NODE_NAME} unconfigured (lifecycle)"
_KINDS = ("timers", "subscriptions", "services", "clients", "publishers")


class _Made:
    """The entities (timers, subscriptions, services, clients, publishers) a node made since
    this was taken, so that a transition can undo what another one made."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.before = {kind: set(getattr(node, kind)) for kind in _KINDS}

    def destroy(self) -> None:
        node = self.node
        for kind in _KINDS:
            for entity in list(getattr(node, kind)):
                if entity not in self.before[kind]:
                    getattr(node, f"destroy_{kind[:-1]}")(entity)


class LifecycleInferenceNode(InferenceNode, LifecycleNode):
    """The inference node as a lifecycle node (see the module doc)."""

    def __init__(self, **node_kwargs: Any) -> None:
        LifecycleNode.__init__(self, NODE_NAME, **node_kwargs)
        self.settings = self._declare_and_read()
        self.active = False
        self.configured = False
        self._configured: _Made | None = None
        self._activated: _Made | None = None
        self._watch_parameters()
        self.get_logger().info(f"{UNCONFIGURED_MESSAGE}: model {self.settings.model_dir}")

    # -- transitions -----------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        made = _Made(self)
        try:
            self.settings = self._read_settings()
            self._load()
            self._open_publishers()
        except (AisraError, OSError, RuntimeError, ValueError) as e:
            made.destroy()
            self.get_logger().error(f"cannot configure: {e}")
            return TransitionCallbackReturn.FAILURE
        self._configured, self.configured = made, True
        self.get_logger().info(
            f"configured: model {self.settings.model_dir} sha256 {self.sha256}, "
            f"classes {','.join(self.policy.classes)}"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        made = _Made(self)
        self.controller.reset()
        self.watchdog_tripped = False
        self._markers.reset()
        self._marker_maker.reset()  # a full set of markers first
        try:
            self._start()
        except AisraError as e:
            made.destroy()
            self.get_logger().error(f"cannot activate: {e}")
            return TransitionCallbackReturn.FAILURE
        self._activated, self.active = made, True
        self._announce()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._deactivate()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._cleanup()
        self.get_logger().info("cleaned up: model released")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.active:
            self._deactivate()
        elif self.configured and self.enabled:
            self.publish_stop()
        self._cleanup()
        self.get_logger().info("shut down")
        return TransitionCallbackReturn.SUCCESS

    def _deactivate(self) -> None:
        """Stop subscribing and serving (no callback of the scan path runs after it), then say
        stop once."""
        if self._activated is not None:
            self._activated.destroy()
        self._activated, self.active = None, False
        self.teleop = None  # type: ignore[assignment]
        if self.enabled:
            self.publish_stop()
            self.get_logger().info("deactivated: published a zero velocity")
        else:
            self.controller.reset()
            self.get_logger().info("deactivated")

    def _cleanup(self) -> None:
        if self._configured is not None:
            # a zero velocity just published (deactivate, shutdown) reaches its subscribers
            # before the publisher goes with the rest
            pub = getattr(self, "cmd_pub", None)
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=0.5))
            self._configured.destroy()
        self._configured, self.configured = None, False
        for name in ("policy", "controller", "frames", "ride"):
            self.__dict__.pop(name, None)
        if hasattr(self, "_aisra_tf_listener"):
            del self._aisra_tf_listener
        gc.collect()

    # -- the node's hooks ------------------------------------------------------------------

    def _apply(self, s: Settings) -> None:
        """A run-time set: as the plain node's while active; else checked and kept for
        activation (the controller takes it now when there is one)."""
        if self.active:
            super()._apply(s)
            return
        if self.configured:
            self.controller.reconfigure(s)
        self.settings = s

    def driving(self) -> bool:
        return self.active and self.enabled


def create_lifecycle_node(**node_kwargs: Any) -> LifecycleInferenceNode:
    """Build the unconfigured node (rclpy must be initialised); AisraError on a bad parameter."""
    return LifecycleInferenceNode(**node_kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the lifecycle node until SIGINT/SIGTERM (a zero velocity if active); exit 2 with one
    fatal line on a bad parameter."""
    return run_node(create_lifecycle_node, argv)


if __name__ == "__main__":
    sys.exit(main())
