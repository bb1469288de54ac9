# Parameters of the demo nodes, with their defaults:
#   ros2 run node_runtime talker --ros-args --params-file config/demo.yaml
# (or the console script `talker --ros-args --params-file ...` without ROS 2).
/talker:
  ros__parameters:
    period: 0.5          # s between messages on chatter
/latched_talker:
  ros__parameters:
    data: latched hello
/param_demo:
  ros__parameters:
    gain: 1.0            # [0, 10]
    horizon: 10          # [1, 100]
    mode: solidary       # solidary | selfish (anything else is refused with a reason)
/sim_clock:
  ros__parameters:
    step: 0.01           # s of sim time per clock message
    period: 0.01         # s of wall time between clock messages
    count: -1            # clock messages to send, -1 = forever
    start: 0.0           # s, sim time before the first step
    wait_for_subscribers: 0
/sim_timer:
  ros__parameters:
    period: 0.1          # s of node-clock time between ticks
