"""One type store: the bags ``experiments`` writes carry the type hashes nodes put on the wire
(liveliness tokens and key expressions), ``char`` corrected to ``uint8`` in both."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from node_runtime.embedded import Node
from node_runtime.embedded.liveliness import Token
from node_runtime.embedded.messages import get_message
from node_runtime.embedded.serialization import serialize
from node_runtime.typestore import typestore

#: The graph contract's message types (README, "graph contract").
CONTRACT_TYPES = ("sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray",
                  "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock")


def _bag_hashes(bag: Path) -> dict[str, str]:
    """Message type -> ``type_description_hash`` of every topic in a bag's metadata.yaml."""
    doc = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))
    hashes: dict[str, str] = {}
    for entry in doc["rosbag2_bagfile_information"]["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert hashes.setdefault(meta["type"], meta["type_description_hash"]) == \
            meta["type_description_hash"], meta["name"]
    return hashes


def _wire_hashes(context, types: tuple[str, ...]) -> dict[str, str]:
    """Type -> the hash a publisher of it announces, from its token and its key expression
    (both must agree)."""
    node = Node("hashes", context=context, start_parameter_services=False,
                enable_rosout=False)
    try:
        out = {}
        for i, name in enumerate(types):
            pub = node.create_publisher(get_message(name), f"topic_{i}", 10)
            from_token = Token.parse(pub.liveliness_keyexpr).type_hash
            assert from_token is not None
            assert pub.keyexpr.rsplit("/", 1)[1] == from_token, name
            out[name] = from_token
        return out
    finally:
        node.destroy_node()


def test_the_bag_code_uses_the_runtime_type_store() -> None:
    from experiments.bag import typestore as bag_typestore

    assert bag_typestore() is typestore()


def test_bag_hashes_equal_the_wire_hashes_for_every_contract_type(context,
                                                                   tmp_path: Path) -> None:
    cli = Path(sys.executable).with_name("heli-experiments")
    assert cli.exists(), "run tools/bootstrap.sh main first"
    proc = subprocess.run([str(cli), "run", "smoke", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    bags = sorted((tmp_path / "out" / "bags").iterdir())
    assert bags
    wire = _wire_hashes(context, CONTRACT_TYPES)
    for bag in bags:
        hashes = _bag_hashes(bag)
        assert set(CONTRACT_TYPES) <= set(hashes), bag.name
        assert {t: hashes[t] for t in CONTRACT_TYPES} == wire, bag.name


def test_a_char_type_is_corrected_in_the_bag_and_on_the_wire(context, tmp_path: Path) -> None:
    """``std_msgs/msg/Char`` (``char data``): a bag written with the bag code's store and a
    publisher announce the same hash, and it is not the hash rosbags' uncorrected store
    gives (``char`` as type id 13 instead of ``uint8``'s 3)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from experiments.bag import typestore as bag_typestore

    name = "std_msgs/msg/Char"
    path = tmp_path / "char_bag"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        conn = writer.add_connection("/char", name, typestore=bag_typestore())
        writer.write(conn, 1, serialize(get_message(name)(data=65)))
    finally:
        writer.close()
    in_bag = _bag_hashes(path)[name]
    assert in_bag == _wire_hashes(context, (name,))[name]
    uncorrected = get_typestore(Stores.ROS2_JAZZY).hash_rihs01(name)
    assert in_bag != uncorrected
    fields = dict(typestore().fielddefs[name][1])
    assert fields["data"][1][0] == "uint8"


@pytest.mark.parametrize("name", CONTRACT_TYPES)
def test_contract_types_have_no_char_so_their_hashes_are_rosbags_own(name: str) -> None:
    """The correction leaves the contract's hashes as rosbags computes them."""
    from rosbags.typesys import Stores, get_typestore

    assert typestore().hash_rihs01(name) == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(name)


def test_the_type_store_needs_no_middleware() -> None:
    code = ("import sys\n"
            "from node_runtime.typestore import type_hash, typestore\n"
            "typestore(); type_hash('std_msgs/msg/String')\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'zenoh', 'rclpy'}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
