# A scheduled parameter change: experiment-2-like setpoint steps under the constrained
# solidary EPSAC, switched to the selfish strategy mid-run (at 5 s, between the yaw
# steps) by a `parameters` event. In process the runner applies the change with
# `reconfigure` before step 500; in the node graph the scenario node calls the
# controller node's parameter service after its answer to sample 499 (docs/graph.md).
# Amplitudes are the project's choice, as in exp2_constrained.
name: switch_strategy
description: >-
  Solidary constrained EPSAC switched to the selfish strategy at 5 s, with pitch and yaw
  steps before and after the switch.
duration: 10.0         # s
Ts: 0.01               # s (the paper's)
plant:
  parameter_set: identified
initial_state: [0.0, 0.0, 0.0, 0.0]   # [theta, psi, theta_dot, psi_dot], rad and rad/s
initial_setpoint: [0.0, 0.0]          # [theta_ref, psi_ref], rad
events:
  - {at: 1.0, kind: setpoint, axis: pitch, value: 0.3}      # rad
  - {at: 2.5, kind: setpoint, axis: yaw, value: 0.3}        # rad
  - {at: 5.0, kind: parameters, values: {strategy: selfish}}
  - {at: 6.0, kind: setpoint, axis: yaw, value: 0.52}       # rad, the exp 2 yaw step
controllers:
  - name: solidary-to-selfish
    type: epsac
    label: solidary, then selfish (constrained)
    params: {strategy: solidary, constraints: constrained}
windows:
  full: [0.0, 10.0]
  before: [2.5, 5.0]       # the yaw step under the solidary strategy
  after: [6.0, 8.5]        # the yaw step under the selfish strategy
