# Experiment 1 of the paper (Section III-C, Figs 3-4): LQR vs solidary EPSAC, both with
# clipping, on the nonlinear plant. The paper prints no amplitudes: the values below are
# the project's choice (docs/paper-errata.md §9) and are repeated in the report.
name: exp1_lqr_vs_clipping
description: >-
  LQR (integral action, eqs 16-17, discrete design) against solidary EPSAC with clipping:
  setpoint steps on both axes, a yaw setpoint step at 25 s and a yaw disturbance torque
  at 35 s.
duration: 50.0         # s
Ts: 0.01               # s (the paper's)
plant:
  parameter_set: identified      # eq (15)'s plant: see the report for why
initial_state: [0.0, 0.0, 0.0, 0.0]   # [theta, psi, theta_dot, psi_dot], rad and rad/s
initial_setpoint: [0.0, 0.0]          # [theta_ref, psi_ref], rad
events:
  - {at: 2.0, kind: setpoint, axis: pitch, value: 0.2}      # rad (11.5 deg)
  - {at: 12.0, kind: setpoint, axis: yaw, value: 0.3}       # rad (17.2 deg)
  - {at: 25.0, kind: setpoint, axis: yaw, value: 0.6}       # rad (34.4 deg)
  - {at: 35.0, kind: disturbance, axis: yaw, value: 0.05, duration: 5.0}   # N·m, s
controllers:
  - name: lqr
    type: lqr
    label: LQR
    params: {design: discrete}
  - name: solidary-clipping
    type: epsac
    label: solidary EPSAC, clipping
    params: {strategy: solidary, constraints: clipping}
windows:
  full: [0.0, 50.0]
  pitch_step: [2.0, 12.0]
  yaw_step_12s: [12.0, 25.0]
  yaw_step_25s: [25.0, 35.0]
  yaw_disturbance: [35.0, 50.0]
