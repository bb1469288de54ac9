# lqr_node's parameters: the paper's weights (17) on the linear model (15), ROS 2
# parameter file (lqr_node --ros-args --params-file lqr.yaml). The controller's names
# mirror lqr_controller.LqrConfig fields; matrices are row-major flat lists
# (LqrConfig.from_parameters reshapes them). States [theta, psi, theta_dot, psi_dot],
# inputs [V_mp, V_my]; SI units, rad; descriptions and which are read-only: lqr_node
# --help, docs/controllers.md. Tests check that this file equals the node's parameter
# table (test/integration/heli_nodes/test_parameter_tables.py) and its controller part
# LqrConfig() (test/core/lqr_controller/test_lqr.py).
/**:
  ros__parameters:
    # the controller node's own parameters (heli_nodes.controller_node.NODE_PARAMETERS)
    mode: lockstep              # lockstep | realtime (docs/graph.md); read-only
    setpoint_buffer: 1000       # lockstep: setpoints held by stamp
    warn_samples: 100           # answers at WARN level after a dropped message
    log_throttle: 5.0           # s between two log lines about dropped messages of a topic
    # the controller's parameters
    design: discrete            # discrete (stable at 100 Hz) | continuous (eq 16 as printed)
    Ts: 0.01                    # s
    a_matrix: [0.0, 0.0, 1.0, 0.0,
               0.0, 0.0, 0.0, 1.0,
               0.0, 0.0, -9.275, 0.0,
               0.0, 0.0, 0.0, -3.496]
    b_matrix: [0.0, 0.0,
               0.0, 0.0,
               1.657, 0.07898,
               0.2542, 0.6121]
    c_matrix: [1.0, 0.0, 0.0, 0.0,
               0.0, 1.0, 0.0, 0.0]
    q_diag: [100000.0, 100000.0, 1000.0, 1000.0, 400000.0, 500000.0]  # 1000 diag(100,100,1,1,400,500)
    r_diag: [0.05, 0.05]
    u_op: [18.05, -7.5]         # V
    u_min: [0.0, -10.0]         # V
    u_max: [20.0, 10.0]         # V
    anti_windup: false          # as in the paper
    input_names: [v_mp, v_my]
    output_names: [theta, psi]
