"""Closed-loop inverse kinematics of the I-AUV's arm while the vehicle floats (thesis
§5.1.3.2, Fig. 5.9; (5.6)-(5.11)).

The vehicle is unactuated (it floats and drifts in the current); the arm's joints are
servoed to the CLIK rates. Each control step:

1. the end-effector error e = [p_d - p_e; e_o], e_o = (n x n_d + s x s_d + a x a_d) / 2
   (Siciliano's axis-angle error of the frames' unit vectors (5.4)), in n;
2. the arm must deliver v_d + K e minus what the measured vehicle twist already does,
   J_veh nu; the joint rates are the damped least-squares solution (5.11) plus the
   null-space motion (5.8) up the manipulability gradient (5.9)-(5.10);
3. a joint servo asks q_ddot = k_v (q_dot_ref - q_dot), and the joint torques that
   realise it on the floating system follow exactly from H and C (the vehicle's wrench
   is zero: H_bb nu_dot = -C_b - H_bq q_ddot, tau_q = H_qb nu_dot + H_qq q_ddot + C_q).

The null-space term, and why it is built this way:

* the projector is the exact orthogonal one onto null(J_arm)
  (:func:`hippojax.dynamics.arm.null_space_projector`, from a QR of J_arm^T), not
  I - J* J with the damped inverse J*: that matrix is not a projector and passes
  k^2 / (sigma^2 + k^2) of the gradient's row-space part to the gripper, where the
  Cartesian feedback K e then cancels it. With the exact projector J_arm N = 0, so the
  self-motion adds no gripper velocity and the tracking loop has nothing to fight
  (the vehicle's reaction to the arm's motion is a real disturbance; -J_veh nu and
  K e take it, as they take the drift);
* the gradient is (dw/dq_arm)^T of the arm's own w = sqrt(det(J J^T)) (5.10), taken
  with respect to the 7 arm joints only (the vehicle is not part of the redundancy
  here: it is unactuated). w is the same for J_arm in n and in the arm base frame <0>
  (they differ by a rotation of both row blocks), so the fixed-base function is used;
* k0 > 0 is gradient *ascent* (5.9). Only the component of the gradient along the
  self-motion (for this 7-joint arm and a 6-D task, the one-dimensional "elbow swivel")
  survives the projection: at ordinary postures it is a few per cent of |dw/dq| (w is
  governed by the reach, i.e. the elbow, which the task fixes), so k0 must be of order
  1 / |N dw/dq| ~ 1e2-1e3 rad/s per unit of dw/dq (w ~ 1e-3 for this arm, m^3) to move the
  swivel at a fraction of a rad/s. The tests use k0 = 300.
"""

from __future__ import annotations

import jax.numpy as jnp

from hippojax.types import Array, pytree_dataclass

from ..arm._kinematics import dls_inverse, manipulability_gradient, null_space_projector
from ..arm._params import ArmParams
from ._dynamics import bias_forces, end_effector_jacobian, end_effector_pose, mass_matrix, step
from ._params import MultibodyParams

__all__ = ["ClikGains", "orientation_error", "clik_rates", "floating_joint_torques", "clik_step"]


@pytree_dataclass
class ClikGains:
    """K: () Cartesian error gain, 1/s.  damping: () DLS k of (5.11) (task part only).
    k0: () null-space gain of (5.9), >= 0, rad/s per unit of dw/dq (module doc: ~1e2-1e3).
    k_v: () joint-servo rate gain, 1/s."""

    K: Array
    damping: Array
    k0: Array
    k_v: Array


def orientation_error(R: Array, R_d: Array) -> Array:
    """(n x n_d + s x s_d + a x a_d) / 2 in n: (3,) rad (small-angle)."""
    return 0.5 * (jnp.cross(R[:, 0], R_d[:, 0]) + jnp.cross(R[:, 1], R_d[:, 1]) + jnp.cross(R[:, 2], R_d[:, 2]))


def clik_rates(mp: MultibodyParams, arm: ArmParams, x: Array, p_d: Array, v_d: Array, R_d: Array,
               gains: ClikGains) -> tuple[Array, Array]:
    """Joint-rate reference and the Cartesian error.

    Args:
      x: (27,) I-AUV state [q (14), v (13)].
      p_d: (3,) desired gripper position in n, m.  v_d: (6,) desired twist [p_dot, w] in n.
      R_d: (3, 3) desired gripper orientation n_R_e.

    Returns:
      q_dot_ref (n,) rad/s, e (6,) [position error m, orientation error rad].
    """
    nq = mp.nq
    q, v = x[:nq], x[nq:]
    T = end_effector_pose(mp, q)
    J = end_effector_jacobian(mp, q)
    J_veh, J_arm = J[:, :6], J[:, 6:]
    e = jnp.concatenate([p_d - T[:3, 3], orientation_error(T[:3, :3], R_d)])
    target = v_d + gains.K * e - J_veh @ v[:6]
    J_inv = dls_inverse(J_arm, gains.damping)
    grad_w = manipulability_gradient(arm, q[7:])  # w.r.t. the arm joints only
    return J_inv @ target + null_space_projector(J_arm) @ (gains.k0 * grad_w), e


def floating_joint_torques(mp: MultibodyParams, x: Array, qdd: Array, current: Array | None = None) -> Array:
    """Joint torques (n,) that give joint accelerations ``qdd`` with no vehicle wrench."""
    nq = mp.nq
    q, v = x[:nq], x[nq:]
    H = mass_matrix(mp, q)
    C = bias_forces(mp, q, v, current)
    nu_dot = jnp.linalg.solve(H[:6, :6], -C[:6] - H[:6, 6:] @ qdd)
    return H[6:, :6] @ nu_dot + H[6:, 6:] @ qdd + C[6:]


def clik_step(mp: MultibodyParams, arm: ArmParams, x: Array, p_d: Array, v_d: Array, R_d: Array,
              gains: ClikGains, dt: Array, current: Array | None = None) -> tuple[Array, Array]:
    """One control period: CLIK rates, joint servo torques, one RK4 step of the I-AUV.

    Returns:
      x_next (27,), e (6,) the error at the start of the step.
    """
    nq = mp.nq
    qd_ref, e = clik_rates(mp, arm, x, p_d, v_d, R_d, gains)
    qdd = gains.k_v * (qd_ref - x[nq + 6:])
    tau_q = floating_joint_torques(mp, x, qdd, current)
    tau = jnp.concatenate([jnp.zeros(6, x.dtype), tau_q])
    return step(mp, x, tau, dt, "rk4", current), e
