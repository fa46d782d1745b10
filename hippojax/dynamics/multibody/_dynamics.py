"""Vehicle + arm multibody dynamics in reduced coordinates (thesis §5.1.2).

Generalised coordinates: q = [n_p_b (3), n_q_b wxyz (4), joint angles (n)], velocities
v = [nu (6, Fossen order [u v w p q r], body frame), joint rates (n)]. Inside, spatial
vectors are angular first in body coordinates (``_spatial``); the boundary converts.

Equation of motion, H(q) v_dot + C(q, v) = [tau_b; tau_q]:
* H by the composite-rigid-body algorithm over I_i = I_RB,i + M_A,i: each body's added
  mass inside its spatial inertia (exact, no acceleration feedback);
* C by recursive Newton-Euler with v_dot = 0; the force on body i is
    I_RB a + v x* I_RB v + M_A (a - c_dot) + v_r x* M_A v_r + X_h^T D(v_h) v_h - f_restoring,
  with the current c_i = [0, E_i V_c] seen by body i, v_r = v - c its relative twist
  (Kirchhoff's equations in the relative velocity: C_A(nu_r) nu_r of Fossen, (5.17)-(5.20)),
  c_dot = [0, -w x c_lin] its body-frame rate (the current is constant in n), v_h the
  relative twist in the body's hydrodynamic frame (drag (5.24)-(5.25)), and weight and
  buoyancy at each body's CG and CB. For one body this is exactly Fossen's
  M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D nu_r + g = tau, the
  core's :func:`hippojax.dynamics.accel`.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from hippojax.types import Array

from .. import _smallmat as sm
from .._integrators import integrate
from .._kinematics import quat_derivative, quat_normalize, rotation_matrix_from_quat, skew
from ._params import MultibodyParams
from ._spatial import crf_apply, crm_apply, from_fossen_matrix, motion_transform, rot_z, to_fossen

__all__ = [
    "body_transforms",
    "body_poses",
    "mass_matrix",
    "bias_forces",
    "forward_dynamics",
    "kinetic_energy",
    "end_effector_pose",
    "end_effector_twist",
    "end_effector_jacobian",
    "ee_kinematics",
    "derivative",
    "step",
    "rollout",
    "rk4_rolled",
    "inverse_dynamics",
    "qdot",
]

_S = (2,)  # hinge about body z: motion subspace e_wz (angular first)


def _joint_X(mp: MultibodyParams, qj: Array) -> list[Array]:
    """^iX_lambda(i) = Rz(q_i)-turned placement, (6, 6) each (built batched over the joints)."""
    if mp.n_joints == 0:
        return []
    X = jax.vmap(lambda R, p, t: motion_transform(R @ rot_z(t), p))(mp.R_tree, mp.p_tree, qj)
    return [X[i] for i in range(mp.n_joints)]


def body_transforms(mp: MultibodyParams, q: Array) -> tuple[Array, Array]:
    """World poses of every body.

    Args:
      q: (7+n,) generalised coordinates.

    Returns:
      R: (N, 3, 3) n_R_i.  p: (N, 3) body origins in n, m.
    """
    R0 = rotation_matrix_from_quat(q[3:7])
    Rs, ps = [R0], [q[:3]]
    for i in range(mp.n_joints):
        Rl = mp.R_tree[i] @ rot_z(q[7 + i])
        ps.append(ps[-1] + Rs[-1] @ mp.p_tree[i])
        Rs.append(Rs[-1] @ Rl)
    return jnp.stack(Rs), jnp.stack(ps)


def body_poses(mp: MultibodyParams, q: Array) -> Array:
    """(N, 4, 4) homogeneous world poses of the bodies (vehicle first)."""
    R, p = body_transforms(mp, q)
    N = R.shape[0]
    T = jnp.zeros((N, 4, 4), q.dtype).at[:, :3, :3].set(R).at[:, :3, 3].set(p)
    return T.at[:, 3, 3].set(jnp.ones(N, q.dtype))


def _velocities(mp: MultibodyParams, Xs: list[Array], v: Array) -> list[Array]:
    vb = [to_fossen(v[:6])]
    for i in range(mp.n_joints):
        vi = Xs[i] @ vb[-1]
        vb.append(vi.at[2].add(v[6 + i]))
    return vb


def mass_matrix(mp: MultibodyParams, q: Array) -> Array:
    """Joint-space mass matrix H(q) (CRBA), added mass included; Fossen order at the base.

    Args:
      q: (7+n,) generalised coordinates.

    Returns:
      (6+n, 6+n) symmetric positive definite, kg, kg m, kg m^2.
    """
    with jax.named_scope("multibody_crba"):
        n = mp.n_joints
        Xs = _joint_X(mp, q[7:])
        Ic = [mp.inertia_rb[i] + mp.added_mass[i] for i in range(n + 1)]
        for i in range(n, 0, -1):
            Ic[i - 1] = Ic[i - 1] + Xs[i - 1].T @ Ic[i] @ Xs[i - 1]
        # column i of H: the composite inertia's force F_i carried down the chain;
        # entry (j, i) for j < i is S_j^T F_i in body j, the base block is F_i in body 0.
        cols = []
        for i in range(1, n + 1):
            F = Ic[i][:, _S[0]]
            col = [None] * (n + 1)
            col[i] = F[_S[0]]
            j = i
            while j > 1:
                F = Xs[j - 1].T @ F
                j -= 1
                col[j] = F[_S[0]]
            F = Xs[0].T @ F
            cols.append((F, col))
        if n == 0:
            return from_fossen_matrix(Ic[0])
        B = jnp.stack([F for F, _ in cols], axis=1)  # (6, n)
        Hq = jnp.stack([jnp.stack([cols[max(i, j)][1][min(i, j) + 1] for j in range(n)]) for i in range(n)])
        H = jnp.block([[Ic[0], B], [B.T, Hq]])
        return from_fossen_matrix(H)


def _body_forces(mp: MultibodyParams, E: Array, vb: Array, ab: Array, current: Array | None) -> Array:
    """Every body's force at once (vmapped over the N bodies; angular first, body frame).

    E: (N, 3, 3) world-to-body rotations, vb, ab: (N, 6) twists and accelerations.
    Written for one body and batched: the graph holds one copy of the force model, not
    N, which is what keeps XLA's compile time down (the model is most of the RNEA).
    """
    dt = vb.dtype
    zeros3 = jnp.zeros(3, dt)

    def one(E_i, v_i, a_i, I_rb, M_A, X_h, D_l, D_q, W, B, r_g, r_b):
        f = I_rb @ a_i + crf_apply(v_i, I_rb @ v_i)
        if current is None:
            vr, cdot = v_i, jnp.zeros(6, dt)
        else:
            c_lin = E_i @ current
            vr = v_i - jnp.concatenate([zeros3, c_lin])
            cdot = jnp.concatenate([zeros3, -jnp.cross(v_i[:3], c_lin)])
        f = f + M_A @ (a_i - cdot) + crf_apply(vr, M_A @ vr)
        vh = X_h @ vr
        fh = D_l @ vh + (D_q * jnp.abs(vh)[None, :]) @ vh
        f = f + X_h.T @ fh
        e_z = E_i[:, 2]  # NED down in the body
        fg, fb = W * e_z, -B * e_z
        f_rest = jnp.concatenate([jnp.cross(r_g, fg) + jnp.cross(r_b, fb), fg + fb])
        return f - f_rest

    return jax.vmap(one)(E, vb, ab, mp.inertia_rb, mp.added_mass, mp.X_hydro, mp.D_lin, mp.D_quad,
                         mp.weight, mp.buoyancy, mp.r_g, mp.r_b)


def _rnea(mp: MultibodyParams, q: Array, v: Array, vdot: Array, current: Array | None) -> Array:
    """Inverse dynamics minus the external hydro/gravity forces: angular-first at the base.

    The force on body i is
      I_RB a + v x* I_RB v + M_A (a - c_dot) + v_r x* M_A v_r + X_h^T D(v_h) v_h - f_restoring
    (module docstring); the passes out and back along the chain are the usual RNEA.
    """
    n = mp.n_joints
    Xs = _joint_X(mp, q[7:])
    # world-to-body rotations from the chain's own transforms (no second FK pass)
    E = [rotation_matrix_from_quat(q[3:7]).T]
    for i in range(n):
        E.append(Xs[i][:3, :3] @ E[-1])
    vb = _velocities(mp, Xs, v)
    ab = [to_fossen(vdot[:6])]
    if n:
        # v_i x (e_z qd_i) and the joint acceleration e_z qdd_i, for every link at once
        Vl = jnp.stack(vb[1:])
        e_z = jnp.zeros(6, q.dtype).at[2].set(1.0)
        c = v[6:, None] * jax.vmap(crm_apply, in_axes=(0, None))(Vl, e_z) + vdot[6:, None] * e_z[None, :]
        for i in range(n):
            ab.append(Xs[i] @ ab[-1] + c[i])
    F = _body_forces(mp, jnp.stack(E), jnp.stack(vb), jnp.stack(ab), current)
    fs = [F[i] for i in range(n + 1)]
    tau_j = [None] * n
    for i in range(n, 0, -1):
        tau_j[i - 1] = fs[i][_S[0]]
        fs[i - 1] = fs[i - 1] + Xs[i - 1].T @ fs[i]
    return jnp.concatenate([fs[0]] + ([jnp.stack(tau_j)] if n else []))


def bias_forces(mp: MultibodyParams, q: Array, v: Array, current: Array | None = None) -> Array:
    """C(q, v): Coriolis/centripetal (rigid and added mass), drag, weight and buoyancy.

    Args:
      q: (7+n,) coordinates.  v: (6+n,) velocities (nu in Fossen order, joint rates).
      current: (3,) ocean current in n, m/s (constant, irrotational), or None.

    Returns:
      (6+n,) generalised force with H v_dot = tau - C; Fossen order at the base.
    """
    with jax.named_scope("multibody_rnea"):
        return to_fossen(_rnea(mp, q, v, jnp.zeros_like(v), current))


def inverse_dynamics(mp: MultibodyParams, q: Array, v: Array, vdot: Array, current: Array | None = None) -> Array:
    """tau = H v_dot + C: (6+n,) body wrench (Fossen order) and joint torques."""
    return to_fossen(_rnea(mp, q, v, vdot, current))


def forward_dynamics(
    mp: MultibodyParams, q: Array, v: Array, tau: Array, current: Array | None = None
) -> Array:
    """v_dot = H^{-1} (tau - C).

    Args:
      q: (7+n,) coordinates.  v: (6+n,) velocities.
      tau: (6+n,) [body wrench on the vehicle at its origin (Fossen order, N, N m); joint torques, N m].
      current: (3,) current in n, m/s, or None.

    Returns:
      (6+n,) [nu_dot (body-frame derivative, Fossen order); joint accelerations].
    """
    with jax.named_scope("multibody_forward_dynamics"):
        H = mass_matrix(mp, q)
        rhs = tau - bias_forces(mp, q, v, current)
        return sm.cho_solve(sm.cholesky(H), rhs[:, None])[:, 0]


def kinetic_energy(mp: MultibodyParams, q: Array, v: Array) -> Array:
    """T = v^T H v / 2, added mass included (the fluid's kinetic energy), J."""
    return 0.5 * v @ mass_matrix(mp, q) @ v


def end_effector_pose(mp: MultibodyParams, q: Array) -> Array:
    """(4, 4) world pose of the end-effector frame <n> (in the last link)."""
    R, p = body_transforms(mp, q)
    T = jnp.eye(4, dtype=q.dtype)
    return T.at[:3, :3].set(R[-1] @ mp.R_ee).at[:3, 3].set(p[-1] + R[-1] @ mp.p_ee)


def end_effector_twist(mp: MultibodyParams, q: Array, v: Array) -> Array:
    """(6,) [linear velocity of the end-effector point, angular velocity], both in n."""
    Xs = _joint_X(mp, q[7:])
    vb = _velocities(mp, Xs, v)
    R, _ = body_transforms(mp, q)
    w, u = vb[-1][:3], vb[-1][3:]
    return jnp.concatenate([R[-1] @ (u + jnp.cross(w, mp.p_ee)), R[-1] @ w])


def end_effector_jacobian(mp: MultibodyParams, q: Array) -> Array:
    """(6, 6+n) J with [p_dot_e; w_e] (in n) = J v: vehicle and arm together."""
    return jax.jacfwd(lambda v: end_effector_twist(mp, q, v))(jnp.zeros(mp.nv, q.dtype))


def ee_kinematics(mp: MultibodyParams, q: Array, v: Array | None = None) -> dict[str, Array]:
    """The end effector's kinematics from one FK pass (no autodiff), for callers that need several.

    Equal to round-off to :func:`end_effector_pose`, :func:`end_effector_jacobian` and
    :func:`end_effector_twist`; the Jacobian is the geometric one from the bodies' world frames:
    vehicle columns [R_0, -S(p_e - p_0) R_0; 0, R_0] (nu in Fossen order), joint i
    [z_i x (p_e - p_i); z_i] with z_i, p_i body i's z axis and origin in n.

    With ``v`` (6+n,) also the twist J v and J_dot v, the rate of the twist along the motion
    with v held (q_dot = qdot(q, v)): the end-effector point's and frame's acceleration at
    v_dot = 0, by the recursion over the chain in n (alpha_0 = 0, a_0 = w_0 x v_0 since nu is
    held in the body frame; alpha_k += (w_k x z_k) qd_k, a_k += alpha_{k-1} x d_k +
    w_{k-1} x (w_{k-1} x d_k) with d_k = p_k - p_{k-1}).

    Returns:
      dict with R (N, 3, 3), p (N, 3) the bodies' world frames, T (4, 4) the end-effector pose,
      J (6, 6+n); with v also twist (6,) and Jdot_v (6,).
    """
    R, p = body_transforms(mp, q)
    R_e = R[-1] @ mp.R_ee
    p_e = p[-1] + R[-1] @ mp.p_ee
    T = jnp.eye(4, dtype=q.dtype).at[:3, :3].set(R_e).at[:3, 3].set(p_e)
    R0 = R[0]
    z3 = jnp.zeros((3, 3), q.dtype)
    J_veh = jnp.block([[R0, -skew(p_e - p[0]) @ R0], [z3, R0]])
    out = dict(R=R, p=p, T=T)
    if mp.n_joints:
        z = R[1:, :, 2]  # (n, 3) joint axes in n
        J_arm = jnp.concatenate([jnp.cross(z, p_e[None, :] - p[1:]).T, z.T], axis=0)
        out["J"] = jnp.concatenate([J_veh, J_arm], axis=1)
    else:
        out["J"] = J_veh
    if v is None:
        return out
    out["twist"] = out["J"] @ v
    w = R0 @ v[3:6]
    lin = R0 @ v[:3]
    alpha = jnp.zeros(3, q.dtype)
    acc = jnp.cross(w, lin)
    for k in range(mp.n_joints):
        d = p[k + 1] - p[k]
        acc = acc + jnp.cross(alpha, d) + jnp.cross(w, jnp.cross(w, d))
        zk = R[k + 1][:, 2]
        w = w + zk * v[6 + k]
        alpha = alpha + jnp.cross(w, zk) * v[6 + k]
    d = p_e - p[-1]
    acc = acc + jnp.cross(alpha, d) + jnp.cross(w, jnp.cross(w, d))
    out["Jdot_v"] = jnp.concatenate([acc, alpha])
    return out


def qdot(mp: MultibodyParams, q: Array, v: Array) -> Array:
    """Coordinate rates (7+n,) from velocities (6+n,)."""
    R = rotation_matrix_from_quat(q[3:7])
    return jnp.concatenate([R @ v[:3], quat_derivative(q[3:7], v[3:6]), v[6:]])


def derivative(mp: MultibodyParams, x: Array, tau: Array, current: Array | None = None) -> Array:
    """x_dot of x = [q (7+n), v (6+n)]: (13+2n,) -> (13+2n,)."""
    nq = mp.nq
    q, v = x[:nq], x[nq:]
    return jnp.concatenate([qdot(mp, q, v), forward_dynamics(mp, q, v, tau, current)])


_RK4_A = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def rk4_rolled(f, x: Array, dt: Array) -> Array:
    """Classical RK4 with its four stages in a ``lax.scan``: the same arithmetic as
    ``integrate(..., "rk4")`` but the vector field is compiled once, not four times
    (the multibody field is large; XLA's CPU compile time was the bottleneck)."""
    coeffs = jnp.asarray([_RK4_A, _RK4_B], x.dtype).T  # (4, 2)

    def stage(carry, ab):
        acc, k = carry
        k = f(x + (ab[0] * dt) * k)
        return (acc + (ab[1] * dt) * k, k), None

    (x1, _), _ = jax.lax.scan(stage, (x, jnp.zeros_like(x)), coeffs)
    return x1


def step(
    mp: MultibodyParams, x: Array, tau: Array, dt: Array | float, method: str = "rk4", current: Array | None = None
) -> Array:
    """One integrator step of x = [q, v] (input held); the quaternion is renormalised.

    ``method``: "rk4" (stages rolled, :func:`rk4_rolled`), or any of the core's
    integrators ("euler", "semi_implicit_euler", "dopri5", "rk4_unrolled").
    """
    with jax.named_scope(f"multibody_step_{method}"):
        f = lambda s: derivative(mp, s, tau, current)
        dt = jnp.asarray(dt, x.dtype)
        if method == "rk4":
            x1 = rk4_rolled(f, x, dt)
        else:
            x1 = integrate(f, x, dt, "rk4" if method == "rk4_unrolled" else method, split=mp.nq)
        return x1.at[3:7].set(quat_normalize(x1[3:7]))


@partial(jax.jit, static_argnames=("method",))
def _rollout(mp, x0, taus, dt, current, method):
    def body(x, tau):
        x1 = step(mp, x, tau, dt, method, current)
        return x1, x1

    _, xs = jax.lax.scan(body, x0, taus)
    return jnp.concatenate([x0[None], xs], axis=0)


def rollout(
    mp: MultibodyParams,
    x0: Array,
    taus: Array,
    dt: Array | float,
    method: str = "rk4",
    current: Array | None = None,
) -> Array:
    """T steps with ``lax.scan``. x0: (13+2n,), taus: (T, 6+n) -> (T+1, 13+2n)."""
    x0 = jnp.asarray(x0)
    if x0.shape != (mp.nq + mp.nv,):
        raise ValueError(f"x0 must have shape ({mp.nq + mp.nv},), got {x0.shape}")
    taus = jnp.asarray(taus, x0.dtype)
    if taus.ndim != 2 or taus.shape[1] != mp.nv:
        raise ValueError(f"taus must have shape (T, {mp.nv}), got {taus.shape}")
    return _rollout(mp, x0, taus, jnp.asarray(dt, x0.dtype), current, method)
