"""rosbag2 directories with MCAP storage: write a run, read one back for analysis.

:mod:`experiments.bag_writer` writes a run (:func:`write_run_bag`);
:mod:`experiments.bag_reader` reads one back (:func:`read_run_bag`);
:mod:`experiments.bag_common` holds what they share. All are re-exported here. The bag
contract (topics, types, when each is published) is in ``docs/experiments.md``.
"""

from experiments.bag_common import BAG_VERSION, DIAGNOSTIC_KEYS, BagError, typestore
from experiments.bag_reader import RawTopic, read_raw_topics, read_run_bag
from experiments.bag_writer import write_run_bag

__all__ = [
    "BAG_VERSION",
    "DIAGNOSTIC_KEYS",
    "BagError",
    "RawTopic",
    "read_raw_topics",
    "read_run_bag",
    "typestore",
    "write_run_bag",
]
