# epsac_node's parameters: the paper's tuning (Section III), ROS 2 parameter file
# (epsac_node --ros-args --params-file epsac.yaml). The controller's names mirror
# epsac_controller.EpsacConfig fields (EpsacConfig.from_parameters reads the flattened
# names, e.g. "model_num.theta.v_mp"); units SI, angles in rad; descriptions and which
# are read-only: epsac_node --help, docs/controllers.md. Tests check that this file
# equals the node's parameter table (test/integration/heli_nodes/test_parameter_tables.py)
# and its controller part EpsacConfig() (test/core/epsac_controller/test_config.py).
/**:
  ros__parameters:
    # the controller node's own parameters (heli_nodes.controller_node.NODE_PARAMETERS)
    mode: lockstep              # lockstep | realtime (docs/graph.md); read-only
    setpoint_buffer: 1000       # lockstep: setpoints held by stamp
    warn_samples: 100           # answers at WARN level after a dropped message
    log_throttle: 5.0           # s between two log lines about dropped messages of a topic
    # the controller's parameters
    strategy: solidary          # solidary | selfish
    constraints: clipping       # clipping | constrained
    Ts: 0.01                    # s
    # eq (15): b_ij / (s (s + a_i)), polynomials in s, highest power first
    model_num:
      theta:
        v_mp: [1.657]
        v_my: [0.07898]
      psi:
        v_mp: [0.2542]
        v_my: [0.6121]
    model_den:
      theta:
        v_mp: [1.0, 9.275, 0.0]
        v_my: [1.0, 9.275, 0.0]
      psi:
        v_mp: [1.0, 3.496, 0.0]
        v_my: [1.0, 3.496, 0.0]
    y_op: [0.0, 0.0]            # rad
    u_op: [18.05, -7.5]         # V
    N1: [1, 1]                  # per output
    N2: [10, 10]                # per output
    Nu: [1, 1]                  # per input
    # disturbance model n = C/D e, polynomials in q^-1, ascending powers
    noise_c:
      theta: [1.0]
      psi: [1.0]
    noise_d:
      theta: [1.0, -2.0, 1.0]   # (1 - q^-1)^2
      psi: [1.0, -1.0]          # (1 - q^-1)
    u_min: [0.0, -10.0]         # V
    u_max: [20.0, 10.0]         # V
    slew_rate: [.inf, .inf]     # V/s, .inf = none
    y_min: [-.inf, -.inf]       # rad, constrained mode only
    y_max: [.inf, .inf]         # rad
    output_bound_weight: [1000.0, 1000.0]  # rho_i of the soft output bounds (exact penalty)
    move_weight: [0.0, 0.0]     # lambda_j on the input increments (not in the paper)
    pairing: [0, 1]             # selfish: input serving each output
    nash_tol: 1.0e-07           # V
    nash_max_iter: 50
    qp_eps: 1.0e-06              # OSQP eps_abs = eps_rel (active-set identification)
    qp_max_iter: 10000
    output_names: [theta, psi]
    input_names: [v_mp, v_my]
