"""Every package under src/ is a genuine ament_python package (issue 2, item 1).

Parsed with catkin_pkg (what colcon-ros and rosdep use), not with string matching.
"""

from __future__ import annotations

import ast
import configparser
from pathlib import Path

import pytest
import yaml
from catkin_pkg.package import parse_package

REPO_ROOT = Path(__file__).resolve().parents[3]
PACKAGES = sorted(p.parent.name for p in (REPO_ROOT / "src").glob("*/package.xml"))
EXPECTED = {"epsac_controller", "experiments", "heli_contract", "heli_nodes", "heli_sim",
            "lqr_controller", "node_runtime"}
#: Packages without nodes: no middleware dependency and no parameter files.
LIBRARIES = {"heli_contract"}
#: Packages of code the nodes share: the middleware seam, no nodes, no parameter files.
NODE_LIBRARIES = {"heli_nodes"}
NODE_PACKAGES = sorted(set(PACKAGES) - LIBRARIES - NODE_LIBRARIES)


def test_workspace_has_the_expected_packages() -> None:
    assert set(PACKAGES) == EXPECTED
    for name in ("colcon.meta", "README.md"):
        assert (REPO_ROOT / name).is_file(), name
    assert (REPO_ROOT / "test").is_dir()


def _setup_call_keywords(setup_py: Path) -> dict[str, ast.AST]:
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            return {kw.arg: kw.value for kw in node.keywords if kw.arg}
    raise AssertionError(f"{setup_py}: no setup() call")


@pytest.mark.parametrize("name", PACKAGES)
def test_package_xml_is_format_3_ament_python(name: str) -> None:
    pkg = parse_package(str(REPO_ROOT / "src" / name / "package.xml"))
    assert pkg.package_format == 3
    assert pkg.name == name
    assert pkg.get_build_type() == "ament_python"
    exec_deps = {d.name for d in pkg.exec_depends}
    if name in LIBRARIES:
        assert not exec_deps & {"rclpy", "node_runtime"}, exec_deps
    else:
        assert "rclpy" in exec_deps
    assert pkg.licenses and pkg.maintainers


@pytest.mark.parametrize("name", PACKAGES)
def test_setup_py_matches_package_xml(name: str) -> None:
    root = REPO_ROOT / "src" / name
    pkg = parse_package(str(root / "package.xml"))
    kw = _setup_call_keywords(root / "setup.py")
    assert ast.literal_eval(kw["version"]) == pkg.version
    source = (root / "setup.py").read_text()
    assert f'package_name = "{name}"' in source
    assert "share/ament_index/resource_index/packages" in source
    assert (root / "resource" / name).is_file(), "ament index marker resource/<package>"
    assert (root / name / "__init__.py").is_file()


@pytest.mark.parametrize("name", PACKAGES)
def test_setup_cfg_installs_scripts_where_ros2_run_looks(name: str) -> None:
    cfg = configparser.ConfigParser()
    cfg.read(REPO_ROOT / "src" / name / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{name}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{name}"


@pytest.mark.parametrize("name", NODE_PACKAGES)
def test_config_files_are_ros2_parameter_files(name: str) -> None:
    files = sorted((REPO_ROOT / "src" / name / "config").glob("*.yaml"))
    assert files, f"{name}/config has no parameter YAML"
    for f in files:
        doc = yaml.safe_load(f.read_text())
        assert isinstance(doc, dict) and doc, f
        for node_key, body in doc.items():
            assert isinstance(body, dict) and "ros__parameters" in body, (
                f"{f}: '{node_key}' must hold a ros__parameters mapping"
            )


@pytest.mark.parametrize("name", sorted(LIBRARIES | NODE_LIBRARIES))
def test_library_packages_have_no_nodes_and_no_parameters(name: str) -> None:
    root = REPO_ROOT / "src" / name
    assert not (root / "config").exists()
    kw = _setup_call_keywords(root / "setup.py")
    scripts = ast.literal_eval(kw["entry_points"]).get("console_scripts", [])
    assert scripts == []
