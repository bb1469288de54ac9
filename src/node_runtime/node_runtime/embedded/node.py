"""``Node`` with rclpy's interface, on the embedded Zenoh runtime.

A node announces itself with an ``NN`` liveliness token, declares ``use_sim_time``, offers
the six standard parameter services under ``~/`` (:mod:`.parameter_service`) and publishes
``/parameter_events``, exactly the surface ``ros2 node``/``ros2 param`` (or our ``ros2z``)
expect.

Besides rclpy's API a node offers its entities (:mod:`.endpoint`, :mod:`.timer`) and its
executor a small protocol: ``liveliness_token``, ``wake``, ``has_executor``,
``run_callback``, ``forget_entity``, ``timer_entities``, ``attach_executor`` and
``detach_executor``.
"""

from __future__ import annotations

import copy
import functools
import threading
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .client import Client
from .clock import Clock, Duration, ROSClock
from .context import Context, default_context
from .endpoint import Endpoint
from .exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    NotInitializedException,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
)
from .executor import Executable, run_callback
from .liveliness import EntityKind, Token, names_and_types
from .logger import RcutilsLogger
from .messages import Message, ServiceType, get_message
from .names import (
    apply_remaps,
    expand_topic_name,
    fully_qualified_name,
    normalize_namespace,
    validate_namespace,
    validate_node_name,
)
from .parameter_service import ParameterService
from .parameters import Parameter, check_descriptor
from .publisher import Publisher
from .qos import (
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    as_profile,
    qos_profile_parameter_events,
    qos_profile_services_default,
)
from .service import Service
from .subscription import Subscription
from .timer import Timer

if TYPE_CHECKING:
    from .executor import SingleThreadedExecutor

__all__ = ["Node"]

SEPARATOR = "."


def _msg(name: str) -> type[Message]:
    return get_message(f"rcl_interfaces/msg/{name}")


class Node:
    """A ROS 2 node (``rclpy.node.Node``)."""

    def __init__(
        self,
        node_name: str,
        *,
        context: Context | None = None,
        cli_args: list[str] | None = None,
        namespace: str | None = None,
        use_global_arguments: bool = True,
        enable_rosout: bool = True,
        start_parameter_services: bool = True,
        parameter_overrides: list[Parameter] | None = None,
        allow_undeclared_parameters: bool = False,
        automatically_declare_parameters_from_overrides: bool = False,
        enable_logger_service: bool = False,
    ) -> None:
        from .args import parse_ros_args

        self._context = context or default_context
        if not self._context.ok():
            raise NotInitializedException("rclpy.init() has not been called (or the "
                                          "context was shut down)")
        local = parse_ros_args(["--ros-args", *cli_args]) if cli_args else None
        sources = [a for a in (local, self._context.args if use_global_arguments else None)
                   if a is not None]
        validate_node_name(node_name)
        name = node_name
        for src in sources:
            renamed = src.node_name(node_name)
            if renamed != node_name:
                name = renamed
                break
        namespace = normalize_namespace(namespace)
        for src in sources:
            ns = src.namespace(node_name, namespace)
            if ns != namespace:
                namespace = ns
                break
        validate_node_name(name)
        validate_namespace(namespace)
        self._name = name
        self._namespace = namespace
        self._remaps = [r for src in sources for r in src.remaps]
        self._enclave = next((s.enclave for s in sources if s.enclave), "/")
        self._rosout_pub: Publisher | None = None
        self._logger = RcutilsLogger(
            (namespace.strip("/").replace("/", ".") + "." if namespace != "/" else "")
            + name, sink=self._publish_rosout if enable_rosout else None)
        self._lock = threading.RLock()
        self._executor_ref: weakref.ref[SingleThreadedExecutor] | None = None
        self._publishers: set[Publisher] = set()
        self._subscriptions: set[Subscription] = set()
        self._services: set[Service] = set()
        self._clients: set[Client] = set()
        self._timers: set[Timer] = set()
        self._timer_order: tuple[Timer, ...] = ()  # the same timers, in creation order
        self._timer_clocks: set[ROSClock] = set()  # ROS clocks of its timers: each wakes it
        self.callback_errors = 0
        self._destroyed = False

        # parameters
        overrides: dict[str, Any] = {}
        for src in reversed(sources):
            overrides.update(src.parameter_overrides(self.get_fully_qualified_name()))
        self._parameter_overrides: dict[str, Parameter] = {}
        for pname, value in overrides.items():
            self._parameter_overrides[pname] = Parameter(pname, value=value)
        for p in parameter_overrides or []:
            self._parameter_overrides[p.name] = p
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, Message] = {}
        self._allow_undeclared = allow_undeclared_parameters
        self._on_set_callbacks: list[Callable[[list[Parameter]], Any]] = []
        self._pre_set_callbacks: list[Callable[[list[Parameter]], list[Parameter]]] = []
        self._post_set_callbacks: list[Callable[[list[Parameter]], None]] = []

        # graph presence
        self._node_id = self._context.next_entity_id()
        self._token_info = Token(self._context.domain_id, self._context.zid, self._node_id,
                                 self._node_id, EntityKind.NODE, namespace, name,
                                 self._enclave)
        self._token = self._context.session.liveliness().declare_token(
            self._token_info.keyexpr)
        self._context.track_node(self)

        self._clock = ROSClock()
        self._clock_sub: Subscription | None = None
        if enable_rosout:
            # rcl's rosout QoS (rcl_qos_profile_rosout_default): keep 1000, reliable,
            # transient local, lifespan 10 s.
            self._rosout_pub = self.create_publisher(
                get_message("rcl_interfaces/msg/Log"), "/rosout",
                QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                           lifespan=Duration(seconds=10)))
        self._parameter_event_pub: Publisher | None = self.create_publisher(
            _msg("ParameterEvent"), "/parameter_events", qos_profile_parameter_events)
        use_sim_time = self.declare_parameter("use_sim_time", False).value
        self._set_sim_time(bool(use_sim_time))
        if automatically_declare_parameters_from_overrides:
            for pname, p in self._parameter_overrides.items():
                if pname not in self._parameters:
                    self.declare_parameter(pname, p.value)
        self._parameter_service = ParameterService(self) if start_parameter_services \
            else None

    # -- identity -----------------------------------------------------------------------
    @property
    def context(self) -> Context:
        return self._context

    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        return fully_qualified_name(self._namespace, self._name)

    def get_logger(self) -> RcutilsLogger:
        return self._logger

    def get_clock(self) -> ROSClock:
        return self._clock

    @property
    def liveliness_keyexpr(self) -> str:
        return self._token_info.keyexpr

    @property
    def liveliness_token(self) -> Token:
        """The node's ``NN`` token; its endpoints' tokens extend it."""
        return self._token_info

    @property
    def publishers(self) -> list[Publisher]:
        return list(self._publishers)

    @property
    def subscriptions(self) -> list[Subscription]:
        return list(self._subscriptions)

    @property
    def services(self) -> list[Service]:
        return list(self._services)

    @property
    def clients(self) -> list[Client]:
        return list(self._clients)

    @property
    def timers(self) -> list[Timer]:
        return list(self._timer_order)

    # -- the protocol of the node's entities and executor --------------------------------
    @property
    def executor(self) -> SingleThreadedExecutor | None:
        """The executor spinning this node (``rclpy.node.Node.executor``), if any."""
        ref = self._executor_ref
        return ref() if ref is not None else None

    def attach_executor(self, executor: SingleThreadedExecutor) -> None:
        """The node side of ``executor.add_node(node)``: route wake-ups to it, and give it
        what arrived before."""
        self._executor_ref = weakref.ref(executor)
        entities: list[Executable] = [*self._subscriptions, *self._services, *self._clients]
        for entity in entities:
            for _ in range(entity.queued()):
                executor.wake(entity)
        executor.wake()

    def detach_executor(self, executor: SingleThreadedExecutor) -> None:
        """The node side of ``executor.remove_node(node)`` (no-op for another executor)."""
        if self.executor is executor:
            self._executor_ref = None

    def has_executor(self) -> bool:
        return self.executor is not None

    @property
    def timer_entities(self) -> tuple[Timer, ...]:
        """The node's timers in creation order, without a copy (what the executor polls)."""
        return self._timer_order

    def wake(self, entity: Executable | None = None) -> None:
        """Queue ``entity``'s turn on the node's executor (without one: a wake-up for the
        timers); nothing when no executor spins the node. Safe from any thread."""
        ref = self._executor_ref
        executor = ref() if ref is not None else None
        if executor is not None:
            executor.wake(entity)

    def run_callback(self, callback: Callable[..., Any], args: tuple[Any, ...],
                     what: str) -> tuple[bool, Any]:
        """``(True, callback(*args))``, or ``(False, None)`` when it raised: logged with
        its traceback and counted in :attr:`callback_errors`; the node lives on."""
        return run_callback(self._logger, self._count_error, callback, args, what)

    def forget_entity(self, entity: Endpoint | Timer) -> None:
        """Drop a destroyed entity from the node's lists (its ``destroy`` calls this)."""
        if isinstance(entity, Publisher):
            self._publishers.discard(entity)
        elif isinstance(entity, Subscription):
            self._subscriptions.discard(entity)
        elif isinstance(entity, Service):
            self._services.discard(entity)
        elif isinstance(entity, Client):
            self._clients.discard(entity)
        else:
            self._timers.discard(entity)
            self._timer_order = tuple(t for t in self._timer_order if t is not entity)

    def _count_error(self) -> None:
        self.callback_errors += 1

    # -- names --------------------------------------------------------------------------
    def resolve_topic_name(self, topic: str, *, only_expand: bool = False) -> str:
        expanded = expand_topic_name(topic, self._name, self._namespace)
        return expanded if only_expand else apply_remaps(expanded, self._remaps, self._name,
                                                         self._namespace)

    def resolve_service_name(self, service: str, *, only_expand: bool = False) -> str:
        expanded = expand_topic_name(service, self._name, self._namespace, service=True)
        return expanded if only_expand else apply_remaps(
            expanded, self._remaps, self._name, self._namespace, service=True)

    # -- endpoints ----------------------------------------------------------------------
    def _check_alive(self) -> None:
        if self._destroyed:
            raise RuntimeError(f"node {self.get_fully_qualified_name()} has been destroyed")

    def create_publisher(self, msg_type: type[Message], topic: str, qos_profile: QoSProfile | int,
                         *, callback_group: Any = None, event_callbacks: Any = None,
                         qos_overriding_options: Any = None,
                         publisher_class: Any = None) -> Publisher:
        self._check_alive()
        pub = Publisher(self, msg_type, self.resolve_topic_name(topic),
                        as_profile(qos_profile))
        self._publishers.add(pub)
        return pub

    def create_subscription(self, msg_type: type[Message], topic: str,
                            callback: Callable[[Any], Any],
                            qos_profile: QoSProfile | int, *, callback_group: Any = None,
                            event_callbacks: Any = None, qos_overriding_options: Any = None,
                            raw: bool = False) -> Subscription:
        return self.__subscription(msg_type, topic, callback, as_profile(qos_profile), raw=raw)

    def __subscription(self, msg_type: type[Message], topic: str,
                      callback: Callable[[Any], Any], qos: QoSProfile, *, raw: bool = False,
                      immediate: bool = False) -> Subscription:
        """:meth:`create_subscription`, and the time source's ``immediate`` one
        (name-mangled, like :meth:`__on_clock`: a user's ``self._subscription = ...``
        must not replace it)."""
        self._check_alive()
        sub = Subscription(self, msg_type, self.resolve_topic_name(topic), callback, qos,
                           raw=raw, immediate=immediate)
        self._subscriptions.add(sub)
        return sub

    def create_service(self, srv_type: type[ServiceType], srv_name: str,
                       callback: Callable[[Any, Any], Any], *,
                       qos_profile: QoSProfile = qos_profile_services_default,
                       callback_group: Any = None) -> Service:
        self._check_alive()
        srv = Service(self, srv_type, self.resolve_service_name(srv_name), callback,
                      qos_profile)
        self._services.add(srv)
        return srv

    def create_client(self, srv_type: type[ServiceType], srv_name: str, *,
                      qos_profile: QoSProfile = qos_profile_services_default,
                      callback_group: Any = None, timeout_sec: float | None = None) -> Client:
        self._check_alive()
        cli = Client(self, srv_type, self.resolve_service_name(srv_name), qos_profile,
                     timeout_sec=timeout_sec)
        self._clients.add(cli)
        return cli

    def create_timer(self, timer_period_sec: float, callback: Callable[[], Any],
                     callback_group: Any = None, clock: Clock | None = None, *,
                     autostart: bool = True) -> Timer:
        """A timer on the node's clock (sim time when ``use_sim_time``), or on ``clock``
        (e.g. ``Clock(clock_type=ClockType.STEADY_TIME)`` for wall time)."""
        self._check_alive()
        if timer_period_sec < 0:
            raise ValueError(f"timer_period_sec must be >= 0, got {timer_period_sec}")
        on = clock or self._clock
        timer = Timer(callback, round(timer_period_sec * 1e9), on, self, autostart=autostart)
        if isinstance(on, ROSClock) and on not in self._timer_clocks:
            on.add_change_callback(self.wake)  # once per clock, removed with the node
            self._timer_clocks.add(on)
        self._timers.add(timer)
        self._timer_order = (*self._timer_order, timer)
        self.wake()
        return timer

    def create_rate(self, frequency: float, clock: Clock | None = None) -> Any:
        raise NotImplementedError("create_rate is not implemented by the embedded runtime; "
                                  "use create_timer")

    def destroy_publisher(self, publisher: Publisher) -> bool:
        publisher.destroy()
        return True

    def destroy_subscription(self, subscription: Subscription) -> bool:
        subscription.destroy()
        return True

    def destroy_service(self, service: Service) -> bool:
        service.destroy()
        return True

    def destroy_client(self, client: Client) -> bool:
        client.destroy()
        return True

    def destroy_timer(self, timer: Timer) -> bool:
        timer.destroy()
        return True

    def destroy_node(self) -> None:
        """Destroy every endpoint (undeclaring its token), then the node's own token."""
        with self._lock:
            if self._destroyed:
                return
            self._destroyed = True
        if self._rosout_pub is not None:  # its last records first (bounded wait)
            self._context.rosout.flush(1.0)
        entities: list[Endpoint | Timer] = [*self._publishers, *self._subscriptions,
                                            *self._services, *self._clients, *self._timers]
        for entity in entities:
            entity.destroy()
        for clock in self._timer_clocks:
            clock.remove_change_callback(self.wake)
        self._timer_clocks.clear()
        try:
            self._token.undeclare()
        except Exception:
            pass
        self._context.untrack_node(self)
        executor = self.executor
        if executor is not None:
            executor.remove_node(self)

    # -- graph --------------------------------------------------------------------------
    def get_node_names(self) -> list[str]:
        return [n for n, _ in self.get_node_names_and_namespaces()]

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        seen = {(t.node_name, t.namespace) for t in self._context.graph.tokens(EntityKind.NODE)}
        return sorted(seen)

    def _names_and_types(self, kinds: tuple[EntityKind, ...]) -> list[tuple[str, list[str]]]:
        found = names_and_types(self._context.graph.tokens(), kinds)
        return sorted((k, sorted(v)) for k, v in found.items())

    def get_topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        return self._names_and_types((EntityKind.PUBLISHER, EntityKind.SUBSCRIPTION))

    def get_service_names_and_types(self) -> list[tuple[str, list[str]]]:
        return self._names_and_types((EntityKind.SERVICE,))

    def count_publishers(self, topic_name: str) -> int:
        name = self.resolve_topic_name(topic_name)
        return sum(1 for t in self._context.graph.tokens(EntityKind.PUBLISHER)
                   if t.topic == name)

    def count_subscribers(self, topic_name: str) -> int:
        name = self.resolve_topic_name(topic_name)
        return sum(1 for t in self._context.graph.tokens(EntityKind.SUBSCRIPTION)
                   if t.topic == name)

    # -- time ---------------------------------------------------------------------------
    def _set_sim_time(self, enabled: bool) -> None:
        if enabled and self._clock_sub is None:
            self._clock_sub = self.__subscription(
                get_message("rosgraph_msgs/msg/Clock"), "/clock", self.__on_clock,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), immediate=True)
        elif not enabled and self._clock_sub is not None:
            self._clock_sub.destroy()
            self._clock_sub = None
        self._clock.ros_time_is_active = enabled

    def _publish_rosout(self, severity: int, name: str, message: str, caller: str) -> None:
        pub = self._rosout_pub
        if pub is None or pub.destroyed:
            return
        try:
            file, _, line = caller.rpartition(":")
            record = get_message("rcl_interfaces/msg/Log")(
                stamp=self._clock.now().to_msg(), level=int(severity), name=name,
                msg=message, file=file, function="",
                line=int(line) if line.isdigit() else 0)
            self._context.rosout.submit(functools.partial(_publish_if_alive, pub, record))
        except Exception:  # logging must never take a node down
            pass

    def __on_clock(self, msg: Message) -> None:
        """The time source: ``/clock`` sets the node's clock, as it arrives (an
        ``immediate`` subscription: not queued for the executor). Name-mangled, so that a
        subclass's own ``_on_clock`` (rclpy's Node has none) cannot replace it."""
        stamp = msg.clock
        self._clock.set_ros_time_override_ns(stamp.sec * 1_000_000_000 + stamp.nanosec)

    # -- parameters ---------------------------------------------------------------------
    def declare_parameter(self, name: str, value: Any = None,
                          descriptor: Message | None = None,
                          ignore_override: bool = False) -> Parameter:
        return self.declare_parameters("", [(name, value, descriptor)], ignore_override)[0]

    def declare_parameters(self, namespace: str, parameters: list[tuple[Any, ...]],
                           ignore_override: bool = False) -> list[Parameter]:
        """Declare parameters ``(name[, value[, descriptor]])``; all or nothing.

        ``value`` may be a ``Parameter.Type`` (typed, no value yet). An override from the
        command line or a parameter file replaces the default and must have the declared
        type; descriptor constraints and on-set callbacks apply to the resulting value and
        a refusal raises InvalidParameterValueException with the reason, naming the
        parameter a descriptor refused (the first one when the on-set callbacks refused
        the declaration as a whole).
        """
        self._check_alive()
        not_set = _msg("ParameterType").PARAMETER_NOT_SET
        declared: list[Parameter] = []
        descriptors: dict[str, Message] = {}
        for entry in parameters:
            if not isinstance(entry, tuple) or not 1 <= len(entry) <= 3:
                raise TypeError("each parameter must be a tuple (name[, value[, descriptor]])")
            pname = entry[0]
            value = entry[1] if len(entry) > 1 else None
            desc = entry[2] if len(entry) > 2 and entry[2] is not None else \
                _msg("ParameterDescriptor")()
            if not isinstance(pname, str) or not pname:
                raise ValueError(f"parameter name must be a non-empty string, got {pname!r}")
            if namespace:
                pname = f"{namespace}{SEPARATOR}{pname}"
            if pname in self._parameters or pname in descriptors:
                raise ParameterAlreadyDeclaredException([pname])
            desc = copy.deepcopy(desc)
            desc.name = pname
            if isinstance(value, Parameter.Type):
                ptype, value = value, None  # typed, no value yet ("uninitialized")
                store_type = Parameter.Type.NOT_SET
            else:
                ptype = store_type = Parameter.Type.from_parameter_value(value)
            if ptype is Parameter.Type.NOT_SET and desc.type == not_set:
                desc.dynamic_typing = True
            if not desc.dynamic_typing:
                desc.type = ptype.value
            if not ignore_override and pname in self._parameter_overrides:
                override = self._parameter_overrides[pname]
                if not desc.dynamic_typing and desc.type != not_set and \
                        override.type_.value != desc.type:
                    raise InvalidParameterTypeException(
                        Parameter(pname, override.type_, override.value),
                        Parameter.Type(desc.type))
                declared.append(Parameter(pname, override.type_, override.value))
            else:
                declared.append(Parameter(pname, store_type, value))
            descriptors[pname] = desc
        result, refused = self._set_atomically(declared, descriptors=descriptors,
                                               declaring=True)
        if not result.successful:
            bad = refused if refused is not None else declared[0]
            raise InvalidParameterValueException(bad.name, bad.value, result.reason)
        return [self._parameters[p.name] for p in declared]

    def undeclare_parameter(self, name: str) -> None:
        if name not in self._parameters:
            raise ParameterNotDeclaredException(name)
        if self._descriptors[name].read_only:
            raise ParameterImmutableException(name)
        old = self._parameters.pop(name)
        self._descriptors.pop(name)
        self._publish_event([], [], [old])

    def has_parameter(self, name: str) -> bool:
        return name in self._parameters

    def get_parameter(self, name: str) -> Parameter:
        if name in self._parameters:
            p = self._parameters[name]
            if p.type_ is Parameter.Type.NOT_SET and not self._descriptors[name].dynamic_typing:
                raise ParameterUninitializedException(name)
            return p
        if self._allow_undeclared:
            return Parameter(name, Parameter.Type.NOT_SET, None)
        raise ParameterNotDeclaredException(name)

    def get_parameter_or(self, name: str, alternative_value: Parameter | None = None
                         ) -> Parameter:
        if alternative_value is None:
            alternative_value = Parameter(name, Parameter.Type.NOT_SET)
        return self._parameters.get(name, alternative_value)

    def get_parameters(self, names: list[str]) -> list[Parameter]:
        return [self.get_parameter(n) for n in names]

    def get_parameter_type(self, name: str) -> Parameter.Type:
        """The type of a declared parameter (``NOT_SET`` for an undeclared one when
        undeclared parameters are allowed, else ParameterNotDeclaredException)."""
        if name in self._parameters:
            return self._parameters[name].type_
        if self._allow_undeclared:
            return Parameter.Type.NOT_SET
        raise ParameterNotDeclaredException(name)

    def get_parameter_types(self, names: list[str]) -> list[Parameter.Type]:
        return [self.get_parameter_type(n) for n in names]

    def get_parameters_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        if prefix:
            prefix += SEPARATOR
        return {name[len(prefix):]: p for name, p in self._parameters.items()
                if name.startswith(prefix)}

    def describe_parameter(self, name: str) -> Message:
        if name not in self._descriptors:
            if self._allow_undeclared:
                return _msg("ParameterDescriptor")(name=name)
            raise ParameterNotDeclaredException(name)
        return self._descriptors[name]

    def describe_parameters(self, names: list[str]) -> list[Message]:
        return [self.describe_parameter(n) for n in names]

    def set_descriptor(self, name: str, descriptor: Message,
                       alternative_value: Any = None) -> Message:
        if name not in self._parameters:
            raise ParameterNotDeclaredException(name)
        current = self._parameters[name]
        not_set = _msg("ParameterType").PARAMETER_NOT_SET
        if not descriptor.dynamic_typing and descriptor.type != not_set and \
                descriptor.type != current.type_.value:
            raise InvalidParameterTypeException(current, Parameter.Type(descriptor.type))
        desc = copy.deepcopy(descriptor)
        desc.name = name
        reason = check_descriptor(current, desc, declaring=True)
        if reason is not None:
            raise InvalidParameterValueException(name, current.value, reason)
        self._descriptors[name] = desc
        return current.get_parameter_value()

    def set_parameters(self, parameter_list: list[Parameter]) -> list[Message]:
        """Set each parameter on its own (atomically per parameter); one result each."""
        for p in parameter_list:
            if p.name not in self._parameters and not self._allow_undeclared:
                raise ParameterNotDeclaredException(p.name)
        return [self._set_atomically([p])[0] for p in parameter_list]

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> Message:
        for p in parameter_list:
            if p.name not in self._parameters and not self._allow_undeclared:
                raise ParameterNotDeclaredException(p.name)
        return self._set_atomically(list(parameter_list))[0]

    def list_parameters(self, prefixes: list[str], depth: int) -> Message:
        """rcl_interfaces/ListParametersResult of the parameters under ``prefixes`` (all when
        none) with at most ``depth`` levels below them (0: recursive), sorted by name;
        ``prefixes`` of the result lists their parents. TypeError/ValueError for arguments
        of the wrong type or a negative depth, as in rclpy."""
        if not isinstance(prefixes, list) or not all(isinstance(p, str) for p in prefixes):
            raise TypeError("prefixes must be a list of str")
        if not isinstance(depth, int) or isinstance(depth, bool):
            raise TypeError("depth must be an int")
        if depth < 0:
            raise ValueError("depth must be >= 0")

        def shallow(rest: str) -> bool:
            return not depth or rest.count(SEPARATOR) < depth

        names: list[str] = []
        parents: list[str] = []
        for name in sorted(self._parameters):
            if not (shallow(name) if not prefixes else any(
                    name == p or (name.startswith(p + SEPARATOR) and shallow(name[len(p) + 1:]))
                    for p in prefixes)):
                continue
            names.append(name)
            if SEPARATOR in name:
                parent = name.rsplit(SEPARATOR, 1)[0]
                if parent not in parents:
                    parents.append(parent)
        return _msg("ListParametersResult")(names=names, prefixes=parents)

    def add_on_set_parameters_callback(
            self, callback: Callable[[list[Parameter]], Any]
    ) -> Callable[[list[Parameter]], Any]:
        """Register ``callback(params) -> SetParametersResult``; it can refuse a change."""
        self._on_set_callbacks.insert(0, callback)
        return callback

    def remove_on_set_parameters_callback(
            self, callback: Callable[[list[Parameter]], Any]) -> None:
        self._on_set_callbacks.remove(callback)

    def add_pre_set_parameters_callback(
            self, callback: Callable[[list[Parameter]], list[Parameter]]
    ) -> Callable[[list[Parameter]], list[Parameter]]:
        self._pre_set_callbacks.insert(0, callback)
        return callback

    def remove_pre_set_parameters_callback(
            self, callback: Callable[[list[Parameter]], list[Parameter]]) -> None:
        self._pre_set_callbacks.remove(callback)

    def add_post_set_parameters_callback(
            self, callback: Callable[[list[Parameter]], None]
    ) -> Callable[[list[Parameter]], None]:
        self._post_set_callbacks.insert(0, callback)
        return callback

    def remove_post_set_parameters_callback(
            self, callback: Callable[[list[Parameter]], None]) -> None:
        self._post_set_callbacks.remove(callback)

    def _set_atomically(self, parameters: list[Parameter], *,
                        descriptors: dict[str, Message] | None = None,
                        declaring: bool = False) -> tuple[Message, Parameter | None]:
        """Validate everything, ask the callbacks, then apply all or nothing.

        Returns the SetParametersResult and, for a refusal that concerns one parameter
        (not declared, refused by its descriptor, or the only one the callbacks judged),
        that parameter; else None.
        """
        Result = _msg("SetParametersResult")
        with self._lock:
            for pre_set in list(self._pre_set_callbacks):
                ok, modified = self.run_callback(pre_set, (list(parameters),),
                                                 what="pre-set parameters callback")
                if not ok:
                    return Result(successful=False,
                                  reason="a pre-set parameters callback raised"), None
                if modified is not None:
                    parameters = list(modified)
                    if not parameters:
                        return Result(successful=False, reason="parameter list cleared by "
                                                               "a pre-set callback"), None
            for p in parameters:
                desc = (descriptors or {}).get(p.name) or self._descriptors.get(p.name)
                if desc is None:
                    if not self._allow_undeclared:
                        return Result(successful=False,
                                      reason=f"Parameter '{p.name}' is not declared"), p
                    continue
                reason = check_descriptor(p, desc, declaring=declaring)
                if reason is not None:
                    return Result(successful=False, reason=reason), p
            judged = parameters[0] if len(parameters) == 1 else None
            for on_set in list(self._on_set_callbacks):
                ok, result = self.run_callback(on_set, (list(parameters),),
                                               what="on-set parameters callback")
                if not ok:
                    return Result(successful=False, reason="the on-set parameters callback "
                                  "raised an exception"), judged
                if result is None or not hasattr(result, "successful"):
                    return Result(successful=False, reason="the on-set parameters callback "
                                  "did not return a SetParametersResult"), judged
                if not result.successful:
                    return Result(successful=False, reason=result.reason), judged
            new: list[Parameter] = []
            changed: list[Parameter] = []
            deleted: list[Parameter] = []
            for p in parameters:
                if descriptors and p.name in descriptors:
                    self._descriptors[p.name] = descriptors[p.name]
                if p.type_ is Parameter.Type.NOT_SET and not declaring:
                    old = self._parameters.pop(p.name, None)
                    self._descriptors.pop(p.name, None)
                    if old is not None:
                        deleted.append(old)
                    continue
                if p.name not in self._descriptors:
                    self._descriptors[p.name] = _msg("ParameterDescriptor")(
                        name=p.name, type=p.type_.value)
                (changed if p.name in self._parameters else new).append(p)
                self._parameters[p.name] = p
            if "use_sim_time" in (p.name for p in changed) and not declaring:
                self._set_sim_time(bool(self._parameters["use_sim_time"].value))
        self._publish_event(new, changed, deleted)
        for post_set in list(self._post_set_callbacks):
            self.run_callback(post_set, (list(parameters),),
                              what="post-set parameters callback")
        return Result(successful=True, reason=""), None

    def _publish_event(self, new: list[Parameter], changed: list[Parameter],
                       deleted: list[Parameter]) -> None:
        pub = getattr(self, "_parameter_event_pub", None)  # None while it is being made
        if pub is None or pub.destroyed:
            return
        event = _msg("ParameterEvent")(
            stamp=self._clock.now().to_msg(), node=self.get_fully_qualified_name(),
            new_parameters=[p.to_parameter_msg() for p in new],
            changed_parameters=[p.to_parameter_msg() for p in changed],
            deleted_parameters=[p.to_parameter_msg() for p in deleted])
        try:
            pub.publish(event)
        except Exception as exc:
            self._logger.warning(f"could not publish a parameter event: {exc}")

    def __repr__(self) -> str:
        return f"Node({self.get_fully_qualified_name()!r})"


def _publish_if_alive(publisher: Publisher, message: Message) -> None:
    """A queued /rosout record: published unless its node has been destroyed since."""
    if not publisher.destroyed:
        publisher.publish(message)
