"""Reading a run back from a rosbag2 directory, for analysis.

Works on any bag with the contract's topics (one made by ``ros2 bag record`` on the node
graph as well): it reads only the topics the analysis needs
(:func:`~experiments.bag_raw.read_raw_topics`), decodes them
(:mod:`experiments.bag_decode`) and puts them on one time base: ``setpoint`` and
``disturbance`` held onto the ``joint_states`` stamps, the diagnostics matched to the
commands. ``exact=True`` decodes every message with ``rosbags``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from experiments.bag_common import BagError
from experiments.bag_decode import decode_arrays, decode_diagnostics, decode_joint_states
from experiments.bag_raw import read_raw_topics
from experiments.rundata import RunData
from heli_contract.topics import BAG_TOPIC_TYPES

__all__ = ["read_run_bag"]

_REQUIRED = ("/joint_states", "/setpoint", "/motor_voltages")
_OPTIONAL = ("/disturbance", "/diagnostics")


def _hold(stamps: np.ndarray, msg_stamps: np.ndarray, values: np.ndarray,
          default: float = 0.0) -> np.ndarray:
    """The latest ``values`` row at or before each of ``stamps`` (the first row before the
    first message; ``default`` if there is no message)."""
    if msg_stamps.size == 0:
        return np.full((stamps.size, values.shape[1] if values.ndim == 2 else 2), default)
    idx = np.searchsorted(msg_stamps, stamps, side="right") - 1
    return values[np.clip(idx, 0, None)]


def _end_ns(info: dict[str, Any]) -> int | None:
    """The stamp of the scenario's last sample ``t_N`` when ``run.yaml`` says (``None``
    otherwise): a graph's simulator may step past it while the graph stops."""
    scenario = info.get("scenario") if isinstance(info, dict) else None
    try:
        duration, ts = float(scenario["duration"]), float(scenario["Ts"])  # type: ignore[index]
    except (TypeError, KeyError, ValueError):
        return None
    return round(duration / ts) * round(ts * 1e9)


def _first_per_stamp(stamps: np.ndarray, end_ns: int | None = None) -> np.ndarray:
    """Indices that put ``stamps`` in order, keeping the first message of each stamp and
    none stamped after ``end_ns``: a graph bag holds the simulator's resent
    ``joint_states(k)`` and the controller's re-answers (``docs/graph.md``, lockstep),
    which repeat the sample they stand for."""
    order = np.argsort(stamps, kind="stable")
    if end_ns is not None:
        order = order[stamps[order] <= end_ns]
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.diff(stamps[order]) != 0
    return order[keep]


def read_run_bag(path: str | Path, *, exact: bool = False) -> RunData:
    """Read the run recorded in the bag directory ``path`` (see the module docstring).

    ``setpoint`` and ``disturbance`` are held onto the ``joint_states`` stamps (latest
    message at or before each), ``requested`` voltages and solve times are matched to
    ``motor_voltages`` by stamp. ``run.yaml`` beside the bag, when present, is parsed into
    ``RunData.info``.

    Raises:
        BagError: Not a bag, a required topic is missing, or its type is not the contract's.
    """
    path = Path(path)
    wanted = list(_REQUIRED + _OPTIONAL)
    raws = read_raw_topics(path, wanted, exact=exact)
    for topic in _REQUIRED:
        if topic not in raws:
            raise BagError(f"{path}: topic {topic} ({BAG_TOPIC_TYPES[topic]}) is missing;"
                           f" the bag has: {', '.join(sorted(raws)) or 'none of the contract'}")
    for topic, raw in raws.items():
        if raw.msgtype != BAG_TOPIC_TYPES[topic]:
            raise BagError(f"{path}: topic {topic} has type {raw.msgtype},"
                           f" expected {BAG_TOPIC_TYPES[topic]}")
    info: dict[str, Any] = {}
    run_yaml = path / "run.yaml"
    if run_yaml.is_file():
        import yaml

        from heli_contract.bounded_yaml import load_yaml, read_yaml_file

        try:
            info = load_yaml(read_yaml_file(run_yaml)) or {}
        except UnicodeDecodeError as err:
            raise BagError(f"{run_yaml}: not UTF-8 text: {err}") from None
        except yaml.YAMLError as err:
            raise BagError(f"{run_yaml}: not valid YAML: {' '.join(str(err).split())}") from None
        if not isinstance(info, dict):
            raise BagError(f"{run_yaml}: expected a mapping (scenario, controller, ...), got"
                           f" {type(info).__name__}")
    end_ns = _end_ns(info)
    js = decode_joint_states(raws["/joint_states"], exact, "/joint_states")
    order = _first_per_stamp(js["stamp_ns"], end_ns)
    stamps = js["stamp_ns"][order]
    if stamps.size < 2:
        raise BagError(f"{path}: /joint_states has {stamps.size} messages; need at least 2")
    sp = decode_joint_states(raws["/setpoint"], exact, "/setpoint")
    sp_order = np.argsort(sp["stamp_ns"], kind="stable")
    if sp["stamp_ns"].size == 0:
        raise BagError(f"{path}: /setpoint has no messages")
    setpoint = _hold(stamps, sp["stamp_ns"][sp_order], sp["position"][sp_order])
    if "/disturbance" in raws and len(raws["/disturbance"]):
        dist_raw = raws["/disturbance"]
        values = decode_arrays(dist_raw, exact, "/disturbance")
        disturbance = _hold(stamps, dist_raw.log_ns, values)
    else:
        disturbance = np.zeros((stamps.size, 2))
    cmd_raw = raws["/motor_voltages"]
    cmd_once = _first_per_stamp(cmd_raw.log_ns, None if end_ns is None else end_ns - 1)
    command = decode_arrays(cmd_raw, exact, "/motor_voltages")[cmd_once]
    cmd_stamps = cmd_raw.log_ns[cmd_once]
    requested = np.full(command.shape, np.nan)
    solve = np.full(cmd_stamps.shape, np.nan)
    if "/diagnostics" in raws and len(raws["/diagnostics"]):
        diag_raw = raws["/diagnostics"]
        diag_values = decode_diagnostics(diag_raw, exact)
        # The controller's (a graph's simulator shares the topic and reports none).
        own = np.isfinite(diag_values["requested_v_mp"])
        diag_ns = diag_raw.log_ns[own]
        diag_values = {k: v[own] for k, v in diag_values.items()}
        pos = np.searchsorted(diag_ns, cmd_stamps)
        ok = (pos < diag_ns.size)
        ok[ok] &= diag_ns[pos[ok]] == cmd_stamps[ok]
        requested[ok, 0] = diag_values["requested_v_mp"][pos[ok]]
        requested[ok, 1] = diag_values["requested_v_my"][pos[ok]]
        solve[ok] = diag_values["solve_time_s"][pos[ok]]
    return RunData(
        stamps_ns=stamps, position=js["position"][order], velocity=js["velocity"][order],
        setpoint=setpoint, disturbance=disturbance, command_stamps_ns=cmd_stamps,
        command=command, requested=requested, solve_time_s=solve, name=path.name, info=info,
    )
