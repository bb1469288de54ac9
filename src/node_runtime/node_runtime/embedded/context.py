"""The runtime context: one Zenoh session per process (an rmw_zenoh "context"), its
graph cache, entity ids, signal handling and orderly shutdown.

``init()`` opens the session (config from :mod:`.session`), subscribes to
``@ros2_lv/<domain>/**`` with history (the graph cache, as rmw_zenoh does at context
initialisation), and installs SIGINT/SIGTERM handlers. Publications between entities of
one context take the intra-process path (:mod:`.intra_process`). ``shutdown()`` destroys every node
(undeclaring their liveliness tokens) and closes the session; an ``atexit`` hook does the
same if the program forgets.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
import time
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .args import RosArgs, parse_ros_args
from .exceptions import NotInitializedException
from .intra_process import IntraProcess
from .liveliness import EntityKind, Token, subscription_keyexpr
from .logger import get_logger, set_default_level, set_logger_level
from .send_queue import REPLY_CAPACITY, ROSOUT_CAPACITY, SendQueue
from .session import domain_id_from_env, init_zenoh_log, session_config

if TYPE_CHECKING:
    from .executor import SingleThreadedExecutor
    from .node import Node

__all__ = ["Context", "GraphCache", "default_context"]

_log = get_logger("node_runtime")


class GraphCache:
    """Every liveliness token of the domain: the ROS graph as this process sees it."""

    def __init__(self) -> None:
        self._tokens: dict[str, Token] = {}
        self._cond = threading.Condition()
        self.malformed = 0
        #: Changes with every change of the graph (cheap test for "still the same").
        self.generation = 0

    def on_sample(self, sample: Any) -> None:
        key = str(sample.key_expr)
        import zenoh

        with self._cond:
            if sample.kind == zenoh.SampleKind.DELETE:
                self._tokens.pop(key, None)
            else:
                try:
                    self._tokens[key] = Token.parse(key)
                except ValueError:
                    self.malformed += 1
                    return
            self.generation += 1
            self._cond.notify_all()

    def tokens(self, kind: EntityKind | None = None) -> list[Token]:
        with self._cond:
            values = list(self._tokens.values())
        return [t for t in values if kind is None or t.kind is kind]

    def wait_for(self, predicate: Callable[[list[Token]], bool],
                 timeout: float | None) -> bool:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while True:
                if predicate(list(self._tokens.values())):
                    return True
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return False
                self._cond.wait(timeout=0.1 if remaining is None else min(remaining, 0.1))


class Context:
    """What ``rclpy.context.Context`` is to rclpy: the process's middleware state."""

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._session: Any = None
        self._ok = False
        self._shutdown_reason: str | None = None
        self._next_id = 0
        self._nodes: weakref.WeakSet[Node] = weakref.WeakSet()
        self._executors: weakref.WeakSet[SingleThreadedExecutor] = weakref.WeakSet()
        self._on_shutdown: list[Callable[[], None]] = []
        self._graph_sub: Any = None
        self.graph = GraphCache()
        #: Publishers and subscriptions of this context, for intra-process delivery.
        self.intra_process = IntraProcess()
        #: Publishes the nodes' /rosout records, and sends their services' replies, off
        #: the executor (either can wait on a peer: :mod:`.send_queue`).
        self.rosout = SendQueue("rosout-writer", "log records", ROSOUT_CAPACITY)
        self.replies = SendQueue("service-replies", "service replies", REPLY_CAPACITY)
        self.args = RosArgs()
        self.domain_id = 0
        self.zid = ""

    # -- lifecycle ----------------------------------------------------------------------
    def init(self, args: list[str] | None = None, *, domain_id: int | None = None,
             install_signal_handlers: bool = True) -> None:
        import zenoh

        with self._lock:
            if self._ok:
                raise RuntimeError("Context.init() must only be called once")
            self.args = parse_ros_args(sys.argv if args is None else args)
            if None in self.args.log_levels:
                set_default_level(self.args.log_levels[None])
            for name, level in self.args.log_levels.items():
                if name is not None:
                    set_logger_level(name, level)
            self.domain_id = domain_id_from_env() if domain_id is None else int(domain_id)
            init_zenoh_log()
            self._session = zenoh.open(session_config())
            self.zid = str(self._session.zid())
            self._graph_sub = self._session.liveliness().declare_subscriber(
                subscription_keyexpr(self.domain_id),
                zenoh.handlers.Callback(self.graph.on_sample, indirect=True),
                history=True)
            self._ok = True
            self._shutdown_reason = None
        self._check_router()
        if install_signal_handlers:
            _install_signal_handlers(self)
        atexit.register(self.try_shutdown)

    def _check_router(self) -> None:
        text = os.environ.get("ZENOH_ROUTER_CHECK_ATTEMPTS", "1").strip() or "1"
        try:
            attempts = int(text)
        except ValueError:
            # rmw_zenoh reads it with strtoll, so text would mean 0 there: wait forever.
            # A typo should not hang a node; the default is kept and the value named.
            _log.warning(f"ZENOH_ROUTER_CHECK_ATTEMPTS={text!r} is not an integer; "
                         "checking for a router once (the default)")
            attempts = 1
        if attempts < 0:
            return
        tries = 0
        while True:
            if self._session.info.routers_zid():
                return
            tries += 1
            if attempts and tries >= attempts:
                break
            time.sleep(1.0)
        _log.warning("Unable to connect to a Zenoh router. Have you started a router with "
                     "`zenoh_router` (or `ros2 run rmw_zenoh_cpp rmw_zenohd`)? Nodes will "
                     "not discover each other until one runs.")

    def ok(self) -> bool:
        return self._ok

    @property
    def session(self) -> Any:
        if not self._ok:
            raise NotInitializedException()
        return self._session

    def next_entity_id(self) -> int:
        with self._lock:
            value = self._next_id
            self._next_id += 1
            return value

    def track_node(self, node: Node) -> None:
        """Destroy ``node`` at shutdown (rclpy's name; a node calls it when created)."""
        self._nodes.add(node)

    def untrack_node(self, node: Node) -> None:
        """Stop tracking a node destroyed before the context (rclpy's name)."""
        self._nodes.discard(node)

    def track_executor(self, executor: SingleThreadedExecutor) -> None:
        """Wake ``executor`` on a shutdown request or at shutdown (it calls this when made)."""
        self._executors.add(executor)

    @property
    def executors(self) -> list[SingleThreadedExecutor]:
        """The executors of this context still alive."""
        return list(self._executors)

    def on_shutdown(self, callback: Callable[[], None]) -> None:
        self._on_shutdown.append(callback)

    def request_shutdown(self, reason: str) -> None:
        """Ask spinning executors to stop (safe from a signal handler)."""
        self._shutdown_reason = reason
        for executor in list(self._executors):
            executor.wake()

    @property
    def shutdown_requested(self) -> bool:
        return self._shutdown_reason is not None

    def shutdown(self) -> None:
        with self._lock:
            if not self._ok:
                raise NotInitializedException("context is not initialized or already "
                                              "shut down")
            self._teardown()

    def try_shutdown(self) -> None:
        with self._lock:
            if self._ok:
                self._teardown()

    def _teardown(self) -> None:
        if self._shutdown_reason is None:
            self._shutdown_reason = "shutdown"
        for callback in list(self._on_shutdown):
            try:
                callback()
            except Exception as exc:  # shutdown must finish
                _log.error(f"shutdown callback failed: {exc!r}")
        for node in list(self._nodes):
            try:
                node.destroy_node()
            except Exception as exc:
                _log.error(f"destroying node during shutdown failed: {exc!r}")
        self.rosout.close()
        self.replies.close()
        try:
            if self._graph_sub is not None:
                self._graph_sub.undeclare()
        except Exception:
            pass
        try:
            self._session.close()
        except Exception as exc:
            _log.error(f"closing the Zenoh session failed: {exc!r}")
        self._ok = False
        for executor in list(self._executors):
            executor.wake()


default_context = Context()


_signals_installed = False
#: The contexts initialised with signal handlers: a signal reaches every one of them, as
#: rclpy's handler shuts down every context.
_signal_contexts: weakref.WeakSet[Context] = weakref.WeakSet()


def _install_signal_handlers(context: Context) -> None:
    """SIGINT: request shutdown, then the previous handler (KeyboardInterrupt by default).
    SIGTERM: request shutdown; a spinning executor tears its context down and raises
    ExternalShutdownException; if nothing spins, the handler tears down and exits with
    status 143. Both act on every context initialised with signal handlers. Handlers can
    only be installed from the main thread; elsewhere that is skipped."""
    global _signals_installed
    _signal_contexts.add(context)
    if _signals_installed or threading.current_thread() is not threading.main_thread():
        return
    previous_int = signal.getsignal(signal.SIGINT)

    def on_sigint(signum: int, frame: Any) -> None:
        for ctx in list(_signal_contexts):
            ctx.request_shutdown("SIGINT")
        if callable(previous_int):
            previous_int(signum, frame)
        else:
            raise KeyboardInterrupt

    def on_sigterm(signum: int, frame: Any) -> None:
        contexts = list(_signal_contexts)
        for ctx in contexts:
            ctx.request_shutdown("SIGTERM")
        if not any(e.is_spinning for ctx in contexts for e in ctx.executors):
            # Nobody will notice the request: shut down here and exit like SIGTERM would.
            for ctx in contexts:
                ctx.try_shutdown()
            raise SystemExit(128 + signal.SIGTERM)

    signal.signal(signal.SIGINT, on_sigint)
    signal.signal(signal.SIGTERM, on_sigterm)
    _signals_installed = True
