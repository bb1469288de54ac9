# Experiment 2 of the paper (Section III-D, Figs 5-8, Table II): solidary EPSAC with
# clipping against selfish and solidary constrained EPSAC. Shorter than experiment 1,
# with larger setpoint changes. The paper prints no amplitudes: the values below are the
# project's choice (docs/paper-errata.md §9) and are repeated in the report.
name: exp2_constrained
description: >-
  Clipping vs constrained EPSAC (selfish and solidary): large setpoint steps, the yaw
  step at 10.5 s that Figs 7-8 zoom on and Table II measures.
duration: 15.0         # s
Ts: 0.01               # s (the paper's)
plant:
  parameter_set: identified      # eq (15)'s plant: see the report for why
initial_state: [0.0, 0.0, 0.0, 0.0]   # [theta, psi, theta_dot, psi_dot], rad and rad/s
initial_setpoint: [0.0, 0.0]          # [theta_ref, psi_ref], rad
# The yaw step at 10.5 s is 0.22 rad: the size at which the clipping controller asks for
# about the 120 V on V_my and drops V_mp to about the 11 V the paper quotes (Section
# III-D, Fig 8). The orderings of Table II do not hinge on it: `docs/experiments.md`
# gives the command that reruns them for other step sizes.
events:
  - {at: 1.0, kind: setpoint, axis: pitch, value: 0.3}      # rad (17.2 deg)
  - {at: 5.0, kind: setpoint, axis: yaw, value: 0.3}        # rad (17.2 deg)
  - {at: 10.5, kind: setpoint, axis: yaw, value: 0.52}      # rad (29.8 deg), step 0.22 rad
controllers:
  - name: solidary-clipping
    type: epsac
    label: solidary, clipping
    params: {strategy: solidary, constraints: clipping}
  - name: selfish-constrained
    type: epsac
    label: selfish, constrained
    params: {strategy: selfish, constraints: constrained}
  - name: solidary-constrained
    type: epsac
    label: solidary, constrained
    params: {strategy: solidary, constraints: constrained}
windows:
  full: [0.0, 15.0]
  table2: [10.5, 12.5]       # the zoom of Figs 7-8 and the window of Table II
table2_window: table2
zoom_window: table2
