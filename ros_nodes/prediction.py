"""The ``~/prediction`` message: one diagnostic_msgs/DiagnosticArray per scan, and its reader.

A standard type that ``ros2 topic echo`` shows readably, stamped with the scan's stamp:

- ``header.stamp``: the scan's stamp (match it with the scan and with a TwistStamped).
- ``status[0].name``: ``aisra_inference/prediction``; ``level``: OK when the command is the
  predicted class's velocity, WARN when the safety layer changed it; ``message``: the class name
  (or the reason when there is no class); ``hardware_id``: the model's SHA-256.
- ``status[0].values`` (key → value, all strings): ``class_index`` (-1: none), ``class``,
  ``reason`` ("" or one of :data:`aisra.control.REASONS`: the last stage of the pipeline that
  changed the command, ``unusable_scan`` or ``stopped``; or ``unknown_frame``),
  ``linear``, ``angular`` (the command sent, exact ``repr`` floats), ``confidence``,
  ``source`` (``policy``, ``teleop``, ``predicted``: :data:`aisra.control.SOURCES`), then
  ``p/<class>`` for each of the model's classes in output order.
"""

from __future__ import annotations

from dataclasses import dataclass

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from aisra.control import Decision
from aisra.stamps import stamp_to_ns

PREDICTION_NAME = "aisra_inference/prediction"
PROBABILITY_PREFIX = "p/"


@dataclass(frozen=True)
class Prediction:
    """A ``~/prediction`` message read back."""

    stamp_ns: int
    class_index: int
    class_name: str
    reason: str
    linear: float
    angular: float
    confidence: float
    probabilities: dict[str, float]
    source: str = "policy"  # who gave the command: aisra.control.SOURCES


def prediction_msg(
    decision: Decision, stamp: Time, classes: list[str], sha256: str
) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.WARN if decision.reason else DiagnosticStatus.OK
    status.name = PREDICTION_NAME
    status.message = decision.class_name or decision.reason
    status.hardware_id = sha256
    probs = decision.probabilities
    values = [
        KeyValue(key="class_index", value=str(decision.class_index)),
        KeyValue(key="class", value=decision.class_name),
        KeyValue(key="reason", value=decision.reason),
        KeyValue(key="linear", value=repr(decision.linear)),
        KeyValue(key="angular", value=repr(decision.angular)),
        KeyValue(key="confidence", value=f"{decision.confidence:.6f}"),
        KeyValue(key="source", value=decision.source),
    ]
    if probs.size:
        values += [
            KeyValue(key=PROBABILITY_PREFIX + c, value=f"{p:.6f}")
            for c, p in zip(classes, probs.tolist(), strict=True)
        ]
    status.values = values
    msg.status = [status]
    return msg


def read_prediction(msg: DiagnosticArray) -> Prediction:
    status = msg.status[0]
    kv = {v.key: v.value for v in status.values}
    return Prediction(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        class_index=int(kv["class_index"]),
        class_name=kv["class"],
        reason=kv["reason"],
        linear=float(kv["linear"]),
        angular=float(kv["angular"]),
        confidence=float(kv["confidence"]),
        probabilities={
            k[len(PROBABILITY_PREFIX) :]: float(v)
            for k, v in kv.items()
            if k.startswith(PROBABILITY_PREFIX)
        },
        source=kv.get("source", "policy"),
    )
