"""A node's six rcl_interfaces parameter services (``rclpy.parameter_service``).

``~/get_parameters``, ``~/get_parameter_types``, ``~/set_parameters``,
``~/set_parameters_atomically``, ``~/describe_parameters`` and ``~/list_parameters``,
answered through the node's public parameter API only. As in rclpy, a request naming an
undeclared parameter gets an empty answer (``get``/``get_parameter_types``/``describe``)
or a refusal naming it (``set``); a parameter message that is no valid parameter is
refused with the reason, and nothing is applied.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

from .exceptions import ParameterNotDeclaredException
from .messages import Message, get_message, get_service
from .parameters import Parameter
from .qos import qos_profile_parameters

if TYPE_CHECKING:
    from .node import Node

__all__ = ["ParameterService"]


def _result(successful: bool, reason: str = "") -> Message:
    return get_message("rcl_interfaces/msg/SetParametersResult")(successful=successful,
                                                                   reason=reason)


def _set_atomically(node: Node, msgs: list[Message]) -> Message:
    """``node.set_parameters_atomically`` of rcl_interfaces/Parameter messages, refusing
    (by name) the first one that is no valid parameter or is not declared."""
    params = []
    for msg in msgs:
        try:
            params.append(Parameter.from_parameter_msg(msg))
        except (ValueError, TypeError) as exc:
            return _result(False, f"Parameter '{msg.name}': {exc}")
    try:
        return node.set_parameters_atomically(params)
    except ParameterNotDeclaredException as exc:
        return _result(False, f"Parameter '{exc.parameters}' is not declared")


class ParameterService:
    """Offers the parameter services of ``node`` (held weakly, as in rclpy)."""

    def __init__(self, node: Node) -> None:
        self._node_ref = weakref.ref(node)
        for name, type_name, callback in (
                ("get_parameters", "GetParameters", self._get_parameters),
                ("get_parameter_types", "GetParameterTypes", self._get_parameter_types),
                ("set_parameters", "SetParameters", self._set_parameters),
                ("set_parameters_atomically", "SetParametersAtomically",
                 self._set_parameters_atomically),
                ("describe_parameters", "DescribeParameters", self._describe_parameters),
                ("list_parameters", "ListParameters", self._list_parameters)):
            node.create_service(get_service(f"rcl_interfaces/srv/{type_name}"), f"~/{name}",
                                callback, qos_profile=qos_profile_parameters)

    def _node(self) -> Node:
        node = self._node_ref()
        if node is None:
            raise ReferenceError("the node of this parameter service is gone")
        return node

    def _get_parameters(self, request: Message, response: Message) -> Message:
        node = self._node()
        if not all(node.has_parameter(name) for name in request.names):
            return response  # an undeclared name gives no values
        response.values = [node.get_parameter_or(name).get_parameter_value()
                           for name in request.names]
        return response

    def _get_parameter_types(self, request: Message, response: Message) -> Message:
        node = self._node()
        if not all(node.has_parameter(name) for name in request.names):
            return response
        response.types = [t.value for t in node.get_parameter_types(list(request.names))]
        return response

    def _set_parameters(self, request: Message, response: Message) -> Message:
        node = self._node()
        response.results = [_set_atomically(node, [msg]) for msg in request.parameters]
        return response

    def _set_parameters_atomically(self, request: Message, response: Message) -> Message:
        response.result = _set_atomically(self._node(), list(request.parameters))
        return response

    def _describe_parameters(self, request: Message, response: Message) -> Message:
        node = self._node()
        if not all(node.has_parameter(name) for name in request.names):
            return response
        response.descriptors = node.describe_parameters(list(request.names))
        return response

    def _list_parameters(self, request: Message, response: Message) -> Message:
        response.result = self._node().list_parameters(list(request.prefixes),
                                                       int(request.depth))
        return response
