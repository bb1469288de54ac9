# LQR parameters: the paper's weights (17) on the linear model (15), ROS 2 parameter file.
# Names mirror lqr_controller.LqrConfig fields; matrices are row-major flat lists
# (LqrConfig.from_parameters reshapes them). States [theta, psi, theta_dot, psi_dot],
# inputs [V_mp, V_my]; SI units, rad.
# test/core/lqr_controller/test_lqr.py (test_parameter_file_and_round_trip) checks that
# this file equals LqrConfig().
/**:
  ros__parameters:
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
