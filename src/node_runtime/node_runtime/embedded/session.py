"""Zenoh session and router configuration, with rmw_zenoh's defaults and variables.

* ``ZENOH_SESSION_CONFIG_URI``: a Zenoh config file for node sessions (replaces ours).
* ``ZENOH_ROUTER_CONFIG_URI``: the same for the router entry point.
* ``ZENOH_CONFIG_OVERRIDE``: ``key=value;key=value`` (JSON5 values) applied last, as
  rmw_zenoh (Jazzy >= 0.2.3) does.
* ``ROS_DOMAIN_ID``: the domain, 0 by default.
* ``RUST_LOG``: the level of Zenoh's own log, which zenoh-python writes to stdout
  (``error`` when unset, as rmw_zenoh starts it): a transport closed on a peer that
  stopped reading, a lease that expired, a link that could not be opened
  (:func:`init_zenoh_log`).

Defaults (rmw_zenoh's ``DEFAULT_RMW_ZENOH_SESSION_CONFIG.json5``): peer mode, connect to
``tcp/localhost:7447``, listen on ``tcp/localhost:0``, multicast scouting off, gossip
scouting on (to routers, autoconnect to routers and peers), timestamping on, endless
connect retries (so a restarted router is reconnected to), 600 s query timeout.
The router's (``DEFAULT_RMW_ZENOH_ROUTER_CONFIG.json5``) listens on ``tcp/[::]:7447``;
ours listens on ``tcp/127.0.0.1:7447`` unless configured otherwise.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "DEFAULT_ROUTER_ENDPOINT",
    "ConfigError",
    "domain_id_from_env",
    "init_zenoh_log",
    "router_config",
    "session_config",
    "write_session_config_file",
]

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_CONNECT_ENDPOINT = "tcp/localhost:7447"

_SESSION_DEFAULTS: dict[str, Any] = {
    "mode": "peer",
    "connect/endpoints": [DEFAULT_CONNECT_ENDPOINT],
    "connect/timeout_ms": {"router": -1, "peer": -1, "client": 0},
    "connect/exit_on_failure": {"router": False, "peer": False, "client": True},
    "connect/retry": {"period_init_ms": 1000, "period_max_ms": 4000,
                      "period_increase_factor": 2},
    "listen/endpoints": ["tcp/localhost:0"],
    "scouting/multicast/enabled": False,
    "scouting/gossip/enabled": True,
    "scouting/gossip/multihop": False,
    "scouting/gossip/target": {"router": ["router", "peer"], "peer": ["router"]},
    "scouting/gossip/autoconnect": {"router": [], "peer": ["router", "peer"]},
    "timestamping/enabled": {"router": True, "peer": True, "client": True},
    "queries_default_timeout": 600000,
}

_ROUTER_DEFAULTS: dict[str, Any] = {
    "mode": "router",
    "listen/endpoints": [DEFAULT_ROUTER_ENDPOINT],
    "connect/endpoints": [],
    "scouting/multicast/enabled": False,
    "scouting/gossip/enabled": True,
    "scouting/gossip/multihop": False,
    "scouting/gossip/target": {"router": ["router", "peer"], "peer": ["router"]},
    "timestamping/enabled": {"router": True, "peer": True, "client": True},
    "routing/router/peers_failover_brokering": True,
}


class ConfigError(ValueError):
    """A configuration variable or file that cannot be used (names which and why)."""


def domain_id_from_env(env: Mapping[str, str] | None = None) -> int:
    """``ROS_DOMAIN_ID`` as an int (0 when unset or empty)."""
    env = os.environ if env is None else env
    text = env.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    if not text.isdigit():
        raise ConfigError(f"ROS_DOMAIN_ID must be a non-negative integer, got {text!r}")
    return int(text)


def init_zenoh_log() -> None:
    """Start Zenoh's own log (on stdout) at ``RUST_LOG``'s level, ``error`` when unset, as
    rmw_zenoh does when it opens a session; a second call changes nothing."""
    import zenoh

    zenoh.init_log_from_env_or("error")


def _apply(config: Any, items: Mapping[str, Any]) -> None:
    for key, value in items.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as exc:  # zenoh raises ZError
            raise ConfigError(f"cannot set Zenoh config {key}={value!r}: {exc}") from exc


def _from_file(path_text: str, variable: str) -> Any:
    import zenoh

    path = Path(path_text)
    if not path.is_file():
        raise ConfigError(f"{variable}={path_text!r}: no such file")
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as exc:
        raise ConfigError(f"{variable}={path_text!r}: not a valid Zenoh config: {exc}") from exc


def _apply_override(config: Any, env: Mapping[str, str]) -> None:
    text = env.get("ZENOH_CONFIG_OVERRIDE", "").strip()
    if not text:
        return
    for item in filter(None, (part.strip() for part in text.split(";"))):
        if "=" not in item:
            raise ConfigError(f"ZENOH_CONFIG_OVERRIDE item {item!r} must be key=value")
        key, value = item.split("=", 1)
        try:
            config.insert_json5(key.strip(), value.strip())
        except Exception as exc:
            raise ConfigError(f"ZENOH_CONFIG_OVERRIDE {key}={value}: {exc}") from exc


def session_config(env: Mapping[str, str] | None = None,
                   overrides: Mapping[str, Any] | None = None) -> Any:
    """The ``zenoh.Config`` for a node's session."""
    import zenoh

    env = os.environ if env is None else env
    uri = env.get("ZENOH_SESSION_CONFIG_URI", "").strip()
    if uri:
        config = _from_file(uri, "ZENOH_SESSION_CONFIG_URI")
    else:
        config = zenoh.Config()
        _apply(config, _SESSION_DEFAULTS)
    if overrides:
        _apply(config, overrides)
    _apply_override(config, env)
    return config


def router_config(listen: list[str] | None = None,
                  env: Mapping[str, str] | None = None) -> Any:
    """The ``zenoh.Config`` for the router entry point (``--listen`` wins over the file)."""
    import zenoh

    env = os.environ if env is None else env
    uri = env.get("ZENOH_ROUTER_CONFIG_URI", "").strip()
    if uri:
        config = _from_file(uri, "ZENOH_ROUTER_CONFIG_URI")
        config.insert_json5("mode", '"router"')
    else:
        config = zenoh.Config()
        _apply(config, _ROUTER_DEFAULTS)
    if listen:
        _apply(config, {"listen/endpoints": list(listen)})
    _apply_override(config, env)
    return config


def write_session_config_file(path: str | Path, connect: list[str], *,
                              listen: list[str] | None = None) -> Path:
    """Write a JSON5 session config (our defaults, other endpoints): for tests and scripts."""
    doc: dict[str, Any] = {}
    items = dict(_SESSION_DEFAULTS)
    items["connect/endpoints"] = list(connect)
    if listen is not None:
        items["listen/endpoints"] = list(listen)
    for key, value in items.items():
        node = doc
        *parents, leaf = key.split("/")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    from heli_contract.atomic_files import write_text_atomically

    return write_text_atomically(Path(path), json.dumps(doc, indent=2))
