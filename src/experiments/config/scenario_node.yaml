# ROS 2 parameter file of the scenario node (`ros2 run experiments scenario_node`, or
# `ros2z run experiments scenario_node` without ROS 2), the graph's source of `setpoint`
# and `disturbance`:
#   ros2 run experiments scenario_node --ros-args --params-file config/scenario_node.yaml
# Every parameter with its default, as experiments.scenario_node_parameters lists them
# (a test checks that this file equals that table). Read without ROS by
# experiments.player.load_node_parameters; docs/graph.md describes the node.
/**:
  ros__parameters:
    scenario: exp2_constrained   # shipped scenario name, or a path to a scenario file
    controller: ""               # which of the scenario's controllers runs; "": the first
    controller_node: ""          # node of the scheduled changes; "": epsac or lqr by type
    mode: lockstep               # lockstep | realtime
    lookahead: 10                # lockstep: samples published ahead of the clock (1..99)
    wait_timeout: 10.0           # s to wait for a node it needs before exiting non-zero
