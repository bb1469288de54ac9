"""A bag directory's ``metadata.yaml``, read within bounds and with its file paths checked.

``rosbags`` and ``ros2 bag`` join each of ``relative_file_paths`` to the bag directory;
an absolute path, a ``..`` or a symlink there would make a reader open a file outside
the bag. :func:`read_metadata` reads the file with the shared bounded YAML loader
(:mod:`heli_contract.bounded_yaml`: size, depth, alias expansion) and :func:`bag_files`
refuses any such path, before any other reader sees the file.
"""

from __future__ import annotations

from pathlib import Path, PureWindowsPath
from typing import Any

import yaml

from experiments.bag_common import BagError
from heli_contract.bounded_yaml import load_yaml, read_yaml_file

__all__ = ["bag_files", "check_bag_directory", "read_metadata"]


def read_metadata(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of the bag directory ``path``.

    Raises:
        BagError: ``metadata.yaml`` cannot be read, is refused by the bounded loader, is
            not YAML, or has no ``rosbag2_bagfile_information`` mapping.
    """
    file = path / "metadata.yaml"
    try:
        doc = load_yaml(read_yaml_file(file))
    except OSError as err:
        raise BagError(f"{file}: cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise BagError(f"{file}: not UTF-8 text: {err}") from None
    except yaml.YAMLError as err:
        raise BagError(f"{file}: refused: {' '.join(str(err).split())}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{file}: no rosbag2_bagfile_information mapping")
    return info


def bag_files(path: Path, info: dict[str, Any]) -> list[Path]:
    """The files ``info["relative_file_paths"]`` names, each checked to be a plain file
    name in ``path`` (as rosbag2 writes them; ``rosbags`` keeps only the name, ``ros2
    bag`` joins the whole path): no absolute path, no directory part, no ``..``, no
    symlink leading out of the directory.

    Raises:
        BagError: A path that is not a string or escapes the bag directory.
    """
    file = path / "metadata.yaml"
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise BagError(f"{file}: relative_file_paths: expected a list of file names")
    root = path.resolve()
    out = []
    for name in names:
        if (name in ("", ".", "..") or "/" in name or "\\" in name or "\0" in name
                or PureWindowsPath(name).drive):
            raise BagError(f"{file}: relative_file_paths: {name!r} is not a file name in"
                           " the bag directory (absolute, or with a directory part)")
        target = path / name
        resolved = target.resolve()
        if resolved != root and root not in resolved.parents:
            raise BagError(f"{file}: relative_file_paths: {name!r} leads out of the bag"
                           f" directory (to {resolved})")
        out.append(target)
    return out


def check_bag_directory(path: Path) -> None:
    """Refuse the bag directory ``path`` before any reader trusts it: its
    ``metadata.yaml`` (:func:`read_metadata`, :func:`bag_files`; a directory without one
    passes, the readers say what is missing) and the sizes and offsets of each of
    its MCAP files (:func:`experiments.mcap_bounds.check_mcap_file`; the files
    ``metadata.yaml`` names, else every ``*.mcap`` in it).

    Raises:
        BagError: The first problem found, naming the file.
    """
    from experiments.mcap_bounds import check_mcap_file

    if (path / "metadata.yaml").is_file():
        files = bag_files(path, read_metadata(path))
    else:
        files = sorted(path.glob("*.mcap"))
    for file in files:
        if file.suffix == ".mcap" and file.is_file():
            try:
                check_mcap_file(file)
            except OSError as err:
                raise BagError(f"{file}: cannot read: {err.strerror or err}") from None
