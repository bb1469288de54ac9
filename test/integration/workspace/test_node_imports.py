"""Every node runs unchanged on rclpy: node modules take the middleware from the seam
(``node_runtime``, ``node_runtime.msg``, ``node_runtime.srv``) only, and use none of the
embedded runtime's own options (docs/runtime.md, "Differences from rclpy").

The node modules are found by name, so every node added later is checked too:
``src/*/*/node.py``, ``src/*/*/*_node.py``, every module of ``heli_nodes``, and the
composition executables (``src/*/*/heli_loop.py``: several nodes in one process).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[3]
SRC = REPO_ROOT / "src"
NODE_MODULES = sorted({*SRC.glob("*/*/node.py"), *SRC.glob("*/*/*_node.py"),
                       *SRC.glob("heli_nodes/heli_nodes/*.py"), *SRC.glob("*/*/heli_loop.py")})
#: The seam's public modules, and its command-line helpers (``node_runtime.usage``:
#: which arguments are the program's own, ``--help``), which import no middleware.
SEAM = {"node_runtime", "node_runtime.msg", "node_runtime.srv", "node_runtime.usage"}
#: Middleware a node must not import itself.
MIDDLEWARE = {"rclpy", "rcl_interfaces", "rosidl_runtime_py", "rosidl_parser",
              "builtin_interfaces", "std_msgs", "sensor_msgs", "diagnostic_msgs",
              "rosgraph_msgs", "message_filters", "zenoh"}
#: What only the embedded runtime has: a subscription's ``last_attachment``, a node's
#: ``callback_errors``. (``create_subscription(..., raw=True)`` and publishing bytes are
#: rclpy's too: its Jazzy ``Node.create_subscription`` takes ``raw``.) No keyword is
#: embedded-only today; the check stays for the next one.
EMBEDDED_KEYWORDS: set[str] = set()
EMBEDDED_ATTRIBUTES = {"last_attachment", "callback_errors"}


def _imported(node: ast.AST) -> list[str]:
    """The modules an import statement (or ``importlib.import_module("x")``) names."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom) and not node.level and node.module:
        if node.module == "node_runtime":
            return [node.module] + [f"node_runtime.{a.name}" for a in node.names
                                    if a.name in {"embedded", "embedded_binding",
                                                  "rclpy_binding"}]
        return [node.module]
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute | ast.Name)
            and getattr(node.func, "attr", getattr(node.func, "id", "")) in
            {"import_module", "__import__"}
            and node.args and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)):
        return [node.args[0].value]
    return []


def violations(source: str, where: str = "<node>") -> list[str]:
    """What in ``source`` would not run unchanged on rclpy, one line each."""
    found = []
    for node in ast.walk(ast.parse(source)):
        line = getattr(node, "lineno", 0)
        for module in _imported(node):
            top = module.split(".")[0]
            if top in MIDDLEWARE:
                found.append(f"{where}:{line}: imports the middleware {module}")
            elif top == "node_runtime" and module not in SEAM:
                found.append(f"{where}:{line}: imports {module}, not the seam "
                             f"({', '.join(sorted(SEAM))})")
        if isinstance(node, ast.Call):
            found += [f"{where}:{line}: passes the embedded-only option {kw.arg}="
                      for kw in node.keywords if kw.arg in EMBEDDED_KEYWORDS]
        if isinstance(node, ast.Attribute) and node.attr in EMBEDDED_ATTRIBUTES:
            found.append(f"{where}:{line}: uses the embedded-only attribute {node.attr}")
    return found


def test_the_node_modules_are_found():
    names = {p.relative_to(SRC).as_posix() for p in NODE_MODULES}
    assert {"epsac_controller/epsac_controller/node.py",
            "lqr_controller/lqr_controller/node.py",
            "heli_nodes/heli_nodes/controller_node.py",
            "experiments/experiments/heli_loop.py"} <= names


@pytest.mark.parametrize("path", NODE_MODULES, ids=lambda p: p.relative_to(SRC).as_posix())
def test_node_modules_use_only_the_seam(path):
    assert violations(path.read_text(encoding="utf-8"), str(path.relative_to(REPO_ROOT))) == []


@pytest.mark.parametrize(("source", "why"), [
    ("import rclpy", "imports the middleware rclpy"),
    ("from rclpy.node import Node", "imports the middleware rclpy.node"),
    ("from std_msgs.msg import String", "imports the middleware std_msgs.msg"),
    ("def f():\n    import zenoh", "imports the middleware zenoh"),
    ("from node_runtime.embedded import Context", "imports node_runtime.embedded, not the seam"),
    ("from node_runtime import embedded_binding", "imports node_runtime.embedded_binding"),
    ("import node_runtime.rclpy_binding", "imports node_runtime.rclpy_binding"),
    ("importlib.import_module('rclpy')", "imports the middleware rclpy"),
    ("n = node.callback_errors", "embedded-only attribute callback_errors"),
])
def test_the_check_finds_what_would_not_run_on_rclpy(source, why):
    found = violations(source)
    assert len(found) == 1 and why in found[0], found


def test_the_seam_is_allowed():
    assert violations("import node_runtime as rt\nfrom node_runtime.msg import JointState\n"
                      "from node_runtime import ParameterSpec, run_node\n"
                      "from node_runtime.srv import SetParameters\n") == []


def test_the_keyword_check_finds_an_embedded_only_keyword(monkeypatch):
    monkeypatch.setitem(globals(), "EMBEDDED_KEYWORDS", {"intra_only"})
    found = violations("node.create_subscription(T, 'x', cb, 10, intra_only=True)")
    assert len(found) == 1 and "embedded-only option intra_only=" in found[0], found
    assert violations("node.create_subscription(T, 'x', cb, 10, raw=True)") == []
