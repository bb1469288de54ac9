# Smoke scenario: two seconds, every kind of event, one controller of each family.
# Used by the tests and as a quick check of the whole pipeline
# (`heli-experiments run smoke --out out/smoke`). Amplitudes are the project's choice.
name: smoke
description: >-
  Two-second check of the pipeline: a pitch and a yaw setpoint step and a short yaw
  disturbance, with an LQR and two EPSAC controllers.
duration: 2.0          # s
Ts: 0.01               # s (the paper's)
plant:
  parameter_set: identified
initial_state: [0.0, 0.0, 0.0, 0.0]   # [theta, psi, theta_dot, psi_dot], rad and rad/s
initial_setpoint: [0.0, 0.0]          # [theta_ref, psi_ref], rad
events:
  - {at: 0.2, kind: setpoint, axis: pitch, value: 0.1}           # rad
  - {at: 1.0, kind: setpoint, axis: yaw, value: 0.2}             # rad
  - {at: 1.5, kind: disturbance, axis: yaw, value: 0.05, duration: 0.2}   # N·m, s
controllers:
  - {name: lqr, type: lqr, label: "LQR (discrete design)"}
  - name: solidary-clipping
    type: epsac
    params: {strategy: solidary, constraints: clipping}
  - name: selfish-constrained
    type: epsac
    params: {strategy: selfish, constraints: constrained}
windows:
  full: [0.0, 2.0]
  yaw_step: [1.0, 1.5]
table2_window: yaw_step
zoom_window: yaw_step
