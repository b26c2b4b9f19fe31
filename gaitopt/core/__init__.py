"""Pure numpy math: SE(2) kinematics, object shapes, the hand, grasp analysis, force closure.

Nothing in this package imports pybullet, matplotlib, cvxpy, casadi or the CLI.

* :mod:`~gaitopt.core.se2`: transforms ``g_ab``, inverse, adjoint ``Ad`` on ``[vx, vy, omega]``.
* :mod:`~gaitopt.core.shapes`: :class:`ConvexShape` protocol, :class:`Ellipse` (x(u), normals,
  RELATIVE_LOCATION, Euclidean signed distance).
* :mod:`~gaitopt.core.hand`: :class:`Hand` (FK, ``J^s_{s f}``, IK, WS_LIMIT, COLLISION_DETECT,
  link clearance) and ``default_hand`` (object-dependent base placement).
* :mod:`~gaitopt.core.grasp`: ``B``, ``G``, ``J_h`` and eq. (4).
* :mod:`~gaitopt.core.fc`: Proposition 1 and the independent LP check (friction angle ``mu_deg``
  in degrees, coefficient ``tan(mu_deg)``).
* :mod:`~gaitopt.core.database`: :class:`GraspDatabase` (certified inscribed rectangles).
* :mod:`~gaitopt.core.feasible`: holdable boundary points and ``find_fc_grasp``.
"""
