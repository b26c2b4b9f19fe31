"""Pure numpy math: SE(2) kinematics, object shapes, the hand, grasp analysis, force closure.

Nothing in this package imports pybullet, matplotlib, cvxpy, casadi or the CLI.
"""
