"""Multibody parameters: a floating base (the vehicle) plus a serial revolute chain.

Bodies: 0 is the vehicle (free-floating, 6 DOF), 1..n the arm's links (one hinge each,
about the body's z axis). Everything per body is stored in that body's own frame,
angular first (``_spatial``): the rigid spatial inertia, the added mass as a 6x6
spatial matrix about the body origin (it sits inside the body's inertia in the mass
matrix: exact, no acceleration feedback), and the hydrodynamic frame in which drag
acts. Static: the number of joints. Everything else is a leaf, so values can change
(sweeps, gradients, switching hydrodynamics off) without recompiling.

Link hydrodynamics (thesis §5.1.2.1), in each link's hydrodynamic frame at its centre,
x along the cylinder axis (the thesis's convention):
  added mass, strip theory (5.23): X_u = 0.1 m_d, Y_v = Z_w = m_d, K_p = 0,
  M_q = N_r = m_d L^2 / 12, with m_d = pi rho R^2 L (stored positive);
  quadratic drag from the coefficients of (5.24)-(5.25):
  D_quad = 1/2 rho diag(C_Dx A_f, C_Dy D L, C_Dz D L, C_Mx A_f D^3, C_My D L^4, C_Mz D L^4);
  buoyancy rho g pi R^2 L at the centre.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from hippojax.types import Array, check_leaves, pytree_dataclass

from ..arm._kinematics import link_tree
from ..arm._params import WATER_DENSITY, ArmParams
from ._spatial import from_fossen_matrix, motion_transform, spatial_inertia

__all__ = ["MultibodyParams", "LinkDrag", "strip_added_mass", "cylinder_drag"]

# assumed drag coefficients of a link cylinder (L/D ~ 4, Re ~ 1e4 at 0.1 m/s):
_CDX = 0.9  # end-on short cylinder, Hoerner's Fluid-Dynamic Drag: 0.8-1.0
_CDY = 1.2  # cross-flow circular cylinder, subcritical Reynolds number
# rotation about a transverse axis through the centre: integrating the cross-flow drag
# C_Dy over the length gives a moment 1/2 rho C_Dy D L^4 w^2 / 32, so C_My = C_Dy / 32.
_CMY = _CDY / 32.0
# roll about the cylinder axis is skin friction only: small, assumed 0.01.
_CMX = 0.01


@pytree_dataclass
class LinkDrag:
    """Drag coefficients of (5.24)-(5.25) for the arm's cylindrical links (all assumed)."""

    C_D: Array  # (3,) [C_Dx, C_Dy, C_Dz]
    C_M: Array  # (3,) [C_Mx, C_My, C_Mz]

    @classmethod
    def default(cls, dtype: Any = None) -> LinkDrag:
        dtype = dtype or jnp.result_type(float)
        return cls(jnp.asarray([_CDX, _CDY, _CDY], dtype), jnp.asarray([_CMX, _CMY, _CMY], dtype))


def strip_added_mass(radius: Array, length: Array, rho: Array) -> Array:
    """(5.23) for a slender cylinder, x along its axis: (6, 6) Fossen order, positive."""
    md = jnp.pi * rho * radius**2 * length
    zero = jnp.zeros_like(md)
    return jnp.diag(jnp.stack([0.1 * md, md, md, zero, md * length**2 / 12, md * length**2 / 12]))


def cylinder_drag(radius: Array, length: Array, rho: Array, drag: LinkDrag) -> Array:
    """D_quad of (5.24)-(5.25) for a cylinder, x along its axis: (6, 6) Fossen order."""
    D = 2 * radius
    A_f = jnp.pi * radius**2
    coef = jnp.stack([
        drag.C_D[0] * A_f, drag.C_D[1] * D * length, drag.C_D[2] * D * length,
        drag.C_M[0] * A_f * D**3, drag.C_M[1] * D * length**4, drag.C_M[2] * D * length**4,
    ])
    return jnp.diag(0.5 * rho * coef)


@pytree_dataclass
class MultibodyParams:
    """Vehicle + arm in reduced coordinates (N = n + 1 bodies; angular-first inside).

    Fields (jax arrays):
      X_tree: (n, 6, 6) parent-to-link motion transforms at q = 0.
      R_tree: (n, 3, 3), p_tree: (n, 3): the same placements (parent_R_child, origin).
      R_ee: (3, 3), p_ee: (3,): the end-effector frame in the last link (or the body).
      inertia_rb: (N, 6, 6) rigid spatial inertias about each body origin.
      added_mass: (N, 6, 6) spatial added mass about each body origin (positive).
      X_hydro: (N, 6, 6) body-to-hydrodynamic-frame motion transforms.
      D_lin, D_quad: (N, 6, 6) damping in the hydrodynamic frame, angular first;
        the force is -(D_lin + D_quad diag|v_h|) v_h with v_h the relative twist there.
      weight, buoyancy: (N,) N.  r_g, r_b: (N, 3) CG and CB in each body frame, m.
    """

    X_tree: Array
    R_tree: Array
    p_tree: Array
    R_ee: Array
    p_ee: Array
    inertia_rb: Array
    added_mass: Array
    X_hydro: Array
    D_lin: Array
    D_quad: Array
    weight: Array
    buoyancy: Array
    r_g: Array
    r_b: Array

    @property
    def n_joints(self) -> int:
        return self.X_tree.shape[0]

    @property
    def nv(self) -> int:
        return 6 + self.n_joints

    @property
    def nq(self) -> int:
        return 7 + self.n_joints

    @classmethod
    def from_vehicle_arm(
        cls,
        vehicle: Any,
        arm: ArmParams | None = None,
        *,
        rho: Any = WATER_DENSITY,
        link_drag: LinkDrag | None = None,
        added_mass: bool = True,
        fluid: bool = True,
        gravity: bool = True,
    ) -> MultibodyParams:
        """Builds the I-AUV from a ``VehicleParams`` and an ``ArmParams`` (None: the vehicle alone).

        Args:
          vehicle: rigid body (mass, r_g, inertia), M_A, D_lin, D_quad, weight, buoyancy, r_b.
          rho: water density for the links' added mass, drag and buoyancy, kg/m^3.
          added_mass: False zeroes every body's added mass (MuJoCo comparisons).
          fluid: False zeroes drag and buoyancy.
          gravity: False zeroes the weights (and, with it, buoyancy: both scale with g).
        The flags only change values, never the trace.
        """
        dt = vehicle.mass.dtype
        # only the leaves go into the jitted build: the vehicle's static fields (name,
        # controlled DOFs, thrusters) and the flags would each key a fresh compile
        leaves = _VehicleLeaves(*(getattr(vehicle, k) for k in _VehicleLeaves._fields))
        out = _build(leaves, arm, jnp.asarray(rho, dt), link_drag or LinkDrag.default(dt))
        zero = lambda *names: {k: jnp.zeros_like(getattr(out, k)) for k in names}
        if not added_mass:
            out = out.replace(**zero("added_mass"))
        if not fluid:
            out = out.replace(**zero("D_lin", "D_quad", "buoyancy"))
        if not gravity:
            out = out.replace(**zero("weight", "buoyancy"))
        check_leaves(out)
        return out

    def replace(self, **changes: Any) -> MultibodyParams:
        """Functional update of leaf fields."""
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__}
        fields.update(changes)
        return type(self)(**fields)

    def astype(self, dtype: Any) -> MultibodyParams:
        """Every leaf cast to ``dtype`` (e.g. float32 for batched runs)."""
        return jax.tree.map(lambda x: jnp.asarray(x, dtype), self)


class _VehicleLeaves(NamedTuple):
    mass: Array
    M_RB: Array
    M_A: Array
    D_lin: Array
    D_quad: Array
    weight: Array
    buoyancy: Array
    r_g: Array
    r_b: Array


# jitted: built eagerly, the ~300 small ops cost seconds of dispatch on a CPU
@jax.jit
def _build(vehicle, arm, rho, drag):
    dt = vehicle.mass.dtype
    g = vehicle.weight / vehicle.mass
    I6 = jnp.eye(6, dtype=dt)
    inert = [from_fossen_matrix(vehicle.M_RB)]
    madd = [from_fossen_matrix(vehicle.M_A)]
    Xh = [I6]
    Dl = [from_fossen_matrix(vehicle.D_lin)]
    Dq = [from_fossen_matrix(vehicle.D_quad)]
    weight = [vehicle.weight]
    buoy = [vehicle.buoyancy]
    r_g, r_b = [vehicle.r_g], [vehicle.r_b]
    if arm is None:
        X_tree = jnp.zeros((0, 6, 6), dt)
        R_tree, p_tree = jnp.zeros((0, 3, 3), dt), jnp.zeros((0, 3), dt)
        R_ee, p_ee = jnp.eye(3, dtype=dt), jnp.zeros(3, dt)
    else:
        X, X_ee = link_tree(arm)
        T0 = jnp.eye(4, dtype=dt).at[:3, :3].set(arm.b_R_0).at[:3, 3].set(arm.b_p_0)
        X = X.at[0].set(T0 @ X[0])
        R_tree, p_tree = X[:, :3, :3], X[:, :3, 3]
        X_tree = jax.vmap(motion_transform)(R_tree, p_tree)
        R_ee, p_ee = X_ee[:3, :3], X_ee[:3, 3]
        com, inertia = arm.link_inertia()
        # hydrodynamic frame: x_h along the link axis (body z), y_h = body x, z_h = body y
        R_bh = jnp.asarray([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], dt)
        for i in range(arm.n):
            r, L = arm.link_radius[i], arm.link_length[i]
            inert.append(spatial_inertia(arm.link_mass[i], com[i], inertia[i]))
            Xbh = motion_transform(R_bh, com[i])
            Ma_h = from_fossen_matrix(strip_added_mass(r, L, rho))
            madd.append(Xbh.T @ Ma_h @ Xbh)
            Xh.append(Xbh)
            Dl.append(jnp.zeros((6, 6), dt))
            Dq.append(from_fossen_matrix(cylinder_drag(r, L, rho, drag)))
            weight.append(arm.link_mass[i] * g)
            buoy.append(rho * g * jnp.pi * r**2 * L)
            r_g.append(com[i])
            r_b.append(com[i])
    fields = dict(
        X_tree=X_tree, R_tree=R_tree, p_tree=p_tree, R_ee=R_ee, p_ee=p_ee,
        inertia_rb=jnp.stack(inert), added_mass=jnp.stack(madd), X_hydro=jnp.stack(Xh),
        D_lin=jnp.stack(Dl), D_quad=jnp.stack(Dq), weight=jnp.stack(weight), buoyancy=jnp.stack(buoy),
        r_g=jnp.stack(r_g), r_b=jnp.stack(r_b),
    )
    return MultibodyParams(**fields)
