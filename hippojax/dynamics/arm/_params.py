"""Arm parameters: the DH table 5.1 of the thesis, joint limits, link bodies.

The table (standard Denavit-Hartenberg, A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)):

    link  a   alpha   d    theta
    1     0   pi/2    d1   q1
    2     0   pi/2    0    q2 + pi/2
    3     0  -pi/2    d3   q3
    4     0   pi/2    0    q4 + pi/2
    5     0  -pi/2    d5   q5
    6     0   pi/2    0    q6
    7     0   0       d7   q7

Frame <0> is fixed to the vehicle; ``b_p_0``/``b_R_0`` place it in the body frame b.
Each link i is a body whose frame is the DH frame i-1 turned by joint i (its z axis is
joint i's axis); its cylinder runs along that z axis from 0 to d_i (or, for the
zero-length wrist/shoulder links, a short housing centred on the joint).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array, check_leaves, pytree_dataclass

__all__ = ["ArmParams", "DH_ALPHA", "DH_THETA_OFFSET", "WATER_DENSITY"]

DH_ALPHA = (np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, 0.0)
DH_THETA_OFFSET = (0.0, np.pi / 2, 0.0, np.pi / 2, 0.0, 0.0, 0.0)
# assumed: sea water, 1025 kg/m^3 (the thesis's rho_a is not given a value).
WATER_DENSITY = 1025.0

# Assumed arm for FeelHippo (hull L = 0.35 m, R = 0.105 m): a reach of about 0.40 m,
# comparable to the hull, so the gripper can work in front of and below the nose
# (Fig. 5.6) without the arm outweighing the 25 kg vehicle.
_DEFAULT_D = (
    0.05,  # d1, assumed: shoulder housing below the hull, m
    0.0,
    0.15,  # d3, assumed: upper arm, m
    0.0,
    0.15,  # d5, assumed: forearm, m
    0.0,
    0.06,  # d7, assumed: wrist centre to gripper tip, m
)
# assumed: aluminium tubes of 20 mm radius; a zero-length link is a 40 mm long joint housing.
_DEFAULT_RADIUS = 0.02
_HOUSING_LENGTH = 0.04
# assumed: each link about 1.3 x the density of water (tube + servo), so the arm is
# slightly heavy in water, as small electric arms are.
_LINK_DENSITY = 1.3 * WATER_DENSITY
# assumed: +-170 degrees, the range of typical small servo joints.
_DEFAULT_LIMIT = np.deg2rad(170.0)


@pytree_dataclass
class ArmParams:
    """A serial revolute arm in DH form with cylindrical links (SI units).

    Fields (jax arrays; n joints):
      a, alpha, d, theta_offset: (n,) DH parameters, m and rad (table 5.1).
      q_min, q_max: (n,) joint limits, rad.
      b_p_0: (3,) origin of DH frame <0> in the vehicle body frame b, m.
      b_R_0: (3, 3) orientation of frame <0> in b.
      link_mass: (n,) kg.  link_radius: (n,) m.  link_length: (n,) cylinder length, m.
      link_center: (n,) cylinder centre along its body z axis, m.
    """

    a: Array
    alpha: Array
    d: Array
    theta_offset: Array
    q_min: Array
    q_max: Array
    b_p_0: Array
    b_R_0: Array
    link_mass: Array
    link_radius: Array
    link_length: Array
    link_center: Array

    @property
    def n(self) -> int:
        return self.a.shape[0]

    @classmethod
    def thesis(
        cls,
        d1: Any = _DEFAULT_D[0],
        d3: Any = _DEFAULT_D[2],
        d5: Any = _DEFAULT_D[4],
        d7: Any = _DEFAULT_D[6],
        *,
        b_p_0: Any = (0.0, 0.0, 0.0),
        b_R_0: Any = None,
        radius: Any = _DEFAULT_RADIUS,
        link_density: Any = _LINK_DENSITY,
        q_limit: Any = _DEFAULT_LIMIT,
        dtype: Any = None,
    ) -> ArmParams:
        """The 7-DOF arm of table 5.1 with d1, d3, d5, d7 as parameters (assumed defaults)."""
        dtype = dtype or jnp.result_type(float)
        for name, value in (("d1", d1), ("d3", d3), ("d5", d5), ("d7", d7)):
            v = jnp.asarray(value)
            if not isinstance(v, jax.core.Tracer) and not float(v) > 0:
                raise ValueError(f"ArmParams.thesis: {name} must be > 0 m (a link length), got {float(v)!r}")
        d = jnp.stack([jnp.asarray(x, dtype) for x in (d1, 0.0, d3, 0.0, d5, 0.0, d7)])
        n = 7
        r = jnp.broadcast_to(jnp.asarray(radius, dtype), (n,))
        housing = jnp.asarray(_HOUSING_LENGTH, dtype)
        length = jnp.where(d > 0, d, housing)
        center = jnp.where(d > 0, d / 2, jnp.zeros_like(d))
        mass = jnp.asarray(link_density, dtype) * jnp.pi * r**2 * length
        lim = jnp.broadcast_to(jnp.asarray(q_limit, dtype), (n,))
        R0 = jnp.eye(3, dtype=dtype) if b_R_0 is None else jnp.asarray(b_R_0, dtype)
        return cls.create(
            a=jnp.zeros(n, dtype), alpha=jnp.asarray(DH_ALPHA, dtype), d=d,
            theta_offset=jnp.asarray(DH_THETA_OFFSET, dtype), q_min=-lim, q_max=lim,
            b_p_0=jnp.asarray(b_p_0, dtype), b_R_0=R0, link_mass=mass, link_radius=r,
            link_length=length, link_center=center,
        )

    @classmethod
    def create(cls, **fields: Any) -> ArmParams:
        """Validated constructor: shapes, finiteness, q_min < q_max, positive masses."""
        arrs = {k: jnp.asarray(v) for k, v in fields.items()}
        n = arrs["a"].shape[0] if arrs["a"].ndim == 1 else -1
        shapes = {k: (n,) for k in ("a", "alpha", "d", "theta_offset", "q_min", "q_max", "link_mass",
                                    "link_radius", "link_length", "link_center")}
        shapes.update(b_p_0=(3,), b_R_0=(3, 3))
        for k, shape in shapes.items():
            if arrs[k].shape != shape:
                raise ValueError(f"ArmParams.{k} must have shape {shape}, got {arrs[k].shape}")
        concrete = not any(isinstance(x, jax.core.Tracer) for x in arrs.values())
        if concrete:
            for k, v in arrs.items():
                if not bool(jnp.all(jnp.isfinite(v))):
                    raise ValueError(f"ArmParams.{k} must be finite, got {np.asarray(v)!r}")
            if bool(jnp.any(arrs["q_max"] <= arrs["q_min"])):
                raise ValueError(f"ArmParams.q_max must exceed q_min: {np.asarray(arrs['q_max'])!r} "
                                 f"vs {np.asarray(arrs['q_min'])!r}")
            for k in ("link_mass", "link_radius", "link_length"):
                if bool(jnp.any(arrs[k] <= 0)):
                    raise ValueError(f"ArmParams.{k} must be > 0, got {np.asarray(arrs[k])!r}")
            R = np.asarray(arrs["b_R_0"])
            if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-9 or np.linalg.det(R) < 0:
                raise ValueError(f"ArmParams.b_R_0 must be a rotation matrix, got {R!r}")
        out = cls(**arrs)
        check_leaves(out)
        return out

    def link_inertia(self) -> tuple[Array, Array]:
        """Centres of mass and inertia tensors of the solid cylindrical links.

        Returns:
          com: (n, 3) in each link's body frame, m.  inertia: (n, 3, 3) about the CoM, kg m^2.
        """
        m, r, L = self.link_mass, self.link_radius, self.link_length
        zeros = jnp.zeros_like(m)
        com = jnp.stack([zeros, zeros, self.link_center], axis=1)
        i_t = m * (3 * r**2 + L**2) / 12  # about a transverse axis through the centre
        i_a = m * r**2 / 2  # about the cylinder axis (body z)
        inertia = jax.vmap(jnp.diag)(jnp.stack([i_t, i_t, i_a], axis=1))
        return com, inertia

    def astype(self, dtype: Any) -> ArmParams:
        """The same arm with every leaf cast to ``dtype``."""
        return jax.tree.map(lambda x: jnp.asarray(x, dtype), self)
