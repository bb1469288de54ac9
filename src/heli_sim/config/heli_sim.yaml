# ROS 2 parameter file of the simulator node heli_sim_node, read with
#   ros2 run heli_sim heli_sim_node --ros-args --params-file config/heli_sim.yaml
# (ros2z run on a machine without ROS 2) and, on a plain Python machine, by
# heli_sim.node_parameters. Every value is the default of the node's parameter table
# (heli_sim.node_parameters.PARAMETERS; heli_sim_node --help lists it).
# Units: SI and radians (REP-103); times are wall-clock seconds unless said otherwise.
# Everything optional is off by default. (ro) = read-only once the node runs.
/**:
  ros__parameters:
    # -- the plant --------------------------------------------------------------------
    parameter_set: identified        # (ro) "identified" (eq 15) or "table_i" (Table I as printed)
    Ts: 0.01                         # (ro) sample time, s of sim time (Section III-B)
    substeps: 2                      # (ro) RK4 steps per sample
    v_min: [0.0, -10.0]              # [V_mp, V_my] lower limits, V (Table I)
    v_max: [20.0, 10.0]              # [V_mp, V_my] upper limits, V (Table I)
    initial_state: [0.0, 0.0, 0.0, 0.0]   # (ro) [theta, psi, theta_dot, psi_dot]
    pitch_limits_enabled: false      # pitch end stops (inelastic)
    pitch_limits: [-0.7, 0.7]        # rad, used only when enabled (project's choice)
    quantisation_enabled: false      # encoder quantisation of the measured angles
    encoder_resolution: [0.0015339807878856412, 0.0007669903939428206]  # rad/count: 2*pi/4096, 2*pi/8192
    noise_enabled: false             # additive Gaussian measurement noise
    noise_std: [0.001, 0.001]        # rad, used only when enabled
    seed: 0                          # (ro) noise seed (>= 0); -1 for a fresh, unreproducible seed
    # -- the step loop (docs/graph.md) -------------------------------------------------
    mode: lockstep                   # (ro) "lockstep" (experiments) or "realtime" (timer of Ts)
    lockstep_timeout: 1.0            # s without the sample's command/disturbance: step anyway (counted)
    lockstep_resend: 0.1             # s without an answer: publish joint_states(k) again
    watchdog_timeout: 0.5            # s without any command: apply safe_voltages
    safe_voltages: [0.0, 0.0]        # [V_mp, V_my], V: the lab amplifiers switch the motors off
    publish_clock: true              # publish clock (sim time) every sample
    startup_timeout: 10.0            # s to wait before sample 0 for a subscriber (and disturbance(0))
    diagnostics_period: 0.1          # s between the simulator's diagnostics messages
