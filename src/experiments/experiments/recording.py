"""Recording a finished run: its bag directory (rosbag2 + MCAP) and its ``run.yaml``."""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from experiments.bag import write_run_bag
from experiments.rundata import RunData
from experiments.runner import RunResult
from heli_contract.atomic_files import write_text_atomically

__all__ = ["CONTROLLER_NODES", "record_run", "write_bag_directory", "write_run_yaml"]

#: ``DiagnosticStatus.name`` per controller type: the node that would publish it.
CONTROLLER_NODES = {"epsac": "epsac_controller", "lqr": "lqr_controller"}

_RUN_HEADER = "# Written by heli-experiments: everything needed to repeat and re-analyse this run."


def record_run(result: RunResult, bags_dir: str | Path) -> Path:
    """Write ``bags_dir/<run>/`` (``metadata.yaml``, ``<run>.mcap``, ``run.yaml``).

    ``run.yaml`` holds the resolved scenario (this controller only, with its full
    configuration and every plant value), so the run can be repeated
    (``heli-experiments run BAGDIR``) and re-analysed from the directory alone.

    Returns:
        The bag directory. Nothing is left behind if writing fails.
    """
    return write_bag_directory(Path(bags_dir) / result.name, result.data, result.diagnostics,
                               controller_type=result.controller.type,
                               run_yaml=result.run_yaml(), header=_RUN_HEADER)


def write_bag_directory(path: Path, data: RunData, diagnostics: Sequence[Mapping[str, Any]], *,
                        controller_type: str, run_yaml: Mapping[str, Any], header: str) -> Path:
    """Write the bag directory ``path`` (must not exist): the bag of ``data`` and
    ``diagnostics`` (published as the node of ``controller_type``) and ``run.yaml``
    holding ``run_yaml`` under the comment line ``header`` (:func:`write_run_yaml`).

    Returns:
        ``path``. Nothing is left behind if writing fails.
    """
    write_run_bag(path, data, diagnostics,
                  controller_node=CONTROLLER_NODES.get(controller_type, "controller"))
    try:
        write_run_yaml(path, run_yaml, header.removeprefix("#").strip())
    except BaseException:
        shutil.rmtree(path, ignore_errors=True)
        raise
    return path


def write_run_yaml(bag: str | Path, doc: Mapping[str, Any], comment: str) -> Path:
    """Write ``doc`` as ``bag/run.yaml`` under a ``# comment`` line, replacing a previous
    one atomically (written beside it, then renamed); the file's path."""
    text = yaml.safe_dump(dict(doc), sort_keys=False, default_flow_style=None, width=100,
                          allow_unicode=True)
    return write_text_atomically(Path(bag) / "run.yaml", f"# {comment}\n" + text)
