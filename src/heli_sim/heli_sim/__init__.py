"""Nonlinear 2-DOF helicopter plant (paper eqs 13-14, Table I): model, trim, linearisation
and the simulator node.
"""
