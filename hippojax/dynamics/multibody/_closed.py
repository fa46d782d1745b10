"""Closed chains (thesis §7.3): several I-AUVs whose grippers rigidly hold one object.

Each I-AUV k is the tree of :mod:`._dynamics` (same parameters, ``vmap`` over k); the
object is a single free body with its own hydrodynamics (a ``MultibodyParams`` without
arm). The rigid grasp k (6 constraints) says the gripper frame <n> of I-AUV k coincides
with the object's grasp frame G_k:

  psi_k = [p_e,k - (p_o + R_o p_g,k);  vee-part of R_e,k (R_o R_g,k)^T]   (world frame)

The DAE (5.15), with the erratum fixed: its off-diagonal blocks are the constraint
Jacobian J = d psi / d q (mapping velocities to the constraint rate), not (d psi/dq) q_dot,
and gamma collects the velocity terms:

  [H  J^T] [ v_dot ]   [tau - C]
  [J   0 ] [-lambda] = [ gamma ],  gamma = -J_dot v - 2 alpha J v - beta^2 psi

with Baumgarte stabilisation (alpha, beta) pulling the drift of psi back to zero. It is
solved by the Schur complement (J H^-1 J^T) lambda = gamma - J H^-1 (tau - C), H being
block-diagonal over the I-AUVs and the object; the Schur complement is itself a block-diagonal
(one 6x6 block per grasp) plus a rank-6 term (the object), which the Woodbury identity solves
with 6x6 factorisations only (:func:`accelerations`).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from hippojax.types import Array, pytree_dataclass

from .. import _smallmat as sm
from .._kinematics import rotation_matrix_from_quat, skew
from ._dynamics import bias_forces, ee_kinematics, end_effector_pose, end_effector_twist, mass_matrix, qdot, rk4_rolled
from ._params import MultibodyParams

__all__ = ["ClosedChain", "constraint_violation", "constraint_velocity", "derivative", "step", "rollout", "grasps_from",
           "robot_kinematics", "constraint_violation_from_poses", "accelerations"]


@pytree_dataclass
class ClosedChain:
    """K I-AUVs rigidly holding one object.

    Fields:
      robot: MultibodyParams of one I-AUV (shared by all K).
      obj: MultibodyParams of the object (no arm).
      R_g: (K, 3, 3), p_g: (K, 3): each gripper frame in the object frame (the grasp).
      alpha, beta: () Baumgarte gains, 1/s.
    """

    robot: MultibodyParams
    obj: MultibodyParams
    R_g: Array
    p_g: Array
    alpha: Array
    beta: Array


def _vee_skew(A: Array) -> Array:
    W = 0.5 * (A - A.T)
    return jnp.stack([W[2, 1], W[0, 2], W[1, 0]])


def grasps_from(robot: MultibodyParams, qs: Array, q_obj: Array) -> tuple[Array, Array]:
    """Grasp frames that make the current configuration exact: (R_g (K,3,3), p_g (K,3))."""
    R_o = rotation_matrix_from_quat(q_obj[3:7])
    T = jax.vmap(lambda q: end_effector_pose(robot, q))(qs)
    R_g = jnp.einsum("ji,kjl->kil", R_o, T[:, :3, :3])
    p_g = jnp.einsum("ji,kj->ki", R_o, T[:, :3, 3] - q_obj[None, :3])
    return R_g, p_g


def constraint_violation(cc: ClosedChain, qs: Array, q_obj: Array) -> Array:
    """psi: (K, 6) [position error (m), rotation error (rad, small-angle)] in n."""
    return constraint_violation_from_poses(cc, jax.vmap(lambda q: end_effector_pose(cc.robot, q))(qs), q_obj)


def _object_grasp_twist(q_obj: Array, v_obj: Array, p_g: Array) -> Array:
    R_o = rotation_matrix_from_quat(q_obj[3:7])
    w = R_o @ v_obj[3:6]
    return jnp.concatenate([R_o @ v_obj[:3] + jnp.cross(w, R_o @ p_g), w])


def constraint_velocity(cc: ClosedChain, qs: Array, vs: Array, q_obj: Array, v_obj: Array) -> Array:
    """J v: (K, 6) relative twist of each gripper and its grasp frame, in n."""
    ee = jax.vmap(lambda q, v: end_effector_twist(cc.robot, q, v))(qs, vs)
    obj = jax.vmap(lambda p: _object_grasp_twist(q_obj, v_obj, p))(cc.p_g)
    return ee - obj


def _object_jacobian(q_obj: Array, p_g: Array) -> Array:
    """d(grasp twist)/d v_obj: (6, 6)."""
    R_o = rotation_matrix_from_quat(q_obj[3:7])
    z = jnp.zeros((3, 3), q_obj.dtype)
    return jnp.block([[R_o, -skew(R_o @ p_g) @ R_o], [z, R_o]])


def robot_kinematics(cc: ClosedChain, qs: Array, vs: Array, current: Array | None = None) -> dict[str, Array]:
    """Everything the DAE needs of the I-AUVs, one FK pass each (vmapped over K): the bodies'
    frames, the gripper poses T (K, 4, 4), the geometric Jacobians J (K, 6, 6+n), the twists
    J v and the velocity terms J_dot v (K, 6) (:func:`._dynamics.ee_kinematics`), the mass
    matrices H (K, 6+n, 6+n) and their Cholesky factors L, the bias forces C (K, 6+n).
    Computed once per step and shared (the §7.3 world's CLIK and observation use T, J and L)."""
    robot = cc.robot
    kin = jax.vmap(lambda q, v: ee_kinematics(robot, q, v))(qs, vs)
    kin["H"] = jax.vmap(lambda q: mass_matrix(robot, q))(qs)
    kin["L"] = sm.cholesky(kin["H"])
    kin["C"] = jax.vmap(lambda q, v: bias_forces(robot, q, v, current))(qs, vs)
    return kin


def constraint_violation_from_poses(cc: ClosedChain, T: Array, q_obj: Array) -> Array:
    """:func:`constraint_violation` from the gripper poses T (K, 4, 4) already computed."""
    R_o = rotation_matrix_from_quat(q_obj[3:7])

    def one(T, R_g, p_g):
        p_err = T[:3, 3] - (q_obj[:3] + R_o @ p_g)
        return jnp.concatenate([p_err, _vee_skew(T[:3, :3] @ (R_o @ R_g).T)])

    return jax.vmap(one)(T, cc.R_g, cc.p_g)


def accelerations(
    cc: ClosedChain, qs: Array, vs: Array, q_obj: Array, v_obj: Array, taus: Array, tau_obj: Array,
    current: Array | None = None, kin: dict[str, Array] | None = None,
) -> tuple[Array, Array, Array]:
    """Solves the DAE (5.15) for the accelerations and the multipliers.

    Args:
      qs: (K, 14), vs: (K, 13): I-AUV coordinates and velocities (see ``_dynamics``).
      q_obj: (7,), v_obj: (6,): the object's pose and body twist.
      taus: (K, 13) vehicle wrenches and joint torques; tau_obj: (6,) wrench on the object.
      kin: :func:`robot_kinematics` at (qs, vs, current), if the caller has it already.

    Returns:
      vdots (K, 13), vdot_obj (6,), lam (K, 6): grasp wrenches [force, torque] on the grippers, in n.
    """
    K = qs.shape[0]
    if kin is None:
        kin = robot_kinematics(cc, qs, vs, current)
    L, J_r = kin["L"], kin["J"]  # (K, 13, 13), (K, 6, 13)
    rhs = taus - kin["C"]
    H_o = mass_matrix(cc.obj, q_obj)
    rhs_o = tau_obj - bias_forces(cc.obj, q_obj, v_obj, current)
    J_o = -jax.vmap(lambda p: _object_jacobian(q_obj, p))(cc.p_g)  # (K, 6, 6)
    # J_dot v: the constraint rate's change along the motion with v held; the gripper's part
    # from the chain recursion, the grasp frame's (rigid on the object) in closed form
    R_o = rotation_matrix_from_quat(q_obj[3:7])
    w_o = R_o @ v_obj[3:6]
    u_o = R_o @ v_obj[:3]
    r_g = cc.p_g @ R_o.T  # (K, 3)
    obj_acc = jnp.cross(w_o, u_o)[None, :] + jnp.cross(w_o[None, :], jnp.cross(w_o[None, :], r_g))
    Jdot_v = kin["Jdot_v"] - jnp.concatenate([obj_acc, jnp.zeros_like(obj_acc)], axis=1)
    psi = constraint_violation_from_poses(cc, kin["T"], q_obj)
    Jv = kin["twist"] - jnp.concatenate([u_o[None, :] + jnp.cross(w_o[None, :], r_g),
                                         jnp.broadcast_to(w_o, (K, 3))], axis=1)
    gamma = -Jdot_v - 2 * cc.alpha * Jv - cc.beta**2 * psi  # (K, 6)
    # One forward substitution per I-AUV on the stacked right-hand sides [J^T, tau - C]: with
    # W = L^-1 J^T and w = L^-1 (tau - C), J H^-1 J^T = W^T W and J H^-1 (tau - C) = W^T w, and the
    # accelerations need a single back substitution, L^-T (w + W lambda), once lambda is known.
    sol_r = sm.solve_lower(L, jnp.concatenate([jnp.swapaxes(J_r, 1, 2), rhs[:, :, None]], axis=2))  # (K, 13, 7)
    W, w = sol_r[:, :, :6], sol_r[:, :, 6]
    L_o = sm.cholesky(H_o)
    a_o = sm.cho_solve(L_o, rhs_o[:, None])[:, 0]
    # The Schur complement A = J H^-1 J^T = D + U H_o^-1 U^T: D block-diagonal (D_k = J_k H_k^-1 J_k^T,
    # 6x6, positive definite: J_k's vehicle columns are invertible), U = [J_o,k] (6K x 6). Woodbury:
    # A^-1 b = y - D^-1 U S^-1 U^T y, y = D^-1 b, S = H_o + U^T D^-1 U (6x6, positive definite): five
    # 6x6 Cholesky factorisations instead of one of 6K x 6K.
    J_oT = jnp.swapaxes(J_o, 1, 2)
    D = sm.matmul(jnp.swapaxes(W, 1, 2), W)  # (K, 6, 6)
    b = gamma - jnp.sum(W * w[:, :, None], axis=1) - jnp.sum(J_o * a_o[None, None, :], axis=2)  # (K, 6)
    sol_d = sm.cho_solve(sm.cholesky(D), jnp.concatenate([J_o, b[:, :, None]], axis=2))  # (K, 6, 7)
    Dinv_U, y = sol_d[:, :, :6], sol_d[:, :, 6]
    S = H_o + jnp.sum(sm.matmul(J_oT, Dinv_U), axis=0)
    Uty = jnp.sum(J_oT * y[:, None, :], axis=(0, 2))  # (6,) U^T y
    z = sm.cho_solve(sm.cholesky(S), Uty[:, None])[:, 0]
    lam_k = y - jnp.sum(Dinv_U * z[None, None, :], axis=2)  # (K, 6)
    vdots = sm.solve_upper(jnp.swapaxes(L, 1, 2), (w + jnp.sum(W * lam_k[:, None, :], axis=2))[:, :, None])[:, :, 0]
    Jo_lam = jnp.sum(J_oT * lam_k[:, None, :], axis=(0, 2))  # (6,) J_o^T lambda
    vdot_o = a_o + sm.cho_solve(L_o, Jo_lam[:, None])[:, 0]
    return vdots, vdot_o, lam_k


def derivative(cc: ClosedChain, x: Array, taus: Array, tau_obj: Array, current: Array | None = None) -> Array:
    """x_dot of the flat state x = [K x (q (14), v (13)), q_obj (7), v_obj (6)]."""
    K = taus.shape[0]
    nq, nv = cc.robot.nq, cc.robot.nv
    xr = x[: K * (nq + nv)].reshape(K, nq + nv)
    qs, vs = xr[:, :nq], xr[:, nq:]
    q_o, v_o = x[K * (nq + nv): K * (nq + nv) + 7], x[K * (nq + nv) + 7:]
    vdots, vdot_o, _ = accelerations(cc, qs, vs, q_o, v_o, taus, tau_obj, current)
    qd = jax.vmap(lambda q, v: qdot(cc.robot, q, v))(qs, vs)
    return jnp.concatenate([jnp.concatenate([qd, vdots], axis=1).reshape(-1), qdot(cc.obj, q_o, v_o), vdot_o])


def step(cc: ClosedChain, x: Array, taus: Array, tau_obj: Array, dt: Array, current: Array | None = None) -> Array:
    """One RK4 step of the closed chain; every quaternion renormalised."""
    K = taus.shape[0]
    nq, nv = cc.robot.nq, cc.robot.nv
    x1 = rk4_rolled(lambda s: derivative(cc, s, taus, tau_obj, current), x, dt)
    xr = x1[: K * (nq + nv)].reshape(K, nq + nv)
    qn = xr[:, 3:7] / jnp.linalg.norm(xr[:, 3:7], axis=1, keepdims=True)
    xr = xr.at[:, 3:7].set(qn)
    o = K * (nq + nv)
    qo = x1[o + 3: o + 7]
    return jnp.concatenate([xr.reshape(-1), x1[o: o + 3], qo / jnp.linalg.norm(qo), x1[o + 7:]])


@partial(jax.jit, static_argnames=("steps",))
def rollout(cc: ClosedChain, x0: Array, taus: Array, tau_obj: Array, dt: Array, steps: int,
            current: Array | None = None) -> tuple[Array, Array]:
    """``steps`` RK4 steps with constant inputs.

    Returns:
      x_final (flat state), and the max |position part of psi| (m) per step, (steps,).
    """
    K = taus.shape[0]
    nq, nv = cc.robot.nq, cc.robot.nv

    def body(x, _):
        x1 = step(cc, x, taus, tau_obj, dt, current)
        xr = x1[: K * (nq + nv)].reshape(K, nq + nv)
        o = K * (nq + nv)
        psi = constraint_violation(cc, xr[:, :nq], x1[o: o + 7])
        return x1, jnp.max(jnp.linalg.norm(psi[:, :3], axis=1))

    return jax.lax.scan(body, x0, None, length=steps)
