"""Runtime selection: NODE_RUNTIME=auto|rclpy|embedded, and what the seam exports."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from node_runtime.selection import RuntimeSelectionError, choose_runtime


def _run(code: str, value: str | None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("NODE_RUNTIME", None)
    if value is not None:
        env["NODE_RUNTIME"] = value
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=60)


def test_choice_follows_the_variable() -> None:
    assert choose_runtime({"NODE_RUNTIME": "embedded"}) == "embedded"
    # rclpy cannot be installed on this machine, so auto falls back and rclpy is an error
    assert choose_runtime({}) == "embedded"
    assert choose_runtime({"NODE_RUNTIME": "Auto"}) == "embedded"
    with pytest.raises(ImportError, match="rclpy"):
        choose_runtime({"NODE_RUNTIME": "rclpy"})
    with pytest.raises(RuntimeSelectionError, match="NODE_RUNTIME"):
        choose_runtime({"NODE_RUNTIME": "dds"})


def test_the_seam_exports_the_embedded_names_and_messages() -> None:
    out = _run("import node_runtime as rt\n"
               "from node_runtime.msg import JointState\n"
               "from node_runtime.srv import SetParameters\n"
               "m = JointState(); m.name = ['pitch', 'yaw']; m.position = [0.1, 0.2]\n"
               "d = rt.ParameterDescriptor(floating_point_range=[rt.FloatingPointRange("
               "from_value=0.0, to_value=1.0)])\n"
               "print(rt.RUNTIME, type(m).__name__, list(m.position), "
               "SetParameters.Request.__name__, rt.Node.__module__, "
               "rt.SetParametersResult(successful=False, reason='r').reason)", "embedded")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["embedded", "JointState", "[0.1,", "0.2]",
                                  "SetParameters_Request", "node_runtime.embedded.node", "r"]
    assert "[node_runtime] using" not in out.stderr   # logged at init(), not at import


def test_forcing_rclpy_without_ros_fails_with_a_clear_message() -> None:
    out = _run("import node_runtime", "rclpy")
    assert out.returncode != 0
    assert "NODE_RUNTIME=rclpy but rclpy cannot be imported" in out.stderr
