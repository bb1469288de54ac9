"""Writing a run as a rosbag2 directory with MCAP storage.

Uses ``rosbags`` (its rosbag2 ``Writer`` with the MCAP storage plugin and the ROS 2
Jazzy type store, so the bag carries Jazzy's message definitions and type hashes). Per
step ``k`` the bag holds, all stamped and logged at sim time ``t_k``, in this order:

- ``/clock`` (rosgraph_msgs/msg/Clock);
- ``/setpoint`` and ``/disturbance``: at ``t_0`` and then only when their value changes
  (a scenario node publishes on change; the analysis holds the latest value);
- ``/joint_states``: measured ``[θ, ψ]`` and ``[θ̇, ψ̇]`` at ``t_k``;
- ``/motor_voltages``: the command answering that state, applied over ``[t_k, t_k+1)``;
- ``/diagnostics``: one ``DiagnosticStatus`` with the controller's diagnostics as strings
  (:mod:`heli_contract.diagnostics`).

The payloads come from bulk encoders (:mod:`experiments.cdr`) that write the same bytes
as ``rosbags``' serialiser; ``serializer="rosbags"`` uses the latter.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bag_common import BAG_VERSION, BagError, add_topic, typestore
from experiments.cdr import (
    encode_diagnostic_array,
    encode_diagnostic_arrays,
    encode_fixed,
    layout_clock,
    layout_float64_multiarray,
    layout_joint_state,
)
from experiments.rundata import RunData
from experiments.scenario import change_steps
from heli_contract.diagnostics import (
    HARDWARE_ID,
    encode_status,
    status_level,
    status_message,
    value_columns,
)
from heli_contract.topics import BAG_TOPIC_TYPES, JOINT_NAMES

__all__ = ["write_run_bag"]


def _status_args(diag: Mapping[str, Any], node: str) -> tuple[int, str, str, str,
                                                              list[tuple[str, str]]]:
    """:func:`~experiments.cdr.encode_diagnostic_array`'s status arguments."""
    fields = encode_status(diag, node)
    return fields.level, fields.name, fields.message, fields.hardware_id, list(fields.values)


def _payloads_rosbags(run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                      node: str, steps: Mapping[str, list[int]]) -> dict[str, list[bytes]]:
    """Every message serialised by ``rosbags`` (the reference path)."""
    ts = typestore()
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    JointState, Clock = T["sensor_msgs/msg/JointState"], T["rosgraph_msgs/msg/Clock"]
    F64, Layout = T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayLayout"]
    DArray = T["diagnostic_msgs/msg/DiagnosticArray"]
    DStatus = T["diagnostic_msgs/msg/DiagnosticStatus"]
    KeyValue = T["diagnostic_msgs/msg/KeyValue"]
    ser = ts.serialize_cdr
    names = list(JOINT_NAMES)
    empty = np.zeros(0, dtype=np.float64)
    layout = Layout(dim=[], data_offset=0)

    def header(ns: int) -> Any:
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                      frame_id="")

    stamps = run.stamps_ns.tolist()
    cstamps = run.command_stamps_ns.tolist()
    out: dict[str, list[bytes]] = {}
    out["/clock"] = [ser(Clock(clock=header(ns).stamp), Clock.__msgtype__) for ns in stamps]
    out["/joint_states"] = [
        ser(JointState(header=header(ns), name=names, position=run.position[k].copy(),
                       velocity=run.velocity[k].copy(), effort=empty), JointState.__msgtype__)
        for k, ns in enumerate(stamps)]
    out["/setpoint"] = [
        ser(JointState(header=header(stamps[k]), name=names, position=run.setpoint[k].copy(),
                       velocity=empty, effort=empty), JointState.__msgtype__)
        for k in steps["/setpoint"]]
    out["/disturbance"] = [
        ser(F64(layout=layout, data=run.disturbance[k].copy()), F64.__msgtype__)
        for k in steps["/disturbance"]]
    out["/motor_voltages"] = [ser(F64(layout=layout, data=run.command[j].copy()), F64.__msgtype__)
                              for j in range(len(cstamps))]
    diags = []
    for j, ns in enumerate(cstamps):
        fields = encode_status(diagnostics[j], node)
        status = DStatus(level=fields.level, name=fields.name, message=fields.message,
                         hardware_id=fields.hardware_id,
                         values=[KeyValue(key=k, value=v) for k, v in fields.values])
        diags.append(ser(DArray(header=header(ns), status=[status]), DArray.__msgtype__))
    out["/diagnostics"] = diags
    return out


def _payloads_fast(run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                   node: str, steps: Mapping[str, list[int]]) -> dict[str, list[bytes]]:
    """The same bytes as :func:`_payloads_rosbags`, from ``rosbags``-made templates filled
    in bulk (:func:`experiments.cdr.encode_fixed`) and the string-only diagnostics encoder."""
    ts = typestore()
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    JointState, Clock = T["sensor_msgs/msg/JointState"], T["rosgraph_msgs/msg/Clock"]
    F64, Layout = T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayLayout"]
    ser = ts.serialize_cdr
    zero_header = Header(stamp=Time(sec=0, nanosec=0), frame_id="")
    names = list(JOINT_NAMES)
    two, empty = np.zeros(2), np.zeros(0)
    js_t = bytes(ser(JointState(header=zero_header, name=names, position=two, velocity=two,
                                effort=empty), JointState.__msgtype__))
    sp_t = bytes(ser(JointState(header=zero_header, name=names, position=two, velocity=empty,
                                effort=empty), JointState.__msgtype__))
    f64_t = bytes(ser(F64(layout=Layout(dim=[], data_offset=0), data=two), F64.__msgtype__))
    clock_t = bytes(ser(Clock(clock=zero_header.stamp), Clock.__msgtype__))

    def rows(matrix: np.ndarray) -> list[bytes]:
        return [row.tobytes() for row in matrix]

    sp_idx, dist_idx = steps["/setpoint"], steps["/disturbance"]
    out: dict[str, list[bytes]] = {
        "/clock": rows(encode_fixed(clock_t, layout_clock(clock_t), run.stamps_ns, {})),
        "/joint_states": rows(encode_fixed(
            js_t, layout_joint_state(js_t), run.stamps_ns,
            {"position": run.position, "velocity": run.velocity})),
        "/setpoint": rows(encode_fixed(
            sp_t, layout_joint_state(sp_t), run.stamps_ns[sp_idx],
            {"position": run.setpoint[sp_idx]})),
        "/disturbance": rows(encode_fixed(f64_t, layout_float64_multiarray(f64_t), None,
                                          {"data": run.disturbance[dist_idx]})),
        "/motor_voltages": rows(encode_fixed(f64_t, layout_float64_multiarray(f64_t), None,
                                             {"data": run.command})),
    }
    cache: dict[str, bytes] = {}
    stamps = run.command_stamps_ns.tolist()
    columns = value_columns(diagnostics)
    if columns is None:
        out["/diagnostics"] = [
            encode_diagnostic_array(ns, *_status_args(diagnostics[j], node), cache=cache)
            for j, ns in enumerate(stamps)]
        return out
    keys, texts = columns
    levels = [status_level(d) for d in diagnostics]
    messages = [status_message(d) for d in diagnostics]
    out["/diagnostics"] = encode_diagnostic_arrays(stamps, levels, node, messages, HARDWARE_ID,
                                                   keys, texts)
    return out


def write_run_bag(path: str | Path, run: RunData, diagnostics: Sequence[Mapping[str, Any]],
                  *, controller_node: str = "controller", serializer: str = "fast") -> Path:
    """Write ``run`` as a rosbag2 directory with MCAP storage at ``path`` (must not exist).

    Args:
        path: The bag directory to create.
        run: The signals; every ``run.command_stamps_ns`` must be a ``joint_states`` stamp.
        diagnostics: One flat dict per command (the controller's ``diagnostics.as_dict()``).
        controller_node: ``DiagnosticStatus.name`` (the controller node's name).
        serializer: ``"fast"`` (bulk encoders, the default) or ``"rosbags"`` (every
            message through ``rosbags``' serialiser); both write the same bytes.

    Returns:
        ``path`` as a :class:`~pathlib.Path`. On any error nothing is left at ``path``.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.exists():
        raise BagError(f"{path}: exists already; a bag is never overwritten")
    m = run.command_stamps_ns.shape[0]
    if len(diagnostics) != m:
        raise BagError(f"diagnostics: {len(diagnostics)} entries for {m} commands")
    step_of = {int(ns): k for k, ns in enumerate(run.stamps_ns.tolist())}
    try:
        cmd_steps = [step_of[int(ns)] for ns in run.command_stamps_ns.tolist()]
    except KeyError as err:
        raise BagError(f"motor_voltages: stamp {err} ns is not a joint_states stamp") from None
    steps = {"/setpoint": change_steps(run.setpoint),
             "/disturbance": change_steps(run.disturbance)}
    if serializer == "fast":
        payloads = _payloads_fast(run, diagnostics, controller_node, steps)
    elif serializer == "rosbags":
        payloads = _payloads_rosbags(run, diagnostics, controller_node, steps)
    else:
        raise BagError(f"serializer: {serializer!r} is not 'fast' or 'rosbags'")
    # Per step: clock, setpoint/disturbance on change, joint_states, then the answer.
    at_step: dict[str, dict[int, int]] = {
        "/setpoint": {k: i for i, k in enumerate(steps["/setpoint"])},
        "/disturbance": {k: i for i, k in enumerate(steps["/disturbance"])},
        "/motor_voltages": {k: j for j, k in enumerate(cmd_steps)},
    }
    writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        conns = {topic: add_topic(writer, topic, msgtype)
                 for topic, msgtype in BAG_TOPIC_TYPES.items()}
        write = writer.write
        c_clock, c_sp, c_dist = conns["/clock"], conns["/setpoint"], conns["/disturbance"]
        c_js, c_mv, c_diag = conns["/joint_states"], conns["/motor_voltages"], conns["/diagnostics"]
        p_clock, p_sp, p_dist = payloads["/clock"], payloads["/setpoint"], payloads["/disturbance"]
        p_js, p_mv, p_diag = (payloads["/joint_states"], payloads["/motor_voltages"],
                              payloads["/diagnostics"])
        sp_at, dist_at, mv_at = (at_step["/setpoint"], at_step["/disturbance"],
                                 at_step["/motor_voltages"])
        for k, ns in enumerate(run.stamps_ns.tolist()):
            write(c_clock, ns, p_clock[k])
            i = sp_at.get(k)
            if i is not None:
                write(c_sp, ns, p_sp[i])
            i = dist_at.get(k)
            if i is not None:
                write(c_dist, ns, p_dist[i])
            write(c_js, ns, p_js[k])
            j = mv_at.get(k)
            if j is not None:
                write(c_mv, ns, p_mv[j])
                write(c_diag, ns, p_diag[j])
    except BaseException:
        writer.abort()
        shutil.rmtree(path, ignore_errors=True)  # never leave half a bag behind
        raise
    writer.close()
    return path
