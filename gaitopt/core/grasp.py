"""Grasp analysis: wrench basis ``B`` (eq. 1), grasp map ``G`` (eq. 2), hand Jacobian ``J_h``
(eq. 3) and the manipulation constraint ``J_h theta_dot = G^T V_b`` (eq. 4).

Conventions (Murray, Li, Sastry ch. 5, planar):

* The contact frame ``C_i`` is fixed to the object at the contact point, its x-axis along the
  boundary tangent (counter-clockwise) and its y-axis along the inward normal (right-handed);
  ``g_oc_i`` (3, 3) is its pose in the object frame ``O``. With a point contact with friction
  (eq. 1) the finger applies a force ``f_c = [f_t, f_n]`` in ``C_i`` (tangential, normal; N),
  the wrench ``B f_c = [f_t, f_n, 0]``. Friction: a friction angle ``mu_deg`` (degrees), the
  Coulomb coefficient ``tan(mu_deg)``: ``|f_t| <= tan(mu_deg) f_n`` (see :mod:`gaitopt.core.fc`).
* ``G = [Ad(g_oc_1^-1)^T B, ..., Ad(g_oc_k^-1)^T B]`` (3, 2k) maps contact forces to the net
  object wrench in ``O``. The paper's eq. (2) writes ``Ad^T_{g_{s_i c_i}}``; since the net wrench
  is "in the object frame" the transform must be the contact's pose relative to ``O``, as in
  Murray et al. (5.12), which is what we implement.
* ``J_h = blockdiag(B^T Ad(g_{s_i c_i})^-1 J^s_{s f_i}(theta_i))`` (2k, 2k) with
  ``g_{s_i c_i} = g_{p s_i}^-1 g_po g_oc_i``. Row block ``i`` of ``J_h theta_dot`` is the fingertip
  velocity and row block ``i`` of ``G^T V_b`` the velocity of the object's material point at the
  contact, both expressed in ``C_i`` (m/s): eq. (4) says the fingertip sticks to the object.
* ``V_b = [vx, vy, omega]`` is the object's body twist (m/s, m/s, rad/s), ``V^b_{po}``; the paper
  drives ``V_b = [0, 0, phi_dot]`` (pure rotation about the object centre).
* ``theta`` is the (M, 2) array of all joint angles (rad); ``contacts`` lists the fingers on the
  object (the paper's grasping pair ``(i, j)``, or all three in a superposed grasp).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core import se2
from gaitopt.core.hand import Hand, _pose_matrix
from gaitopt.core.shapes import ConvexShape
from gaitopt.errors import InputError, PlanningFailure

__all__ = [
    "B",
    "SingularGrasp",
    "contact_frame",
    "contact_frames_from_tips",
    "g_sc",
    "grasp_map",
    "grasp_map_u",
    "hand_jacobian",
    "manipulation_rate",
    "pose_rate",
    "solve_manipulation",
]

Array = NDArray[np.float64]

#: eq. (1): wrench basis of a planar point contact with friction, (3, 2)
B: Array = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
B.setflags(write=False)


class SingularGrasp(PlanningFailure):
    """Eq. (4) has no unique solution: a grasping finger is at a kinematic singularity."""


def contact_frame(shape: ConvexShape, u: float) -> Array:
    """``g_oc`` (3, 3): contact frame at boundary parameter ``u`` (rad), in the body frame O."""
    p = shape.point(u)
    t = shape.tangent(u)
    return se2.g(float(p[0]), float(p[1]), float(np.arctan2(t[1], t[0])))


def g_sc(hand: Hand, i: int, pose: ArrayLike, g_oc: ArrayLike) -> Array:
    """``g_{s_i c_i} = g_{p s_i}^-1 g_po g_oc`` (3, 3); ``pose`` is (x, y, phi) of O in P."""
    return se2.g_inv(hand.g_ps(i)) @ _pose_matrix(pose) @ np.asarray(g_oc, dtype=float)


def grasp_map(g_ocs: Sequence[ArrayLike]) -> Array:
    """Grasp map ``G`` (3, 2k) of eq. (2) from the k contact frames ``g_oc_i`` (3, 3) in O.

    Column pair ``i`` is ``Ad(g_oc_i^-1)^T B``: contact force ``[f_t, f_n]`` (N) in ``C_i`` ->
    object wrench ``[fx, fy, tau]`` (N, N, N m) in O.
    """
    if len(g_ocs) == 0:
        raise InputError("g_ocs", g_ocs, "need at least one contact", "grasp_map")
    return np.hstack([se2.Ad(se2.g_inv(np.asarray(m, dtype=float))).T @ B for m in g_ocs])


def grasp_map_u(shape: ConvexShape, us: ArrayLike) -> Array:
    """Grasp map ``G`` (3, 2k) for contacts at boundary parameters ``us`` (k,) (rad)."""
    uu = np.atleast_1d(np.asarray(us, dtype=float))
    return grasp_map([contact_frame(shape, float(u)) for u in uu])


def contact_frames_from_tips(
    hand: Hand, theta: ArrayLike, contacts: Sequence[int], shape: ConvexShape, pose: ArrayLike
) -> list[Array]:
    """Contact frames ``g_oc_i`` (3, 3) for the fingers in ``contacts``, from where their tips
    are: origin at the fingertip (expressed in O; the material point in contact), axes from the
    boundary tangent/normal at the closest boundary point. ``theta`` (M, 2) rad."""
    th = _check_theta(hand, theta)
    g_op = se2.g_inv(_pose_matrix(pose))
    out = []
    for i in contacts:
        tip_o = se2.transform(g_op, hand.fk(th[i], i))
        _, u = shape.closest_point(tip_o)
        t = shape.tangent(float(u))
        out.append(se2.g(float(tip_o[0]), float(tip_o[1]), float(np.arctan2(t[1], t[0]))))
    return out


def hand_jacobian(
    hand: Hand,
    theta: ArrayLike,
    contacts: Sequence[int],
    g_ocs: Sequence[ArrayLike],
    pose: ArrayLike,
) -> Array:
    """Hand Jacobian ``J_h`` (2k, 2k) of eq. (3) for the fingers ``contacts`` (k,) with contact
    frames ``g_ocs`` (k x (3, 3), in O), joint angles ``theta`` (M, 2) rad, object pose
    ``pose`` (x, y, phi). Columns follow ``theta[contacts].ravel()``; rows give each fingertip's
    velocity in its contact frame (m/s). Each frame's origin must be the fingertip's current
    contact point (``Ad^-1`` otherwise gives the velocity of another point of the tip body)."""
    th = _check_theta(hand, theta)
    k = len(contacts)
    if len(g_ocs) != k or k == 0:
        raise InputError("g_ocs", len(g_ocs), f"need one frame per contact ({k})", "hand_jacobian")
    J = np.zeros((2 * k, 2 * k))
    for r, i in enumerate(contacts):
        blk = B.T @ se2.Ad_inv(g_sc(hand, i, pose, g_ocs[r])) @ hand.jacobian_spatial(th[i], i)
        J[2 * r : 2 * r + 2, 2 * r : 2 * r + 2] = blk
    return J


def pose_rate(pose: ArrayLike, V_b: ArrayLike) -> Array:
    """``d(x, y, phi)/dt`` (3,) of the object for body twist ``V_b`` (3,): ``[R(phi) v, omega]``."""
    p = np.asarray(pose, dtype=float)
    v = np.asarray(V_b, dtype=float)
    return np.array([*(se2.rot(float(p[2])) @ v[:2]), v[2]])


def solve_manipulation(
    hand: Hand,
    theta: ArrayLike,
    contacts: Sequence[int],
    shape: ConvexShape,
    pose: ArrayLike,
    V_b: ArrayLike,
    g_ocs: Sequence[ArrayLike] | None = None,
    cond_max: float = 1e10,
) -> Array:
    """Solve eq. (4) ``J_h(theta) theta_dot = G^T V_b`` for ``theta_dot`` (M, 2) (rad/s).

    ``theta`` (M, 2) rad; ``contacts`` the fingers on the object; ``pose`` (x, y, phi) of O in P;
    ``V_b`` (3,) body twist (``[0, 0, phi_dot]`` in the paper). ``g_ocs`` defaults to the frames
    at the current fingertips (:func:`contact_frames_from_tips`). Fingers not in contact get zero
    rates. Raises :class:`SingularGrasp` when ``J_h`` is singular (condition > ``cond_max``).
    """
    th = _check_theta(hand, theta)
    v = np.asarray(V_b, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError("V_b", V_b, "must be a finite twist [vx, vy, omega]", "solve_manipulation")
    cs = _check_contacts(hand, contacts)
    frames = contact_frames_from_tips(hand, th, cs, shape, pose) if g_ocs is None else g_ocs
    J = hand_jacobian(hand, th, cs, frames, pose)
    G = grasp_map(frames)
    cond = np.linalg.cond(J)
    if not np.isfinite(cond) or cond > cond_max:
        raise SingularGrasp(
            f"J_h is singular (condition {cond:.3g}) for contacts {list(cs)} at theta "
            f"{th[list(cs)].tolist()}"
        )
    sol = np.linalg.solve(J, G.T @ v)
    out = np.zeros_like(th)
    out[list(cs)] = sol.reshape(-1, 2)
    return out


def manipulation_rate(
    hand: Hand,
    theta: ArrayLike,
    contacts: Sequence[int],
    shape: ConvexShape,
    pose: ArrayLike,
    V_b: ArrayLike,
) -> tuple[Array, Array]:
    """Right-hand side of the manipulation ODE: ``(theta_dot (M, 2) rad/s, pose_dot (3,))``."""
    return solve_manipulation(hand, theta, contacts, shape, pose, V_b), pose_rate(pose, V_b)


def _check_theta(hand: Hand, theta: ArrayLike) -> Array:
    th = np.asarray(theta, dtype=float)
    if th.shape != (hand.M, 2):
        raise InputError("theta", th.shape, f"must have shape ({hand.M}, 2)", "grasp")
    if not np.all(np.isfinite(th)):
        raise InputError("theta", th.tolist(), "must be finite", "grasp")
    return th


def _check_contacts(hand: Hand, contacts: Sequence[int]) -> list[int]:
    cs = [int(i) for i in contacts]
    if not cs or len(set(cs)) != len(cs) or any(not 0 <= i < hand.M for i in cs):
        raise InputError(
            "contacts", contacts, f"need distinct finger indices in 0..{hand.M - 1}", "grasp"
        )
    return cs
