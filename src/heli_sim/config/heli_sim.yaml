# ROS 2 parameter file of the simulator node (heli_sim), read with
#   ros2 run heli_sim <node> --ros-args --params-file config/heli_sim.yaml
# and, on a plain Python machine, by heli_sim.node_parameters.plant_from_parameters.
# Units: SI and radians (REP-103). Everything optional is off by default.
/**:
  ros__parameters:
    parameter_set: identified        # "identified" (eq 15) or "table_i" (Table I as printed)
    Ts: 0.01                         # sample time, s (Section III-B)
    substeps: 2                      # RK4 steps per sample
    v_min: [0.0, -10.0]              # [V_mp, V_my] lower limits, V (Table I)
    v_max: [20.0, 10.0]              # [V_mp, V_my] upper limits, V (Table I)
    initial_state: [0.0, 0.0, 0.0, 0.0]   # [theta, psi, theta_dot, psi_dot]
    pitch_limits_enabled: false      # pitch end stops (inelastic)
    pitch_limits: [-0.7, 0.7]        # rad, used only when enabled (project's choice)
    quantisation_enabled: false      # encoder quantisation of the measured angles
    encoder_resolution: [0.0015339807878856412, 0.0007669903939428206]  # rad/count: 2*pi/4096, 2*pi/8192
    noise_enabled: false             # additive Gaussian measurement noise
    noise_std: [0.001, 0.001]        # rad, used only when enabled
    seed: 0                          # noise seed (>= 0); -1 for a fresh, unreproducible seed
