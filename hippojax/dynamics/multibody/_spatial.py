"""Spatial vector algebra (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, ch. 2).

Inside ``multibody`` every spatial vector is **angular first**: a motion vector is
[omega, v] and a force vector [n, f], both in the coordinates of one body frame.
Fossen's order [v, omega] is converted only at the boundary (:func:`to_fossen`).
"""

from __future__ import annotations

import jax.numpy as jnp

from hippojax.types import Array

from .._kinematics import skew

__all__ = ["crm", "crf", "motion_transform", "spatial_inertia", "to_fossen", "from_fossen_matrix", "rot_z"]


def crm(v: Array) -> Array:
    """v x (motion cross product) as a (6, 6) matrix: v x m = [w x mw, w x mv + v x mw]."""
    W, V = skew(v[:3]), skew(v[3:])
    z = jnp.zeros((3, 3), v.dtype)
    return jnp.block([[W, z], [V, W]])


def crf(v: Array) -> Array:
    """v x* (force cross product) = -crm(v)^T: v x* f = [w x n + v x f, w x f]."""
    return -crm(v).T


def crf_apply(v: Array, f: Array) -> Array:
    """v x* f without forming the matrix. v, f: (6,) -> (6,)."""
    w, u = v[:3], v[3:]
    return jnp.concatenate([jnp.cross(w, f[:3]) + jnp.cross(u, f[3:]), jnp.cross(w, f[3:])])


def crm_apply(v: Array, m: Array) -> Array:
    """v x m without forming the matrix. v, m: (6,) -> (6,)."""
    w, u = v[:3], v[3:]
    return jnp.concatenate([jnp.cross(w, m[:3]), jnp.cross(w, m[3:]) + jnp.cross(u, m[:3])])


def motion_transform(R: Array, p: Array) -> Array:
    """^cX_p: motion vectors from a parent frame to a child frame.

    Args:
      R: (3, 3) parent_R_child (child axes in parent coordinates).
      p: (3,) child origin in parent coordinates.

    Returns:
      (6, 6) X with m_child = X m_parent; forces go child -> parent with X^T.
    """
    E = R.T
    z = jnp.zeros((3, 3), R.dtype)
    return jnp.block([[E, z], [-E @ skew(p), E]])


def spatial_inertia(mass: Array, com: Array, inertia_com: Array) -> Array:
    """Rigid-body spatial inertia about the frame origin, angular first.

    Args:
      mass: () kg.  com: (3,) centre of mass, m.  inertia_com: (3, 3) about the CoM, kg m^2.
    """
    C = skew(com)
    return jnp.block([[inertia_com + mass * C @ C.T, mass * C], [mass * C.T, mass * jnp.eye(3, dtype=com.dtype)]])


_PERM = (3, 4, 5, 0, 1, 2)


def to_fossen(x: Array) -> Array:
    """Swaps the two 3-blocks of the leading 6 entries: angular-first <-> Fossen (its own inverse)."""
    idx = jnp.asarray(_PERM + tuple(range(6, x.shape[0])))
    return x[idx]


def from_fossen_matrix(M: Array) -> Array:
    """A (6+k, 6+k) matrix in one order -> the other (the permutation is an involution)."""
    idx = jnp.asarray(_PERM + tuple(range(6, M.shape[0])))
    return M[idx][:, idx]


def rot_z(t: Array) -> Array:
    """Rotation about z by t: (3, 3)."""
    c, s = jnp.cos(t), jnp.sin(t)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])
