"""rosbag2 directories with MCAP storage: write a run, read one back for analysis.

:mod:`experiments.bag_writer` writes a run (:func:`write_run_bag`);
:mod:`experiments.bag_reader` reads one back (:func:`read_run_bag`) from the raw
payloads of :mod:`experiments.bag_raw` (:func:`read_raw_topics`) decoded by
:mod:`experiments.bag_decode`; :mod:`experiments.bag_common` holds what they share. The
main names are re-exported here. The bag contract (topics, types, when each is
published) is in ``docs/experiments.md``.
"""

from experiments.bag_common import BAG_VERSION, BagError, typestore
from experiments.bag_raw import RawTopic, read_raw_topics
from experiments.bag_reader import read_run_bag
from experiments.bag_writer import write_run_bag

__all__ = [
    "BAG_VERSION",
    "BagError",
    "RawTopic",
    "read_raw_topics",
    "read_run_bag",
    "typestore",
    "write_run_bag",
]
