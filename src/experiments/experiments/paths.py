"""What a path given on the command line is, and the one-line refusal for the wrong kind.

``heli-experiments`` takes bag directories (``metrics BAG...``), results directories
(``report DIR``) and scenarios (``run SCENARIO``). A path of another kind is refused
before anything is read, naming the path as the user gave it, what it is, what was
expected and the command that would work (``metrics DIR`` on a results directory: give
``DIR/bags/*``).
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path

__all__ = ["ArgumentError", "Kind", "check_bag", "check_results", "kind_of", "scenario_hint"]

METADATA = "metadata.yaml"
METRICS = "metrics.json"
RUN_YAML = "run.yaml"


class ArgumentError(ValueError):
    """A command-line argument of the wrong kind (the message is the one-line reason)."""


class Kind(Enum):
    """What a path is, as far as the pipeline's commands care."""

    MISSING = "missing"
    FILE = "file"
    BAG = "bag"            # a rosbag2 directory (metadata.yaml)
    BAGS = "bags"          # a directory whose subdirectories are bags (DIR/bags)
    RESULTS = "results"    # a pipeline's output directory (metrics.json or bags/)
    DIRECTORY = "directory"


def _holds_bags(path: Path) -> bool:
    try:
        return any((p / METADATA).is_file() for p in path.iterdir() if p.is_dir())
    except OSError:
        return False


def kind_of(path: Path) -> Kind:
    """The :class:`Kind` of ``path``."""
    if not path.exists():
        return Kind.MISSING
    if not path.is_dir():
        return Kind.FILE
    if (path / METADATA).is_file():
        return Kind.BAG
    if (path / METRICS).is_file() or _holds_bags(path / "bags"):
        return Kind.RESULTS
    if _holds_bags(path):
        return Kind.BAGS
    return Kind.DIRECTORY


def check_bag(path: Path) -> None:
    """Refuse a ``BAG`` argument that is not a rosbag2 directory.

    Raises:
        ArgumentError: Naming ``path``, what it is, and the bag arguments that would do.
    """
    kind = kind_of(path)
    if kind is Kind.BAG:
        return
    expected = f"expected a rosbag2 bag directory (one holding {METADATA})"
    if kind is Kind.MISSING:
        raise ArgumentError(f"{path}: not a bag directory (no such directory); {expected}")
    if kind is Kind.FILE:
        if (path.parent / METADATA).is_file():
            raise ArgumentError(f"{path}: a file of a bag; give the bag directory that holds"
                                f" it: {path.parent}")
        raise ArgumentError(f"{path}: a file, not a bag directory; {expected}")
    if kind is Kind.RESULTS:
        raise ArgumentError(f"{path}: a results directory, not a bag; give its bags:"
                            f" {path / 'bags'}/*")
    if kind is Kind.BAGS:
        raise ArgumentError(f"{path}: a directory of bags, not a bag; give the bags in it:"
                            f" {path}/*")
    if kind is Kind.DIRECTORY:
        from experiments.bag_reindex import unfinished_reason

        unfinished = unfinished_reason(path)
        if unfinished is not None:
            raise ArgumentError(unfinished)
    raise ArgumentError(f"{path}: not a bag directory (it has no {METADATA}); {expected}")


def check_results(path: Path) -> Path:
    """Refuse a ``DIR`` argument of ``report`` that holds no ``metrics.json``; return the
    ``metrics.json`` path.

    Raises:
        ArgumentError: Naming ``path``, what it is, and the command that makes the
            document ``report`` needs.
    """
    kind = kind_of(path)
    expected = ("expected a results directory written by `heli-experiments run` or"
                f" `reproduce` (or `metrics BAG... --json DIR/{METRICS}`)")
    if kind is Kind.MISSING:
        raise ArgumentError(f"{path}: no such directory (its {METRICS}: cannot read);"
                            f" {expected}")
    if kind is Kind.FILE:
        if path.name == METRICS:
            raise ArgumentError(f"{path}: a metrics document; `report` takes the directory"
                                f" that holds it: {path.parent}")
        raise ArgumentError(f"{path}: a file, not a directory; {expected}")
    if (path / METRICS).is_file():
        return path / METRICS
    if kind is Kind.RESULTS:
        raise ArgumentError(f"{path}: has bags/ but no {METRICS}; make it with"
                            f" `heli-experiments metrics {path / 'bags'}/* --json"
                            f" {path / METRICS}`")
    if kind is Kind.BAG:
        raise ArgumentError(f"{path}: a bag directory, not a results directory; make one with"
                            f" `heli-experiments metrics {path} --json OUT/{METRICS}`, then"
                            " `report OUT`")
    if kind is Kind.BAGS:
        raise ArgumentError(f"{path}: a directory of bags without {METRICS}; make it with"
                            f" `heli-experiments metrics {path}/* --json {path / METRICS}`")
    raise ArgumentError(f"{path}: no {METRICS} in it; {expected}")


def scenario_hint(path: Path) -> str | None:
    """Why ``path``, a directory or a file of a bag, is no ``run SCENARIO`` (``None`` if
    it is neither, or a bag's ``run.yaml``)."""
    kind = kind_of(path)
    if kind is Kind.FILE and path.name != RUN_YAML and (path.parent / METADATA).is_file():
        return f"a file of a bag; to repeat its run give the bag directory: {path.parent}"
    if kind is Kind.RESULTS:
        return (f"a results directory; to repeat one of its runs give its bag directory,"
                f" e.g. {path / 'bags'}/<run>")
    if kind is Kind.BAGS:
        return f"a directory of bags; to repeat a run give one of them, e.g. {path}/<run>"
    if kind is Kind.BAG:
        return (f"a bag directory without {RUN_YAML}: only bags written by heli-experiments"
                " can be re-run")
    if kind is Kind.DIRECTORY:
        return (f"a directory without {RUN_YAML}; expected a scenario YAML file, a shipped"
                " scenario's name or a bag directory written by heli-experiments")
    return None
