"""The one node binding of the controller interface (``docs/graph.md``): ``epsac_node``
and ``lqr_node`` are this class given a controller type of the registry
(:mod:`heli_contract.controller`), its parameter table and its configuration class (which
reads the parameters, ``from_parameters``)::

    class EpsacNode(ControllerNode, controller_type="epsac", config_table=PARAMETERS,
                    config_class=EpsacConfig):
        \"\"\"What ``epsac_node --help`` says.\"\"\"

    main = EpsacNode.main   # the console script's entry point

The node declares :data:`NODE_PARAMETERS` and the controller's rows (``-p`` and
``--params-file`` override them), builds the controller with
:func:`~heli_contract.controller.make_controller`, subscribes ``joint_states`` and
``setpoint``, and publishes ``motor_voltages`` and ``diagnostics`` stamped ``t_k``
(:mod:`heli_nodes.controller_loop` decides what answers what). A parameter change is
validated by the configuration and committed with ``controller.reconfigure`` in the
on-set callback, so it takes effect at the next sample, bumplessly; a refusal is
returned with its reason and changes nothing. Malformed messages are counted, dropped,
logged (at most one line per topic every ``log_throttle`` s) and reported in the
diagnostics at WARN level.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from typing import Any, ClassVar, Protocol

import numpy as np

import node_runtime as rt
from heli_contract.controller import Controller, ControllerConfig, make_controller
from heli_contract.parameters import ParameterInfo, parameter_map
from heli_contract.topics import DIAGNOSTICS, JOINT_STATES, MOTOR_VOLTAGES, SETPOINT
from heli_contract.validation import FieldError, is_sequence
from heli_nodes.controller_loop import MODES, Answer, ControllerLoop
from heli_nodes.messages import (
    MessageError,
    ReusedDiagnosticArray,
    ReusedFloatArray,
    read_joint_state,
)
from heli_nodes.parameters import parameter_specs
from heli_nodes.qos import qos_profile
from node_runtime import ParameterSpec
from node_runtime.msg import DiagnosticArray, Float64MultiArray, JointState

__all__ = ["NODE_PARAMETERS", "ControllerNode", "controller_node_table"]

#: Parameters of every controller node besides its controller's.
NODE_PARAMETERS: tuple[ParameterInfo, ...] = (
    ParameterInfo("mode", "lockstep", f"{' | '.join(MODES)}: answer a state once the "
                  "setpoint stamped with its sample is held, or at once with the newest "
                  "setpoint (docs/graph.md)", read_only=True),
    ParameterInfo("setpoint_buffer", 1000, "lockstep: setpoints held by stamp, the oldest "
                  "dropped (and counted) beyond", range=(1, 100_000)),
    ParameterInfo("warn_samples", 100, "answers published at WARN level after a dropped "
                  "message", range=(0, 1_000_000)),
    ParameterInfo("log_throttle", 5.0, "s between two log lines about dropped messages of "
                  "one topic", range=(0.0, 3600.0)),
)



class ConfigClass(Protocol):
    """A controller's configuration class: builds a configuration from flat ROS 2
    parameters (absent ones keep their defaults), or raises ``FieldError``."""

    def from_parameters(self, params: Mapping[str, Any], /) -> ControllerConfig:
        ...


def controller_node_table(config_table: Iterable[ParameterInfo]) -> tuple[ParameterInfo, ...]:
    """A controller node's whole table: :data:`NODE_PARAMETERS`, then the controller's
    rows; a name given twice raises ``ValueError``."""
    table = (*NODE_PARAMETERS, *config_table)
    parameter_map(table)
    return table


def _plain(value: Any) -> Any:
    """A parameter value as plain Python (an array value as a list)."""
    return list(value) if is_sequence(value) else value


def _refusal(err: Exception, names: Iterable[str]) -> str:
    """The reason of a refused change: the configuration's message, which starts with
    the field it refused, led by the parameters set when that field is none of them."""
    names = list(names)
    if getattr(err, "field", None) in names:
        return str(err)
    return f"{', '.join(names)}: {err}"


def _check_fits_graph(controller_type: str, fields: Mapping[str, Any],
                      measurement: str) -> None:
    """Refuse a configuration whose dimensions are not the graph's: one step of a twin
    controller on the measurement ``joint_states`` gives (two angles, and two rates for
    ``"state"``) and two setpoints must return two voltages."""
    size = 4 if measurement == "state" else 2
    try:
        command = make_controller(controller_type, fields).step(np.zeros(size), np.zeros(2))
    except ValueError as err:
        command, why = None, str(err)
    if command is None or np.shape(command) != (2,):
        shown = why if command is None else f"it returns {np.shape(command)} voltages"
        raise FieldError("type", f"{controller_type}: the configuration does not fit the "
                         f"graph's joints [pitch, yaw] and motors [V_mp, V_my]: {shown}")


class ControllerNode(rt.Node):
    """A controller of the registry as a node (subclassed per controller type)."""

    NODE_NAME: ClassVar[str]
    CONTROLLER_TYPE: ClassVar[str]
    #: The whole parameter table (:func:`controller_node_table`).
    TABLE: ClassVar[tuple[ParameterInfo, ...]]
    #: The table as the runtime's declarations (what ``--help`` lists).
    PARAMETERS: ClassVar[tuple[ParameterSpec, ...]]
    CONFIG_NAMES: ClassVar[tuple[str, ...]]
    CONFIG_CLASS: ClassVar[ConfigClass]

    def __init_subclass__(cls, *, controller_type: str, config_table: Iterable[ParameterInfo],
                          config_class: ConfigClass, node_name: str | None = None,
                          **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        config_table = tuple(config_table)
        cls.NODE_NAME = node_name or controller_type
        cls.CONTROLLER_TYPE = controller_type
        cls.TABLE = controller_node_table(config_table)
        cls.PARAMETERS = parameter_specs(cls.TABLE)
        cls.CONFIG_NAMES = tuple(row.name for row in config_table)
        cls.CONFIG_CLASS = config_class

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        values = {name: _plain(value) for name, value in
                  rt.declare_parameter_table(self, self.PARAMETERS).items()}
        self._config_values = {name: values[name] for name in self.CONFIG_NAMES}
        fields = self.CONFIG_CLASS.from_parameters(self._config_values).as_dict()
        controller: Controller = make_controller(self.CONTROLLER_TYPE, fields)
        _check_fits_graph(self.CONTROLLER_TYPE, fields, controller.measurement)
        self._loop = ControllerLoop(controller, values["mode"],
                                    setpoint_buffer=values["setpoint_buffer"],
                                    warn_samples=values["warn_samples"])
        self._loop.on_drop = self._log_drop
        self._log_throttle = float(values["log_throttle"])
        self._logged_at: dict[str, float] = {}
        self._unlogged: dict[str, int] = {}
        self._commands = self.create_publisher(
            Float64MultiArray, MOTOR_VOLTAGES.name, qos_profile(MOTOR_VOLTAGES.qos))
        self._diagnostics = self.create_publisher(
            DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.qos))
        self._command_msg = ReusedFloatArray()
        self._diagnostics_msg = ReusedDiagnosticArray()
        self._states = self.create_subscription(
            JointState, JOINT_STATES.name, self._on_joint_states, qos_profile(JOINT_STATES.qos))
        self._setpoints = self.create_subscription(
            JointState, SETPOINT.name, self._on_setpoint, qos_profile(SETPOINT.qos))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"{self.CONTROLLER_TYPE} controller in {self._loop.mode} mode: answering "
            f"{JOINT_STATES.name} and {SETPOINT.name} on {MOTOR_VOLTAGES.name}")

    @classmethod
    def main(cls, args: list[str] | None = None) -> int:
        """The node executable's ``main``: :func:`node_runtime.run_node` of this class."""
        return rt.run_node(cls, args)

    @property
    def controller(self) -> Controller:
        """The controller in use."""
        return self._loop.controller

    # ------------------------------------------------------------------ messages
    def _on_joint_states(self, msg: Any) -> None:
        try:
            sample = read_joint_state(msg)  # rates checked even where unused: the contract's
        except MessageError as err:
            self._loop.dropped("joint_states", str(err))
            return
        assert sample.velocity is not None  # read_joint_state checked it
        self._send(self._loop.on_state(sample.stamp_ns, sample.position, sample.velocity))

    def _on_setpoint(self, msg: Any) -> None:
        try:
            sample = read_joint_state(msg, velocity=False)
        except MessageError as err:
            self._loop.dropped("setpoint", str(err))
            return
        self._send(self._loop.on_setpoint(sample.stamp_ns, sample.position))

    def _send(self, answer: Answer | None) -> None:
        if answer is None:
            return
        self._commands.publish(self._command_msg(answer.stamp_ns, answer.command.tolist()))
        if self._diagnostics.get_subscription_count() == 0:
            answer.discard_diagnostics()  # no one would receive them: not even made
            return
        self._diagnostics.publish(self._diagnostics_msg.encode(
            answer.stamp_ns, answer.diagnostics, self.get_name(), answer.warning))

    def _log_drop(self, topic: str, reason: str) -> None:
        """Log a dropped message, at most once per topic every ``log_throttle`` s."""
        now = time.monotonic()
        self._unlogged[topic] = self._unlogged.get(topic, 0) + 1
        last = self._logged_at.get(topic)
        if last is not None and now - last < self._log_throttle:
            return
        count = self._unlogged.pop(topic)
        self._logged_at[topic] = now
        more = f" ({count - 1} more since the last report)" if count > 1 else ""
        self.get_logger().warning(f"dropped a {topic} message: {reason}{more}")

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Any]) -> Any:
        config = {p.name: _plain(p.value) for p in params if p.name in self.CONFIG_NAMES}
        if config:
            merged = {**self._config_values, **config}
            try:
                fields = self.CONFIG_CLASS.from_parameters(merged).as_dict()
                current = self.controller.config.as_dict()
                changed = {k: v for k, v in fields.items() if v != current.get(k)}
                if changed:
                    self._loop.reconfigure(**changed)
            except (TypeError, ValueError) as err:  # FieldError is a ValueError
                self._loop.counters["parameter_refusals"] += 1
                reason = _refusal(err, config)
                self.get_logger().warning(f"refused: {reason}")
                return rt.SetParametersResult(successful=False, reason=reason)
            self._config_values = merged
        settings = {p.name: p.value for p in params
                    if p.name in ("setpoint_buffer", "warn_samples", "log_throttle")}
        if "setpoint_buffer" in settings:
            self._loop.setpoint_buffer = int(settings["setpoint_buffer"])
        if "warn_samples" in settings:
            self._loop.warn_samples = int(settings["warn_samples"])
        if "log_throttle" in settings:
            self._log_throttle = float(settings["log_throttle"])
        if config or settings:
            self._loop.counters["parameter_changes"] += 1
            shown = ", ".join(f"{k} := {v!r}" for k, v in {**config, **settings}.items())
            self.get_logger().info(f"set {shown} (from the next sample on)")
        return rt.SetParametersResult(successful=True, reason="")
