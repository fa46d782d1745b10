"""Closed-loop inverse kinematics of the I-AUV's arm (thesis §5.1.3.2, Fig. 5.9) as a controller.

The blocks of Fig. 5.9, one call per control period:

1. direct kinematics: the gripper pose T_e(q) and the whole-body Jacobian J = [J_veh, J_arm]
   of the floating I-AUV (:mod:`hippojax.dynamics.multibody`);
2. robust error generation with a quaternion orientation error (Siciliano et al., Robotics,
   2009, (3.91)): with Q_e = (eta_e, eps_e), Q_d = (eta_d, eps_d) the unit quaternions of
   n_R_e and n_R_d,
       e_o = 2 (eta_e eps_d - eta_d eps_e - eps_d x eps_e)       (in n)
   which is the vector part of Q_d Q_e^-1 (the factor 2 makes e_o ~ theta * axis for small
   errors, rad, like the position error's m). Q_d is taken on the same hemisphere as Q_e
   (the double cover), so the error always turns the short way and never flips;
3. inverse differential kinematics: the arm delivers v_d + K e minus what the measured
   vehicle twist already contributes (J_veh nu), by the damped least-squares inverse (5.11),
   plus the null-space motion (5.8) up the manipulability gradient (5.9)-(5.10), reusing
   :mod:`hippojax.dynamics.arm`. The null-space projector is the exact orthogonal one
   (:func:`hippojax.dynamics.arm.null_space_projector` with no inverse, from a QR of J_arm^T):
   I - J* J with the damped J* is not a projector; it passes k^2 / (sigma^2 + k^2) of the
   manipulability gradient's row-space part to the gripper (about 8 % at the default k = 2 cm
   and sigma_min ~ 0.07 of an ordinary posture), which the Cartesian feedback then cancels.
   The gradient is taken w.r.t. the arm joints only, k0 > 0 ascends w (see
   :mod:`hippojax.dynamics.multibody._clik` for the gain's scale);
4. joint PID: the joint-rate reference integrates into a joint-position reference q_ref
   (the controller's state), tracked by a PD in acceleration, q_ddot* = kp (q_ref - q) +
   kd (q_dot_ref - q_dot), turned into torques by the arm's inertia with the vehicle free,
   H_qq - H_qb H_bb^-1 H_bq (from :func:`hippojax.dynamics.multibody.mass_matrix`, added mass
   included), then saturated. No bias-force feed-forward: the unconstrained model's (what
   :func:`~hippojax.dynamics.multibody.floating_joint_torques` adds) makes the arm push against the
   held object (0.5 N m on the shoulder at rest); the CLIK's integral action in q_ref takes the
   load instead. Scaling by the inertia matters:
   the wrist housings weigh 70 g, and a joint-space PD with N m gains that moves the shoulder
   makes the wrist's self-motion unstable at any practical step (we saw it diverge in 15 steps
   of 0.01 s). q_ref is kept within ``q_band`` of the measured q (anti-windup: when a closed
   chain or a limit stops the arm, the reference does not run away) and within the joint limits.

A pure ``(params, obs, state) -> (cmd, state)`` like the vehicle PID, on one I-AUV; vmap it over
the swarm. The vehicle is controlled separately (decoupled control, §5.1.3): this controller
outputs the joint torques only.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from hippojax.dynamics import arm as _arm
from hippojax.dynamics import multibody as _mb
from hippojax.dynamics import smallmat as _sm
from hippojax.dynamics.arm import ArmParams
from hippojax.dynamics.multibody import MultibodyParams
from hippojax.types import Array, check_leaves, pytree_dataclass

__all__ = ["ClikParams", "ClikObs", "ClikState", "clik_init", "clik", "clik_error", "quat_from_rotation",
           "quaternion_error"]


def quat_from_rotation(R: Array) -> Array:
    """Unit quaternion wxyz (w >= 0) of a rotation matrix (Shepperd's method). (3, 3) -> (4,).

    Each of the four candidate formulas divides by the largest of 1 + tr R, 1 + 2 R_ii - tr R,
    so the branch used is always well conditioned (and differentiable).
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cand = jnp.stack([1.0 + tr, 1.0 + 2 * R[0, 0] - tr, 1.0 + 2 * R[1, 1] - tr, 1.0 + 2 * R[2, 2] - tr])
    k = jnp.argmax(cand)
    s = 2.0 * jnp.sqrt(jnp.maximum(cand[k], 1e-12))  # 4 * |component k|
    q0 = jnp.stack([s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    q1 = jnp.stack([(R[2, 1] - R[1, 2]) / s, s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    q2 = jnp.stack([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s])
    q3 = jnp.stack([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4])
    q = jnp.stack([q0, q1, q2, q3])[k]
    return q * jnp.where(q[0] < 0, -1.0, 1.0)


def quaternion_error(q_e: Array, q_d: Array) -> Array:
    """e_o = 2 (eta_e eps_d - eta_d eps_e - eps_d x eps_e) (3,), rad, in n (module doc).

    Args:
      q_e: (4,) wxyz of the actual frame n_R_e.  q_d: (4,) wxyz of the desired frame n_R_d.
    """
    q_d = q_d * jnp.where(jnp.dot(q_e, q_d) < 0, -1.0, 1.0)
    eta_e, eps_e = q_e[0], q_e[1:]
    eta_d, eps_d = q_d[0], q_d[1:]
    return 2.0 * (eta_e * eps_d - eta_d * eps_e - jnp.cross(eps_d, eps_e))


@pytree_dataclass
class ClikParams:
    """Gains and model of the arm's CLIK (all leaves; n joints).

    robot: MultibodyParams of the I-AUV (kinematics only are used).  arm: its ArmParams (limits,
      manipulability).
    K_p: () position error gain, 1/s.  K_o: () orientation error gain, 1/s.
    damping: () DLS k of (5.11), m.  k0: () null-space manipulability gain of (5.9), rad/s per unit w'.
    kp: (n,) joint stiffness per unit inertia, 1/s^2.  kd: (n,) joint damping per unit inertia, 1/s.
    q_band: () anti-windup band of q_ref around the measured q, rad.
    tau_max: (n,) joint torque saturation, N m.  dt: () controller period, s.
    """

    robot: MultibodyParams
    arm: ArmParams
    K_p: Array
    K_o: Array
    damping: Array
    k0: Array
    kp: Array
    kd: Array
    q_band: Array
    tau_max: Array
    dt: Array

    @classmethod
    def create(cls, robot: MultibodyParams, arm: ArmParams, *, K_p: Any = 1.0, K_o: Any = 1.0, damping: Any = 0.02,
               k0: Any = 0.5, kp: Any = 100.0, kd: Any = 20.0, q_band: Any = 0.05, tau_max: Any = 5.0, dt: Any = 0.01,
               dtype: Any = None) -> ClikParams:
        """Validated constructor. Defaults (assumed, tuned on §7.3): a CLIK bandwidth of 1 rad/s, about
        the vehicles' (0.8 rad/s), so the arms stay compliant inside the closed chain; a joint loop of
        10 rad/s, critically damped (kp = 100, kd = 20; kd dt = 0.2 at dt = 0.01 s); a 0.05 rad
        anti-windup band. Stiffer arms (kp = 400, K = 2, band 0.2) fought each other through the
        object: 2.5x the grasp drift and 7x the joint speeds. DLS damping 2 cm, small against the
        0.41 m reach; 5 N m servos. k0 = 0.5 leaves the null-space motion negligible on this arm
        (|N dw/dq| ~ 1e-4 at ordinary postures: ~5e-5 rad/s of swivel); for singularity avoidance
        use k0 ~ 300 (tests/multibody/test_clik.py). The default keeps the tuned §7.3 transport."""
        dtype = dtype or jnp.result_type(float)
        n = arm.n
        vals = dict(K_p=K_p, K_o=K_o, damping=damping, k0=k0, q_band=q_band, dt=dt)
        out = {k: jnp.asarray(v, dtype) for k, v in vals.items()}
        for k in ("kp", "kd", "tau_max"):
            out[k] = jnp.broadcast_to(jnp.asarray(locals()[k], dtype), (n,))
        for k, v in out.items():
            if bool(jnp.any(v < 0)):
                raise ValueError(f"ClikParams.{k} must be >= 0, got {v!r}")
        for k in ("dt", "q_band"):
            if float(out[k]) <= 0:
                raise ValueError(f"ClikParams.{k} must be > 0, got {float(out[k])!r}")
        p = cls(robot=robot.astype(dtype), arm=arm.astype(dtype), **out)
        check_leaves(p)
        return p


@pytree_dataclass
class ClikObs:
    """What the CLIK sees: q (7+n,) I-AUV coordinates [n_p_b, n_q_b wxyz, joint angles], v (6+n,)
    velocities [nu, joint rates] (measured); p_d (3,) desired gripper position in n, m; quat_d (4,)
    desired gripper attitude n_q_e wxyz; v_d (6,) desired gripper twist [p_dot, omega] in n."""

    q: Array
    v: Array
    p_d: Array
    quat_d: Array
    v_d: Array


@pytree_dataclass
class ClikState:
    """q_ref: (n,) joint-position reference, rad (the integrated CLIK rates)."""

    q_ref: Array


def clik_init(q_arm: Array) -> ClikState:
    """Starts the joint reference at the measured joint angles q_arm (n,)."""
    return ClikState(q_ref=jnp.asarray(q_arm))


def clik_error(p: ClikParams, q: Array) -> tuple[Array, Array, Array]:
    """Gripper pose and Jacobian at q: (T_e (4, 4) in n, J (6, 6+n), Q_e (4,))."""
    T = _mb.end_effector_pose(p.robot, q)
    J = _mb.end_effector_jacobian(p.robot, q)
    return T, J, quat_from_rotation(T[:3, :3])


def _null_space_gradient(J_arm: Array) -> tuple[Array, Array]:
    """The exact null-space projector and (dw/dq)^T of w = sqrt(det(J J^T)) from one QR of J_arm^T.

    J_arm: (6, n) the arm's geometric Jacobian, columns [z_j x r_j; z_j] with z_j joint j's axis and
    r_j = p_e - p_j (any frame: w is invariant to a rotation of both row blocks, so this is the
    fixed-base :func:`hippojax.dynamics.arm.manipulability_gradient` of the same arm). In closed form
    instead of autodiff through the QR: dw/dq_i = w tr(J^+ dJ/dq_i) (Jacobi's formula), J^+ = Q R^-T,
    and for revolute joints dJ_j/dq_i = [z_i x J_lin,j; z_i x z_j] for i <= j, [z_j x J_lin,i; 0]
    for i > j, so dw/dq_i = w (z_i . sum_{j>=i} g_j + J_lin,i . sum_{j<i} h_j) with
    g_j = J_lin,j x P_lin,j + z_j x P_ang,j and h_j = P_lin,j x z_j, P = J^+ (rows j).

    Returns: N (n, n) = I - Q Q^T (as :func:`hippojax.dynamics.arm.null_space_projector`), grad (n,).
    """
    n = J_arm.shape[1]
    Q, R = _sm.qr(J_arm.T)  # (n, 6), (6, 6)
    N = jnp.eye(n, dtype=J_arm.dtype) - Q @ Q.T
    w = jnp.prod(jnp.abs(jnp.diagonal(R)))
    # w J^+ = Q (w R^-T); w R^-1 stays finite where R_ii -> 0 only through the product, as autodiff's
    P = Q @ _sm.solve_upper(R, jnp.eye(R.shape[0], dtype=R.dtype)).T  # (n, 6)
    J_lin, z = J_arm[:3].T, J_arm[3:].T  # (n, 3)
    g = jnp.cross(J_lin, P[:, :3]) + jnp.cross(z, P[:, 3:])
    h = jnp.cross(P[:, :3], z)
    G = jnp.cumsum(g[::-1], axis=0)[::-1]  # sum_{j >= i}
    Hs = jnp.concatenate([jnp.zeros((1, 3), J_arm.dtype), jnp.cumsum(h, axis=0)[:-1]], axis=0)  # sum_{j < i}
    return N, w * (jnp.sum(z * G, axis=1) + jnp.sum(J_lin * Hs, axis=1))


def clik(p: ClikParams, obs: ClikObs, state: ClikState,
         kin: tuple[Array, Array, Array] | None = None) -> tuple[Array, ClikState]:
    """One CLIK period (module doc).

    kin: optional (T_e (4, 4), J (6, 6+n), L (6+n, 6+n)) at obs.q, computed by the caller for
      ``p.robot`` (e.g. :func:`hippojax.dynamics.multibody.closed.robot_kinematics`): the gripper
      pose, the whole-body Jacobian and the lower Cholesky factor of H(q); without it they are
      computed here. The arm's inertia with the vehicle free, H_qq - H_qb H_bb^-1 H_bq, is
      L_qq L_qq^T (the Schur complement of a Cholesky-factored matrix), and the manipulability
      gradient comes in closed form from the same J (:func:`_null_space_gradient`; the quaternion
      in obs.q must be a unit one).

    Returns:
      tau_q (n,) joint torques, N m (saturated), and the next state.
    """
    q, v = obs.q, obs.v
    qa, qa_dot = q[7:], v[6:]
    if kin is None:
        T, J, _ = clik_error(p, q)
        kin = (T, J, _sm.cholesky(_mb.mass_matrix(p.robot, q)))
    T, J, L = kin
    quat_e = quat_from_rotation(T[:3, :3])
    e = jnp.concatenate([p.K_p * (obs.p_d - T[:3, 3]), p.K_o * quaternion_error(quat_e, obs.quat_d)])
    J_veh, J_arm = J[:, :6], J[:, 6:]
    target = obs.v_d + e - J_veh @ v[:6]
    J_inv = _arm.dls_inverse(J_arm, p.damping)
    # the exact projector, not I - J_inv J with the damped J_inv: at damping 2 cm that leaks
    # ~8 % of the gradient's row-space part into the gripper motion (see the module doc)
    N, grad_w = _null_space_gradient(J_arm)
    qd_ref = _arm.limit_rates(p.arm, qa, J_inv @ target + N @ (p.k0 * grad_w))
    q_ref = jnp.clip(state.q_ref + p.dt * qd_ref, qa - p.q_band, qa + p.q_band)
    q_ref = _arm.clamp_to_limits(p.arm, q_ref)
    qdd = p.kp * (q_ref - qa) + p.kd * (qd_ref - qa_dot)
    L_qq = L[6:, 6:]
    tau = L_qq @ (L_qq.T @ qdd)
    tau = jnp.clip(tau, -p.tau_max, p.tau_max)
    return tau, ClikState(q_ref=q_ref)
