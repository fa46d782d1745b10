"""Vehicle and thruster parameters: pytrees, validated constructors, derived terms.

``VehicleParams`` holds the Fossen model of one vehicle in SI units in the SNAME body
frame. Derived constants (M_RB, M and its inverse, the thruster matrix B) are computed
once here, never in a step; :meth:`VehicleParams.replace` recomputes them when a
field changes, so a sweep or a gradient over ``mass`` stays consistent.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array, check_leaves, pytree_dataclass, static

from ._kinematics import skew

__all__ = ["VehicleParams", "ThrusterParams", "rigid_body_mass_matrix", "allocation_matrix"]

# Relative tolerance for "symmetric" in validation: float64 round-off of matrices
# assembled from a CAD tool or a JSON file is far below it, a typo is far above.
_SYMMETRY_RTOL = 1e-9


def rigid_body_mass_matrix(mass: Array, r_g: Array, inertia: Array) -> Array:
    """M_RB = H(r_g)^T diag(m I3, I_g) H(r_g) (Fossen 2011, (3.44)).

    Args:
      mass: () kg.
      r_g: (3,) centre of gravity in b, m.
      inertia: (3, 3) inertia tensor about the CG, kg m^2.

    Returns:
      (6, 6) rigid-body mass matrix about the body origin.
    """
    eye = jnp.eye(3, dtype=inertia.dtype)
    S = skew(r_g)
    return jnp.block([[mass * eye, -mass * S], [mass * S, inertia - mass * S @ S]])


def allocation_matrix(positions: Array, directions: Array) -> Array:
    """Thruster configuration matrix B of (1.32).

    Args:
      positions: (n, 3) thruster positions P_mi in b, m.
      directions: (n, 3) unit thrust directions v_i in b.

    Returns:
      (6, n) B with tau = B @ thrusts.
    """
    return jnp.concatenate([directions.T, jnp.cross(positions, directions).T], axis=0)


def _is_concrete(*xs: Any) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(xs))


def _as_array(name: str, value: Any, shape: tuple[int, ...], dtype: Any) -> Array:
    arr = jnp.asarray(value, dtype=dtype)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape} (value {np.asarray(value)!r})")
    if _is_concrete(arr) and not bool(jnp.all(jnp.isfinite(arr))):
        raise ValueError(f"{name} must be finite, got {np.asarray(arr)!r}")
    return arr


def _check_symmetric(name: str, A: np.ndarray) -> None:
    scale = max(float(np.max(np.abs(A))), 1e-300)
    asym = float(np.max(np.abs(A - A.T)))
    if asym > _SYMMETRY_RTOL * scale:
        raise ValueError(f"{name} must be symmetric; max |A - A^T| = {asym:.3g} in\n{A!r}")


def _check_definite(name: str, A: np.ndarray, *, strict: bool) -> None:
    eig = np.linalg.eigvalsh(0.5 * (A + A.T))
    scale = max(float(np.max(np.abs(eig))), 1e-300)
    bad = eig.min() <= 0 if strict else eig.min() < -_SYMMETRY_RTOL * scale
    if bad:
        kind = "positive definite" if strict else "positive semi-definite"
        raise ValueError(f"{name} must be {kind}; smallest eigenvalue {eig.min():.6g} in\n{A!r}")


@pytree_dataclass
class ThrusterParams:
    """Thrusters of one vehicle; thrusts in N, positive along ``directions``.

    Fields:
      positions: (n, 3) thruster positions in b, m.
      directions: (n, 3) unit thrust directions in b.
      thrust_min, thrust_max: (n,) saturation limits, N.
      time_constant: (n,) first-order lag of the delivered thrust, s.
      B: (6, n) allocation matrix (1.32), derived.
    """

    positions: Array
    directions: Array
    thrust_min: Array
    thrust_max: Array
    time_constant: Array
    B: Array

    @property
    def count(self) -> int:
        return self.positions.shape[0]

    @classmethod
    def create(
        cls,
        positions: Any,
        directions: Any,
        thrust_min: Any,
        thrust_max: Any,
        time_constant: Any,
        dtype: Any = None,
    ) -> ThrusterParams:
        """Validated constructor; directions are normalised, B is derived."""
        dtype = dtype or jnp.result_type(float)
        pos = jnp.asarray(positions, dtype)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"thruster positions must have shape (n, 3), got {pos.shape}")
        n = pos.shape[0]
        pos = _as_array("thruster positions", pos, (n, 3), dtype)
        dirs = _as_array("thruster directions", directions, (n, 3), dtype)
        norms = jnp.linalg.norm(dirs, axis=1)
        if _is_concrete(norms) and bool(jnp.any(norms < 1e-9)):
            raise ValueError(f"thruster directions must be non-zero, got norms {np.asarray(norms)!r}")
        dirs = dirs / norms[:, None]
        tmin = _as_array("thrust_min", jnp.broadcast_to(jnp.asarray(thrust_min, dtype), (n,)), (n,), dtype)
        tmax = _as_array("thrust_max", jnp.broadcast_to(jnp.asarray(thrust_max, dtype), (n,)), (n,), dtype)
        tc = _as_array("time_constant", jnp.broadcast_to(jnp.asarray(time_constant, dtype), (n,)), (n,), dtype)
        if _is_concrete(tmin, tmax, tc):
            if bool(jnp.any(tmax <= tmin)):
                raise ValueError(f"thrust_max must exceed thrust_min: {np.asarray(tmax)!r} vs {np.asarray(tmin)!r}")
            if bool(jnp.any(tc <= 0)):
                raise ValueError(f"time_constant must be > 0 s, got {np.asarray(tc)!r}")
        out = cls(pos, dirs, tmin, tmax, tc, allocation_matrix(pos, dirs))
        check_leaves(out)
        return out


@pytree_dataclass
class VehicleParams:
    """Fossen 6-DOF model of one vehicle (SI units, SNAME body frame b, NED world n).

    Fields (all jax arrays):
      mass: () kg.  r_g: (3,) CG in b, m.  inertia: (3, 3) about the CG, kg m^2.
      M_A: (6, 6) added mass, stored positive (M = M_RB + M_A).
      D_lin: (6, 6) linear damping, N s/m and N m s/rad, positive (dissipative).
      D_quad: (6, 6) quadratic damping; D(nu) = D_lin + D_quad @ diag(|nu|).
      weight: () W = m g, N.  buoyancy: () B, N.  r_b: (3,) centre of buoyancy in b, m.
      M_RB, M, M_inv: (6, 6) derived.
      thrusters: ThrusterParams or None.
    Static:
      name: vehicle name.  controlled_dofs: indices of the DOFs its controller drives.
    """

    mass: Array
    r_g: Array
    inertia: Array
    M_A: Array
    D_lin: Array
    D_quad: Array
    weight: Array
    buoyancy: Array
    r_b: Array
    M_RB: Array
    M: Array
    M_inv: Array
    thrusters: ThrusterParams | None = None
    name: str = static("vehicle")
    controlled_dofs: tuple[int, ...] = static((0, 1, 2, 3, 4, 5))

    @classmethod
    def from_fossen(
        cls,
        *,
        mass: Any,
        r_g: Any,
        inertia: Any,
        M_A: Any,
        D_lin: Any,
        D_quad: Any,
        buoyancy: Any,
        r_b: Any,
        g: Any = 9.81,
        thrusters: ThrusterParams | None = None,
        name: str = "vehicle",
        controlled_dofs: tuple[int, ...] = (0, 1, 2, 3, 4, 5),
        dtype: Any = None,
    ) -> VehicleParams:
        """Builds and validates a vehicle from Fossen's parameters.

        Raises ``ValueError`` naming the field and the value for wrong shapes,
        non-finite values, a non-positive mass, a non-symmetric or non-positive-definite
        inertia or mass matrix, negative buoyancy or damping on the diagonal.
        Validation is skipped for traced values (inside ``jit``/``grad``), so this
        constructor is also the differentiable way to build params from raw values.
        """
        dtype = dtype or jnp.result_type(float)
        m = _as_array("mass", mass, (), dtype)
        grav = _as_array("g", g, (), dtype)
        fields = dict(
            r_g=_as_array("r_g", r_g, (3,), dtype),
            inertia=_as_array("inertia", inertia, (3, 3), dtype),
            M_A=_as_array("M_A", M_A, (6, 6), dtype),
            D_lin=_as_array("D_lin", D_lin, (6, 6), dtype),
            D_quad=_as_array("D_quad", D_quad, (6, 6), dtype),
            buoyancy=_as_array("buoyancy", buoyancy, (), dtype),
            r_b=_as_array("r_b", r_b, (3,), dtype),
        )
        if _is_concrete(m, grav):
            if float(m) <= 0:
                raise ValueError(f"mass must be > 0 kg, got {float(m)!r}")
            if float(grav) <= 0:
                raise ValueError(f"g must be > 0 m/s^2, got {float(grav)!r}")
        if _is_concrete(fields):
            if float(fields["buoyancy"]) < 0:
                raise ValueError(f"buoyancy must be >= 0 N, got {float(fields['buoyancy'])!r}")
            for key in ("inertia", "M_A"):
                _check_symmetric(key, np.asarray(fields[key]))
            _check_definite("inertia", np.asarray(fields["inertia"]), strict=True)
            _check_definite("M_A", np.asarray(fields["M_A"]), strict=False)
            for key in ("D_lin", "D_quad"):
                diag = np.diag(np.asarray(fields[key]))
                if np.any(diag < 0):
                    raise ValueError(f"{key} must have a non-negative diagonal (damping dissipates), got {diag!r}")
        params = cls._derive(mass=m, weight=m * grav, thrusters=thrusters, name=name,
                             controlled_dofs=tuple(controlled_dofs), **fields)
        check_leaves(params)
        return params

    @classmethod
    def _derive(cls, **f: Any) -> VehicleParams:
        M_RB = rigid_body_mass_matrix(f["mass"], f["r_g"], f["inertia"])
        M = M_RB + f["M_A"]
        if _is_concrete(M):
            _check_definite("M = M_RB + M_A", np.asarray(M), strict=True)
        f.pop("M_RB", None), f.pop("M", None), f.pop("M_inv", None)
        return cls(M_RB=M_RB, M=M, M_inv=jnp.linalg.inv(M), **f)

    def replace(self, **changes: Any) -> VehicleParams:
        """Functional update that keeps the derived matrices consistent.

        Changing ``mass`` keeps ``weight / mass`` (that is, g) unchanged.
        """
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__}
        if "mass" in changes and "weight" not in changes:
            changes["weight"] = self.weight / self.mass * jnp.asarray(changes["mass"], self.mass.dtype)
        fields.update(changes)
        return type(self)._derive(**fields)

    @property
    def g(self) -> Array:
        """Gravitational acceleration W / m, m/s^2."""
        return self.weight / self.mass

    def astype(self, dtype: Any) -> VehicleParams:
        """The same vehicle with every float leaf cast to ``dtype`` (e.g. float32)."""
        return jax.tree.map(lambda x: jnp.asarray(x, dtype), self)
