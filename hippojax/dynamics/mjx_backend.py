"""MJX (``mujoco-mjx``) as a second backend for I-AUV rollouts (issue 3, thesis ch. 5).

MJX integrates the rigid multibody of the generated MJCF (:func:`._mjcf.iauv_mjcf`);
hippojax's hydrodynamics enter through ``qfrc_applied`` every step. MuJoCo's body
inertia is a rigid body's (scalar mass, 3x3 rotational inertia), so the anisotropic
added mass cannot all live in it. What we do with it:

* **fold**: per body, the rigid-body-form part of the added mass goes into the MJCF
  inertia: the whole rotational block about the body's hydrodynamic centre (MuJoCo's
  ``fullinertia`` is a full 3x3) and the isotropic translational part
  ``lambda_min(M_A,lin) I`` at that centre. That part is then exact (implicit in
  MuJoCo's own mass matrix).
* **the rest by acceleration feedback**: the remaining added mass (the anisotropic
  translational part, and any linear-angular coupling) times the *previous step's*
  acceleration, with drag, buoyancy, weight, the current and the added-mass
  Coriolis terms, all from hippojax's RNEA (:func:`..multibody.inverse_dynamics`)::

      qfrc_applied = tau - ID_hydro(q, v, a_prev),   ID_hydro = ID_hippojax - ID_mjcf

  where ``ID_hydro`` is the inverse dynamics of a "difference" model: the hippojax
  parameters with the rigid inertia replaced by minus the fold (the RNEA is linear in
  the inertias). MuJoCo's gravity is off; weight and buoyancy come from hippojax (the
  folded added mass has no weight). If ``a_prev`` were the current acceleration this
  would be exactly hippojax's equation of motion.

The lag makes it a fixed-point iteration across steps, ``a_k = -H'^-1 H_rem a_{k-1} + ...``:
stable only while the spectral radius of ``H'^-1 H_rem`` (H' the MJCF mass matrix, H_rem
the unfolded added mass) is below one, and it damps slowly near one. This is the
acceleration feedback DESIGN.md warns about; :func:`feedback_radius` measures it (the
built-in I-AUV: see the tests and the benchmark note). MuJoCo's RK4 also holds
``qfrc_applied`` over the step's four stages, while hippojax re-evaluates the forces at
each stage. Both differences are first order in the time step: the two backends agree to
O(dt), not to round-off (tests/multibody/test_mjx_backend.py).

Contact (``MjxIAUV.create(..., contact=True, seabed_depth=z)``): the MJCF gets a seabed plane
at NED depth z and collision geoms on the hull, links and gripper (:func:`._mjcf.iauv_mjcf`
documents the geoms, the filtering and the assumed friction and solref). The contact forces
are MuJoCo's (soft constraints, solved inside ``mjx.step``); hippojax's hydrodynamics still
enter through ``qfrc_applied`` with the lagged acceleration, which now includes the contact
accelerations. :func:`hydro_qfrc` is that force for one state, so the same forces can drive
the MuJoCo C engine (``mj_step``) on the same MJCF (:func:`system_mjcf`) as an oracle for
the contact path (tests/multibody/test_mjx_backend.py). Measured there (float64, Euler,
dt = 4 ms): a 3 % heavy I-AUV settles on the seabed with ~2e-5 m penetration, and after 2 s MJX
and the C engine agree to ~1e-9 m in height and ~5e-9 in the attitude quaternion (not
round-off: the two contact pipelines differ; both solvers converge on the same resting
contacts). On a 2-core CPU the contact ``mjx.step`` compiles in ~1.5 min and runs at
0.1-0.3 s a step, so that comparison is a slow test; the C-engine tests are the fast path.

``mujoco`` and ``mujoco.mjx`` are imported inside the functions, so ``import hippojax``
stays light.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array, pytree_dataclass

from ._kinematics import rotation_matrix_from_quat
from .multibody._dynamics import forward_dynamics, inverse_dynamics, mass_matrix
from .multibody._params import MultibodyParams

__all__ = ["MjxIAUV", "fold_added_mass", "feedback_radius", "mjx_init", "mjx_step", "mjx_rollout", "rollout",
           "system_mjcf", "hydro_qfrc", "accel_from_mujoco"]


def fold_added_mass(mp: MultibodyParams) -> Array:
    """The rigid-body-form part of each body's added mass: (N, 6, 6), angular first,
    about the body origin. In the hydrodynamic frame (centre c_h) it is
    blockdiag(M_h,ang, lambda_min(M_h,lin) I3), i.e. a rigid body of mass lambda_min at c_h
    with rotational inertia M_h,ang about it."""

    def one(M_A, X_h):
        Xi = jnp.linalg.inv(X_h)
        M_h = Xi.T @ M_A @ Xi
        m_a = jnp.min(jnp.linalg.eigvalsh(M_h[3:, 3:]))
        F_h = jnp.zeros_like(M_h).at[:3, :3].set(M_h[:3, :3]).at[3:, 3:].set(m_a * jnp.eye(3, dtype=M_h.dtype))
        return X_h.T @ F_h @ X_h

    return jax.vmap(one)(mp.added_mass, mp.X_hydro)


@pytree_dataclass
class MjxIAUV:
    """The I-AUV on MJX: ``model`` (mjx.Model of the MJCF with the fold, no gravity),
    ``full`` (hippojax's model of the same I-AUV) and ``fold`` ((N, 6, 6) the added mass
    put into the MJCF inertias)."""

    model: Any
    full: MultibodyParams
    fold: Array

    @property
    def hydro(self) -> MultibodyParams:
        """The difference model: its inverse dynamics are hippojax's minus the MJCF's."""
        return self.full.replace(inertia_rb=-self.fold)

    @classmethod
    def create(cls, mp: MultibodyParams, vehicle: Any, arm: Any, dt: float, *, fold: bool = True,
               integrator: str = "RK4", contact: bool = False, seabed_depth: float = 10.0) -> MjxIAUV:
        """Builds the MJX model of ``mp`` (built from ``vehicle`` and ``arm``).

        Args:
          dt: MuJoCo's timestep, s.  fold: put the rigid-form added mass into the MJCF
            inertias (False: every bit of added mass by acceleration feedback).
          integrator: MuJoCo's (RK4, Euler, implicitfast).
          contact: add the seabed at NED z = ``seabed_depth`` (m) and the collision geoms
            (module doc); False (default) is the contact-free model.
        """
        import mujoco
        from mujoco import mjx

        xml = system_mjcf(mp, vehicle, arm, dt, fold=fold, integrator=integrator, contact=contact,
                          seabed_depth=seabed_depth)
        F = fold_added_mass(mp) if fold else jnp.zeros_like(mp.added_mass)
        model = mujoco.MjModel.from_xml_string(xml)
        return cls(model=mjx.put_model(model), full=mp, fold=F.astype(mp.inertia_rb.dtype))


def system_mjcf(mp: MultibodyParams, vehicle: Any, arm: Any, dt: float, *, fold: bool = True,
                integrator: str = "RK4", contact: bool = False, seabed_depth: float = 10.0) -> str:
    """The MJCF that :meth:`MjxIAUV.create` compiles (same arguments): MuJoCo's gravity off,
    the rigid inertias plus the fold. Load it with ``mujoco.MjModel.from_xml_string`` to run
    the same system on the C engine (with :func:`hydro_qfrc` as ``qfrc_applied``)."""
    from ._mjcf import iauv_mjcf

    F = fold_added_mass(mp) if fold else jnp.zeros_like(mp.added_mass)
    inertias = np.asarray(mp.inertia_rb + F, np.float64)
    return iauv_mjcf(vehicle, arm, g=0.0, timestep=float(dt), body_inertias=inertias, integrator=integrator,
                     contact=contact, seabed_depth=seabed_depth)


def feedback_radius(mp: MultibodyParams, q: Array, fold: bool = True) -> Array:
    """Spectral radius of H'^-1 H_rem at q: the per-step gain of the added-mass lag.

    Below 1 the feedback converges (errors shrink by this factor a step); at or above 1
    the MJX rollout diverges however small the time step.
    """
    F = fold_added_mass(mp) if fold else jnp.zeros_like(mp.added_mass)
    rigid = mp.replace(inertia_rb=mp.inertia_rb + F, added_mass=jnp.zeros_like(mp.added_mass))
    rem = mp.replace(inertia_rb=jnp.zeros_like(mp.inertia_rb), added_mass=mp.added_mass - F)
    H1, Hr = mass_matrix(rigid, q), mass_matrix(rem, q)
    return jnp.max(jnp.abs(jnp.linalg.eigvals(jnp.linalg.solve(H1, Hr))))


def _to_mujoco(q: Array, v: Array) -> tuple[Array, Array]:
    R = rotation_matrix_from_quat(q[3:7])
    return R, jnp.concatenate([R @ v[:3], v[3:]])


def accel_from_mujoco(R: Array, v: Array, qacc: Array) -> Array:
    """MuJoCo's qacc (world-frame linear) -> hippojax's [nu_dot (body frame); q_ddot].

    R: (3, 3) n_R_b.  v: (13,) hippojax velocities [nu, q_dot].  qacc: (13,) MuJoCo's."""
    return jnp.concatenate([R.T @ qacc[:3] - jnp.cross(v[3:6], v[:3]), qacc[3:]])


def hydro_qfrc(system: MjxIAUV, qpos: Array, qvel: Array, a_prev: Array, tau: Array,
               current: Array | None = None) -> tuple[Array, Array, Array]:
    """The generalized force to apply in MuJoCo (``qfrc_applied``) at one state.

    Args:
      qpos: (14,) MuJoCo's qpos (= hippojax's q).  qvel: (13,) MuJoCo's qvel (world-frame
        linear velocity of the vehicle).  a_prev: (13,) last step's acceleration, hippojax layout.
      tau: (13,) [body wrench (N, N m); joint torques (N m)].  current: (3,) in n, m/s, or None.

    Returns:
      (qfrc (13,) in MuJoCo's layout, n_R_b (3, 3), v (13,) hippojax velocities).
    """
    dt = a_prev.dtype
    q = qpos.astype(dt)
    R = rotation_matrix_from_quat(q[3:7])
    v = jnp.concatenate([R.T @ qvel[:3].astype(dt), qvel[3:].astype(dt)])
    with jax.named_scope("mjx_hydro_forces"):
        f = tau - inverse_dynamics(system.hydro, q, v, a_prev, current)
        qfrc = jnp.concatenate([R @ f[:3], f[3:]])
    return qfrc, R, v


def mjx_init(system: MjxIAUV, x0: Array, tau0: Array, current: Array | None = None) -> tuple[Any, Array]:
    """(mjx.Data at x0, the first lagged acceleration: hippojax's exact one at x0).

    x0: (27,) hippojax state [q (14), v (13)]; tau0: (13,) the first input."""
    from mujoco import mjx

    nq = system.full.nq
    q0, v0 = x0[:nq], x0[nq:]
    _, qvel0 = _to_mujoco(q0, v0)
    d0 = mjx.make_data(system.model)
    d0 = d0.replace(qpos=q0.astype(d0.qpos.dtype), qvel=qvel0.astype(d0.qvel.dtype))
    return d0, forward_dynamics(system.full, q0, v0, tau0, current)


def mjx_step(system: MjxIAUV, d: Any, a_prev: Array, tau: Array, current: Array | None = None,
             ) -> tuple[Any, Array, Array]:
    """One MJX step with the hydrodynamic forces of the lagged acceleration applied.

    Args:
      d: mjx.Data.  a_prev: (13,) last step's acceleration, hippojax layout.
      tau: (13,) [body wrench (N, N m); joint torques (N m)].

    Returns:
      (next mjx.Data, this step's acceleration (13,), the next state (27,) in hippojax's layout).
    """
    from mujoco import mjx

    dt = a_prev.dtype
    qfrc, R, v = hydro_qfrc(system, d.qpos, d.qvel, a_prev, tau, current)
    d1 = mjx.step(system.model, d.replace(qfrc_applied=qfrc.astype(d.qfrc_applied.dtype)))
    a = accel_from_mujoco(R, v, d1.qacc.astype(dt))
    q1 = d1.qpos.astype(dt)
    R1 = rotation_matrix_from_quat(q1[3:7])
    x1 = jnp.concatenate([q1, R1.T @ d1.qvel[:3].astype(dt), d1.qvel[3:].astype(dt)])
    return d1, a, x1


def mjx_rollout(system: MjxIAUV, x0: Array, taus: Array, current: Array | None = None) -> Array:
    """T MJX steps with hippojax's hydrodynamics applied (one I-AUV; vmap for a batch).

    Args:
      x0: (27,) hippojax state [q (14), v (13)] (v: body twist in Fossen order, joint rates).
      taus: (T, 13) [body wrench on the vehicle (N, N m), joint torques (N m)], held per step.
      current: (3,) ocean current in n, m/s, or None.

    Returns:
      (T+1, 27) states in hippojax's layout (directly comparable with its ``rollout``).
    """
    def body(carry, tau):
        d, a_prev = carry
        d1, a, x1 = mjx_step(system, d, a_prev, tau, current)
        return (d1, a), x1

    _, xs = jax.lax.scan(body, mjx_init(system, x0, taus[0], current), taus)
    return jnp.concatenate([x0[None], xs], axis=0)


def rollout(robot: Any, x0: Array, taus: Array, dt: float, *, backend: str = "hippojax",
            current: Array | None = None, system: MjxIAUV | None = None) -> Array:
    """An I-AUV rollout on either backend; the same state layout in and out.

    Args:
      robot: anything with ``multibody``, ``vehicle`` and ``arm`` (an ``IAUV``).
      x0: (27,) [q, v].  taus: (T, 13) inputs held per step.  dt: step, s.
      backend: "hippojax" (exact added mass, rk4) or "mjx" (MuJoCo RK4, hydrodynamics
        through qfrc_applied, added mass folded + fed back; see the module docstring).
      system: a prebuilt :class:`MjxIAUV` (its timestep must be ``dt``), or None to build one.

    Returns:
      (T+1, 27).
    """
    from .multibody._dynamics import rollout as hj_rollout

    x0 = jnp.asarray(x0)
    taus = jnp.asarray(taus, x0.dtype)
    if backend == "hippojax":
        return hj_rollout(robot.multibody, x0, taus, dt, "rk4", current)
    if backend != "mjx":
        raise ValueError(f"backend must be 'hippojax' or 'mjx', got {backend!r}")
    if system is None:
        system = MjxIAUV.create(robot.multibody, robot.vehicle, robot.arm, dt)
    return jax.jit(mjx_rollout)(system, x0, taus, current)
