"""MIMO EPSAC predictive control (solidary / selfish, clipping / constrained QP with OSQP)."""
