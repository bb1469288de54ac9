"""The contract's QoS choices (:class:`heli_contract.topics.Qos`) as runtime profiles."""

from __future__ import annotations

from typing import Any

import node_runtime as rt
from heli_contract.topics import Qos

__all__ = ["qos_profile"]


def qos_profile(qos: Qos) -> Any:
    """The :class:`node_runtime.QoSProfile` of ``qos`` (rclpy's, under ROS 2)."""
    reliability = {"reliable": rt.ReliabilityPolicy.RELIABLE,
                   "best_effort": rt.ReliabilityPolicy.BEST_EFFORT}[qos.reliability]
    durability = {"volatile": rt.DurabilityPolicy.VOLATILE,
                  "transient_local": rt.DurabilityPolicy.TRANSIENT_LOCAL}[qos.durability]
    history = {"keep_last": rt.HistoryPolicy.KEEP_LAST,
               "keep_all": rt.HistoryPolicy.KEEP_ALL}[qos.history]
    return rt.QoSProfile(depth=qos.depth, reliability=reliability, durability=durability,
                         history=history)
