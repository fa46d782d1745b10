"""Vehicle kinematics: Euler-angle (1.2)-(1.8) and quaternion attitude.

Frames: NED world ``n``, body ``b`` (SNAME: x forward, y starboard, z down).
Euler angles are ZYX (roll phi, pitch theta, yaw psi). Quaternions are ``wxyz``.

Erratum (1.3): the thesis prints the (2,1) entry of R_b^n as s_phi c_theta; the ZYX
rotation Rz(psi) Ry(theta) Rx(phi) has s_psi c_theta there, which is what we use.
"""

from __future__ import annotations

import jax.numpy as jnp

from hippojax.types import Array

__all__ = [
    "skew",
    "rotation_matrix",
    "euler_rate_matrix",
    "jacobian",
    "eta_dot",
    "quat_from_euler",
    "euler_from_quat",
    "rotation_matrix_from_quat",
    "quat_derivative",
    "quat_multiply",
    "quat_normalize",
]


def skew(a: Array) -> Array:
    """S(a) with S(a) b = a x b. a: (3,) -> (3, 3)."""
    zero = jnp.zeros_like(a[0])
    return jnp.stack(
        [
            jnp.stack([zero, -a[2], a[1]]),
            jnp.stack([a[2], zero, -a[0]]),
            jnp.stack([-a[1], a[0], zero]),
        ]
    )


def rotation_matrix(rpy: Array) -> Array:
    """R_b^n (1.3), corrected: maps body vectors to NED.

    Args:
      rpy: (3,) Euler angles [phi theta psi], rad (ZYX).

    Returns:
      (3, 3) rotation matrix n_R_b.
    """
    cphi, sphi = jnp.cos(rpy[0]), jnp.sin(rpy[0])
    cth, sth = jnp.cos(rpy[1]), jnp.sin(rpy[1])
    cpsi, spsi = jnp.cos(rpy[2]), jnp.sin(rpy[2])
    return jnp.stack(
        [
            jnp.stack([cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth]),
            jnp.stack([spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi]),
            jnp.stack([-sth, cth * sphi, cth * cphi]),
        ]
    )


def euler_rate_matrix(rpy: Array) -> Array:
    """T_b^n (1.6): Euler-angle rates from the body angular velocity.

    Singular at theta = +-pi/2; use the quaternion functions there.

    Args:
      rpy: (3,) Euler angles [phi theta psi], rad.

    Returns:
      (3, 3) matrix with d(rpy)/dt = T @ [p q r].
    """
    cphi, sphi = jnp.cos(rpy[0]), jnp.sin(rpy[0])
    cth, tth = jnp.cos(rpy[1]), jnp.tan(rpy[1])
    one, zero = jnp.ones_like(cphi), jnp.zeros_like(cphi)
    return jnp.stack(
        [
            jnp.stack([one, sphi * tth, cphi * tth]),
            jnp.stack([zero, cphi, -sphi]),
            jnp.stack([zero, sphi / cth, cphi / cth]),
        ]
    )


def jacobian(eta: Array) -> Array:
    """J_b^n (1.8) = blockdiag(R, T). eta: (6,) NED pose, m and rad -> (6, 6)."""
    z = jnp.zeros((3, 3), eta.dtype)
    R = rotation_matrix(eta[3:])
    T = euler_rate_matrix(eta[3:])
    return jnp.block([[R, z], [z, T]])


def eta_dot(eta: Array, nu: Array) -> Array:
    """(1.7): pose rate in n. eta: (6,) NED pose; nu: (6,) body twist -> (6,)."""
    R = rotation_matrix(eta[3:])
    T = euler_rate_matrix(eta[3:])
    return jnp.concatenate([R @ nu[:3], T @ nu[3:]])


def quat_from_euler(rpy: Array) -> Array:
    """Unit quaternion wxyz of the ZYX Euler angles. rpy: (3,) rad -> (4,)."""
    hr, hp, hy = rpy[0] / 2, rpy[1] / 2, rpy[2] / 2
    cr, sr = jnp.cos(hr), jnp.sin(hr)
    cp, sp = jnp.cos(hp), jnp.sin(hp)
    cy, sy = jnp.cos(hy), jnp.sin(hy)
    return jnp.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_quat(q: Array) -> Array:
    """ZYX Euler angles [phi theta psi] (rad) of a unit quaternion wxyz (4,) -> (3,)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    phi = jnp.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = jnp.arcsin(jnp.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return jnp.stack([phi, theta, psi])


def rotation_matrix_from_quat(q: Array) -> Array:
    """n_R_b of a unit quaternion wxyz. q: (4,) -> (3, 3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
        ]
    )


def quat_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a * b of wxyz quaternions (4,), (4,) -> (4,)."""
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    return jnp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_derivative(q: Array, omega_b: Array) -> Array:
    """dq/dt = q * [0, omega_b] / 2 (no singularity, unlike (1.6)).

    Args:
      q: (4,) attitude n_q_b, wxyz.
      omega_b: (3,) body angular velocity [p q r], rad/s.
    """
    return 0.5 * quat_multiply(q, jnp.concatenate([jnp.zeros_like(omega_b[:1]), omega_b]))


def quat_normalize(q: Array) -> Array:
    """q / |q|: (4,) -> (4,)."""
    return q / jnp.linalg.norm(q)
