# ROS 2 parameter file of the scenario node (the graph's source of `setpoint` and
# `disturbance`), read with
#   ros2 run <package> <scenario node> --ros-args --params-file config/scenario_node.yaml
# and, on a plain Python machine, by experiments.player.load_node_parameters, which
# scenario_from_parameters maps to a validated scenario. The node publishes
# experiments.player.ScenarioPlayer.messages_at(k) at each sample t_k of sim time: both
# signals at t_0, then each only when it changes (the messages the bags record).
/**:
  ros__parameters:
    scenario: exp2_constrained   # shipped scenario name, or a path to a scenario file
