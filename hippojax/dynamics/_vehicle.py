"""Fossen 6-DOF vehicle dynamics (1.10)-(1.29), general (non-diagonal) forms.

Equation of motion in the relative velocity nu_r = nu - nu_c (1.26):

    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau,    nu_dot = nu_r_dot + nu_c_dot

with M = M_RB + M_A, C = C_RB + C_A in the skew-symmetric form built from M, and
nu_c_dot the body-frame rate of a current that is constant in n. For a constant,
irrotational current this is *exactly* Fossen's (2011, (10.1)) form
M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D nu_r + g = tau
(Property 8.1: the two rigid-body parts differ by M_RB nu_c_dot, which cancels);
``tests/dynamics`` checks the identity. The thesis's (1.28)-(1.29) drops nu_c_dot;
that is a poorer approximation whenever the vehicle turns, so we keep it.

Current models (``current_model``):
  "3d": nu_c = R^T V_c with the full attitude (1.27), nu_c_dot = -omega x nu_c;
  "planar": only the yaw rotates the current (PythonVehicleSimulator's model),
  nu_c = Rz(psi)^T V_c, nu_c_dot = -r e_z x nu_c.

Erratum (1.25): the thesis prints g(eta) for the CG at the origin (r_B terms only);
we use the general form with the r_G terms.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp

from hippojax.types import Array

from ._kinematics import euler_rate_matrix, rotation_matrix, skew
from ._params import VehicleParams

__all__ = [
    "mass_matrix",
    "coriolis_from_mass",
    "coriolis",
    "damping",
    "restoring",
    "restoring_R",
    "current_velocity",
    "current_velocity_R",
    "accel",
    "accel_R",
    "derivative",
]

CurrentModel = Literal["3d", "planar"]


def mass_matrix(p: VehicleParams) -> Array:
    """M = M_RB + M_A (1.11): (6, 6), kg and kg m^2."""
    return p.M


def coriolis_from_mass(M: Array, nu: Array) -> Array:
    """Skew-symmetric Coriolis-centripetal matrix of a symmetric 6x6 mass matrix.

    C(nu) = [[0, -S(a)], [-S(a), -S(b)]], a = M11 nu1 + M12 nu2, b = M21 nu1 + M22 nu2
    (Fossen 2011, (3.46) and (6.43)); used for both M_RB and M_A.

    Args:
      M: (6, 6) symmetric mass matrix.
      nu: (6,) body twist [u v w p q r], m/s and rad/s.

    Returns:
      (6, 6) C(nu).
    """
    h = M @ nu
    a, b = h[:3], h[3:]
    Sa, Sb = skew(a), skew(b)
    z = jnp.zeros((3, 3), M.dtype)
    return jnp.block([[z, -Sa], [-Sa, -Sb]])


def _coriolis_force(M: Array, nu: Array) -> Array:
    """C(nu) @ nu without forming C: [nu2 x a, nu1 x a + nu2 x b]."""
    h = M @ nu
    a, b = h[:3], h[3:]
    return jnp.concatenate([jnp.cross(nu[3:], a), jnp.cross(nu[:3], a) + jnp.cross(nu[3:], b)])


def coriolis(p: VehicleParams, nu: Array) -> Array:
    """C(nu) = C_RB(nu) + C_A(nu) (1.12), general skew-symmetric forms.

    Args:
      p: vehicle.
      nu: (6,) body twist (relative to the water when there is a current).

    Returns:
      (6, 6) C(nu).
    """
    return coriolis_from_mass(p.M_RB, nu) + coriolis_from_mass(p.M_A, nu)


def damping(p: VehicleParams, nu: Array) -> Array:
    """D(nu) = D_lin + D_quad diag(|nu|) (1.18), general (coupled) form.

    Args:
      nu: (6,) body twist relative to the water, m/s and rad/s.

    Returns:
      (6, 6) positive damping matrix (the force is -D(nu) nu).
    """
    return p.D_lin + p.D_quad * jnp.abs(nu)[None, :]


def restoring(p: VehicleParams, eta: Array) -> Array:
    """g(eta) of (1.24), general form with the CG and CB offsets.

    g = -[f_g + f_b; r_g x f_g + r_b x f_b], f_g = R^T [0 0 W], f_b = -R^T [0 0 B].

    Args:
      eta: (6,) NED pose [x y z phi theta psi], m and rad.

    Returns:
      (6,) restoring wrench in b (on the left-hand side of (1.10)), N and N m.
    """
    return restoring_R(p, rotation_matrix(eta[3:]))


def restoring_R(p: VehicleParams, n_R_b: Array) -> Array:
    """g of (1.24) from the attitude as a rotation matrix n_R_b (3, 3) -> (6,)."""
    e_z = n_R_b[2, :]  # R^T [0, 0, 1]: the NED down axis seen in b
    f_g = p.weight * e_z
    f_b = -p.buoyancy * e_z
    return -jnp.concatenate([f_g + f_b, jnp.cross(p.r_g, f_g) + jnp.cross(p.r_b, f_b)])


def current_velocity(eta: Array, nu: Array, current_n: Array, model: CurrentModel = "3d") -> tuple[Array, Array]:
    """Body-frame current twist nu_c (1.27) and its body-frame rate.

    Args:
      eta: (6,) NED pose.
      nu: (6,) body twist (its angular part turns the current in b).
      current_n: (3,) current velocity in n, m/s, constant and irrotational.
      model: "3d" (full attitude) or "planar" (yaw only, PythonVehicleSimulator).

    Returns:
      nu_c: (6,) [u_c v_c w_c 0 0 0] in b;  nu_c_dot: (6,) its rate in b.
    """
    return current_velocity_R(rotation_matrix(eta[3:]), nu, current_n, model)


def current_velocity_R(n_R_b: Array, nu: Array, current_n: Array, model: CurrentModel = "3d") -> tuple[Array, Array]:
    """:func:`current_velocity` from the attitude as a rotation matrix n_R_b (3, 3)."""
    if model == "3d":
        v_c = n_R_b.T @ current_n
        omega = nu[3:]
    elif model == "planar":
        # heading from R: R[0,0] = c_psi c_theta, R[1,0] = s_psi c_theta
        h = jnp.sqrt(n_R_b[0, 0] ** 2 + n_R_b[1, 0] ** 2)
        c, s = n_R_b[0, 0] / h, n_R_b[1, 0] / h
        v_c = jnp.stack([c * current_n[0] + s * current_n[1], -s * current_n[0] + c * current_n[1], current_n[2]])
        zero = jnp.zeros_like(nu[5])
        omega = jnp.stack([zero, zero, nu[5]])
    else:
        raise ValueError(f"current_model must be '3d' or 'planar', got {model!r}")
    zeros = jnp.zeros_like(v_c)
    return jnp.concatenate([v_c, zeros]), jnp.concatenate([-jnp.cross(omega, v_c), zeros])


def accel(
    p: VehicleParams,
    eta: Array,
    nu: Array,
    tau: Array,
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
) -> Array:
    """nu_dot of (1.10)/(1.29).

    Args:
      p: vehicle.
      eta: (6,) NED pose [x y z phi theta psi], m and rad.
      nu: (6,) body twist [u v w p q r], m/s and rad/s.
      tau: (6,) total external body wrench [X Y Z K M N], N and N m: thrusters plus any
        vehicle-specific force (fins, lift, cross-flow) the caller adds.
      current: (3,) ocean current in n, m/s, or None for still water.
      current_model: "3d" or "planar" (module docstring).

    Returns:
      (6,) nu_dot, m/s^2 and rad/s^2.
    """
    return accel_R(p, rotation_matrix(eta[3:]), nu, tau, current, current_model=current_model)


def accel_R(
    p: VehicleParams,
    n_R_b: Array,
    nu: Array,
    tau: Array,
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
) -> Array:
    """:func:`accel` from the attitude as a rotation matrix n_R_b (3, 3) (quaternion states)."""
    with jax.named_scope("fossen_accel"):
        if current is None:
            nu_r, nu_c_dot = nu, jnp.zeros_like(nu)
        else:
            nu_c, nu_c_dot = current_velocity_R(n_R_b, nu, current, current_model)
            nu_r = nu - nu_c
        cor = _coriolis_force(p.M, nu_r)  # C is linear in M: C_RB + C_A at once
        dmp = damping(p, nu_r) @ nu_r
        rhs = tau - cor - dmp - restoring_R(p, n_R_b)
        return nu_c_dot + p.M_inv @ rhs


def derivative(
    p: VehicleParams,
    x: Array,
    tau: Array,
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
) -> Array:
    """x_dot of the 12-state x = [eta, nu]: [J(eta) nu, nu_dot]. x: (12,) -> (12,)."""
    eta, nu = x[:6], x[6:]
    R = rotation_matrix(eta[3:])
    T = euler_rate_matrix(eta[3:])
    deta = jnp.concatenate([R @ nu[:3], T @ nu[3:]])
    return jnp.concatenate([deta, accel_R(p, R, nu, tau, current, current_model=current_model)])
