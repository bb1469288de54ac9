"""Scenarios, deterministic runs recorded to rosbag2/MCAP, metrics, figures and the paper
reproduction (``heli-experiments``; ``docs/experiments.md``).

Modules, from input to output:

- :mod:`~experiments.scenario`: what a scenario is, and its held signals;
- :mod:`~experiments.scenario_file`: scenario files, their validator, shipped scenarios;
- :mod:`~experiments.parameter_changes`: scheduled parameter changes, checked and applied;
- :mod:`~experiments.player`: what a scenario node publishes, and its parameters;
- :mod:`~experiments.scenario_node` (:mod:`~experiments.scenario_pacing`,
  :mod:`~experiments.scenario_node_parameters`): the scenario node of the graph;
- :mod:`~experiments.runner`: deterministic closed-loop runs of the cores, in process;
- :mod:`~experiments.graph_parameters`: every node's parameters for a run through the
  graph, and :mod:`~experiments.heli_loop`, the whole loop in one process (``heli_loop``);
- :mod:`~experiments.bag` (:mod:`~experiments.bag_writer`, :mod:`~experiments.bag_raw`,
  :mod:`~experiments.bag_decode`, :mod:`~experiments.bag_reader`,
  :mod:`~experiments.bag_common`, :mod:`~experiments.cdr`): rosbag2/MCAP writing and
  bulk reading, with the graph contract of :mod:`heli_contract.topics`;
- :mod:`~experiments.recording`: a run's bag directory with its ``run.yaml``;
- :mod:`~experiments.rundata`: a run's signals as arrays;
- :mod:`~experiments.metrics`: ISE/IAE/ITAE in both conventions, step and effort figures;
- :mod:`~experiments.analysis`: ``metrics.json`` from bags, with the ``table2`` list;
- :mod:`~experiments.figures`, :mod:`~experiments.report`: Figs 3-8 and ``report.md``;
- :mod:`~experiments.reproduce`, :mod:`~experiments.cli`: the pipeline and the command.

Importing this package imports nothing but the standard library; the cores, ``rosbags``,
``mcap`` and ``matplotlib`` are imported by the modules that need them.
"""
