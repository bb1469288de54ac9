"""LQR with integral action for the 2-DOF helicopter, the paper's reference controller."""
