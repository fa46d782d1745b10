"""Arm kinematics (thesis §5.1.1): DH forward kinematics (5.1)-(5.4), the geometric
Jacobian (5.5), the right pseudo-inverse (5.7), null-space motion (5.8) with the
manipulability measure (5.10) and its gradient by autodiff (5.9), damped least
squares (5.11), and joint limits.

Twists of the end effector are ordered linear first, ``v_e = [p_dot, omega]`` (5.5).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hippojax.types import Array

from .. import _smallmat as _sm
from ._params import ArmParams

__all__ = [
    "dh_transform",
    "joint_frames",
    "forward_kinematics",
    "forward_kinematics_b",
    "jacobian",
    "pinv_right",
    "manipulability",
    "manipulability_gradient",
    "null_space_projector",
    "null_space_rates",
    "dls_inverse",
    "clamp_to_limits",
    "link_tree",
    "limit_rates",
]


def _rot_z(t: Array) -> Array:
    c, s = jnp.cos(t), jnp.sin(t)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])


def dh_transform(a: Array, alpha: Array, d: Array, theta: Array) -> Array:
    """A_i^{i-1} of (5.3): Rz(theta) Tz(d) Tx(a) Rx(alpha). Scalars -> (4, 4)."""
    ct, st = jnp.cos(theta), jnp.sin(theta)
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    o, z = jnp.ones_like(ct), jnp.zeros_like(ct)
    return jnp.stack(
        [
            jnp.stack([ct, -st * ca, st * sa, a * ct]),
            jnp.stack([st, ct * ca, -ct * sa, a * st]),
            jnp.stack([z, sa, ca, d + z]),
            jnp.stack([z, z, z, o]),
        ]
    )


def joint_frames(arm: ArmParams, q: Array) -> Array:
    """T_0^{i} for i = 0..n (frame <0> first, the end effector last).

    Args:
      q: (n,) joint angles, rad.

    Returns:
      (n+1, 4, 4) homogeneous transforms in frame <0>.
    """
    theta = q + arm.theta_offset
    A = jax.vmap(dh_transform)(arm.a, arm.alpha, arm.d, theta)
    T = [jnp.eye(4, dtype=q.dtype)]
    for i in range(arm.n):  # n is static and small: an unrolled product (5.2)
        T.append(T[-1] @ A[i])
    return jnp.stack(T)


def forward_kinematics(arm: ArmParams, q: Array) -> Array:
    """T_n^0(q) of (5.1)-(5.4): the end-effector pose in the arm base frame <0>.

    Args:
      q: (n,) joint angles, rad.

    Returns:
      (4, 4) [[n s a p], [0 0 0 1]] with p in m.
    """
    return joint_frames(arm, q)[-1]


def forward_kinematics_b(arm: ArmParams, q: Array) -> Array:
    """End-effector pose in the vehicle body frame b: (4, 4)."""
    T0 = jnp.eye(4, dtype=q.dtype).at[:3, :3].set(arm.b_R_0).at[:3, 3].set(arm.b_p_0)
    return T0 @ forward_kinematics(arm, q)


def jacobian(arm: ArmParams, q: Array) -> Array:
    """Geometric Jacobian J(q) of (5.5) in frame <0>: v_e = [p_dot, omega] = J q_dot.

    Column i is [z_{i-1} x (p_e - p_{i-1}); z_{i-1}] (revolute joints).

    Args:
      q: (n,) joint angles, rad.

    Returns:
      (6, n): rows 0-2 m/rad, rows 3-5 dimensionless.
    """
    T = joint_frames(arm, q)
    z = T[:-1, :3, 2]  # (n, 3) joint axes
    p = T[:-1, :3, 3]  # (n, 3) joint origins
    pe = T[-1, :3, 3]
    Jp = jnp.cross(z, pe[None, :] - p)
    return jnp.concatenate([Jp.T, z.T], axis=0)


def pinv_right(J: Array) -> Array:
    """Right Moore-Penrose pseudo-inverse (5.7): J^T (J J^T)^{-1}. J: (m, n) -> (n, m).

    Exact only where J has full row rank; near a singularity use :func:`dls_inverse`.
    """
    return J.T @ jnp.linalg.solve(J @ J.T, jnp.eye(J.shape[0], dtype=J.dtype))


def dls_inverse(J: Array, damping: Array) -> Array:
    """Damped least-squares inverse (5.11): J^T (J J^T + k^2 I)^{-1}.

    Args:
      J: (m, n) Jacobian.
      damping: () k, in the units of J's entries (m for position rows).

    Returns:
      (n, m).
    """
    m = J.shape[0]
    A = J @ J.T + damping**2 * jnp.eye(m, dtype=J.dtype)
    # A is symmetric positive definite (k > 0): a Cholesky, written out (``_smallmat``) so that a
    # batch of arms needs no library call; J^T A^-1 = (A^-1 J)^T
    return _sm.cho_solve(_sm.cholesky(A), J).T


def manipulability(arm: ArmParams, q: Array) -> Array:
    """w(q) = sqrt(det(J J^T)) (5.10); zero at a singular configuration. q: (n,) -> ()."""
    J = jacobian(arm, q)
    # From the QR factorisation J^T = Q R: det(J J^T) = det(R)^2, so w = prod |R_ii|. Unlike a
    # Cholesky of J J^T, whose smallest eigenvalue rounds negative near a singularity in
    # float32 (sigma_min ~ 1e-5 gave NaN), this squares nothing and stays finite there.
    _, R = _sm.qr(J.T)
    return jnp.prod(jnp.abs(jnp.diagonal(R)))


def manipulability_gradient(arm: ArmParams, q: Array) -> Array:
    """(dw/dq)^T by autodiff, the direction of (5.9). q: (n,) -> (n,)."""
    return jax.grad(lambda x: manipulability(arm, x))(q)


def null_space_projector(J: Array, J_inv: Array | None = None) -> Array:
    """The projector N of (5.8) onto the null space of J: (m, n) -> (n, n).

    With ``J_inv=None`` (use this): the orthogonal projector I_n - Q Q^T, where J^T = Q R is
    the reduced QR factorisation. It equals I_n - J^+ J of (5.7)-(5.8) wherever J has full row
    rank, and unlike that formula it stays a projector at and near a singularity: N N = N,
    N^T = N and J N = 0 to round-off whatever cond(J) is (Q is orthonormal by construction,
    and range(J^T) lies in span(Q) even when J loses rank, so the null motion never leaks
    into the task; at a singularity it only loses the lost direction).

    With ``J_inv`` given: the thesis's literal I_n - J_inv J. That is a projector only when
    J_inv is the exact pseudo-inverse (5.7). With the damped inverse (5.11) it is not: its
    eigenvalues on the row space of J are k^2 / (sigma_i^2 + k^2), so it lets that fraction
    of q_dot0 through to the end effector (at sigma ~ k, half of it), and a closed loop's
    feedback then cancels it, fighting the secondary task. Do not pass a DLS inverse here.
    """
    n = J.shape[1]
    eye = jnp.eye(n, dtype=J.dtype)
    if J_inv is not None:
        return eye - J_inv @ J
    Q, _ = _sm.qr(J.T)  # (n, m), orthonormal columns spanning range(J^T)
    return eye - Q @ Q.T


def null_space_rates(arm: ArmParams, q: Array, v_e: Array, k0: Array, damping: Array | None = None) -> Array:
    """q_dot of (5.8) with q_dot0 = k0 (dw/dq)^T of (5.9)-(5.10).

    The task part uses the exact pseudo-inverse (5.7), or the damped one (5.11) when
    ``damping`` is given; the null-space part always uses the exact orthogonal projector of
    :func:`null_space_projector` (never I - J* J with the damped J*, which leaks into the task).
    k0 > 0 climbs w: a gradient *ascent* away from singularities.

    Args:
      q: (n,) joint angles, rad.
      v_e: (6,) desired end-effector twist [p_dot, omega] in frame <0>, m/s and rad/s.
      k0: () gain of the manipulability gradient, >= 0, rad/s per unit of dw/dq.
      damping: () DLS damping k of (5.11), or None for the exact pseudo-inverse (5.7).

    Returns:
      (n,) joint rates, rad/s.
    """
    J = jacobian(arm, q)
    J_inv = pinv_right(J) if damping is None else dls_inverse(J, damping)
    q0 = k0 * manipulability_gradient(arm, q)
    return J_inv @ v_e + null_space_projector(J) @ q0


def clamp_to_limits(arm: ArmParams, q: Array) -> Array:
    """q clipped to [q_min, q_max]. q: (n,) rad -> (n,)."""
    return jnp.clip(q, arm.q_min, arm.q_max)


def limit_rates(arm: ArmParams, q: Array, q_dot: Array) -> Array:
    """Zeroes the joint rates that would push a joint further past its limit. (n,) -> (n,)."""
    blocked = ((q >= arm.q_max) & (q_dot > 0)) | ((q <= arm.q_min) & (q_dot < 0))
    return jnp.where(blocked, jnp.zeros_like(q_dot), q_dot)


def link_tree(arm: ArmParams) -> tuple[Array, Array]:
    """Fixed parent-to-child transforms of the link bodies, and of the end effector.

    Link body i's frame is DH frame i-1 turned by joint i about its z axis; at q = 0 it
    sits at ``X[i]`` in its parent's frame (frame <0> for link 1). With the joint turned,
    the body is at X[i] Rz(q_i). The end-effector frame <n> is at ``X_ee`` in link n.

    Returns:
      X: (n, 4, 4) parent-to-child transforms at q = 0.  X_ee: (4, 4).
    """
    dt = arm.a.dtype
    zero = jnp.zeros((), dt)
    rz = lambda t: jnp.eye(4, dtype=dt).at[:3, :3].set(_rot_z(t))
    X = [rz(arm.theta_offset[0])]
    for i in range(1, arm.n):
        X.append(dh_transform(arm.a[i - 1], arm.alpha[i - 1], arm.d[i - 1], zero) @ rz(arm.theta_offset[i]))
    X_ee = dh_transform(arm.a[-1], arm.alpha[-1], arm.d[-1], zero)
    return jnp.stack(X), X_ee
