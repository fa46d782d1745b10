"""Vehicle PID of §5.1.3.1: the vector law (5.26)-(5.28) with anti-windup, and (5.29).

  e = eta_d - eta (NED, angles wrapped),  de/dt = eta_d_dot - J(eta) nu
  tau_PID = K_P e + K_D de/dt + K_I int e          (5.28), in n
  tau = J(eta)^T tau_PID + tau_comp(eta)           (5.29), in b

tau_comp is the hydrostatic compensation: the restoring wrench g(eta) of (1.24) computed
from the controller's own (possibly wrong) model of W, B, r_g, r_b, so that the PID does not
have to integrate the weight-buoyancy mismatch. Anti-windup clamps each integral state to
[-i_max, i_max] (units of e times s).

A controller is a pure ``(params, obs, state) -> (cmd, state)`` on one vehicle; the
on-vehicle runtime jits the very same function. ``dofs`` (static) picks the controlled
DOFs: (0, 1, 2, 5) for FeelHippo (x y z yaw: roll and pitch are left to its metacentric
stability, and their compensation too, which would cancel that stability), all six for the
fully actuated I-AUV.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from hippojax.dynamics import jacobian
from hippojax.dynamics import thrusters as _thr
from hippojax.types import Array, check_leaves, pytree_dataclass, static

__all__ = ["PIDParams", "PIDState", "PIDObs", "pid_init", "pid", "ControllerParams", "controller",
           "dof_mask", "FEELHIPPO_DOFS", "ALL_DOFS"]

FEELHIPPO_DOFS = (0, 1, 2, 5)
ALL_DOFS = (0, 1, 2, 3, 4, 5)


def dof_mask(dofs: tuple[int, ...], dtype: Any) -> Array:
    """(6,) with 1 at the controlled DOFs, 0 elsewhere."""
    return jnp.asarray([1.0 if k in dofs else 0.0 for k in range(6)], dtype)


@pytree_dataclass
class PIDParams:
    """Gains and model of the vehicle PID.

    kp, ki, kd: (6,) diagonals of K_P, K_I, K_D (N/m, N/(m s), N s/m; N m/rad, ... for angles).
    i_max: (6,) anti-windup clamp on int e (m s, rad s).
    dt: () controller period, s.
    weight, buoyancy: () N; r_g, r_b: (3,) m in b: the model used by tau_comp.
    comp: () 1 to use the hydrostatic compensation of (5.29), 0 for a plain PID.
    dofs (static): controlled DOFs.
    """

    kp: Array
    ki: Array
    kd: Array
    i_max: Array
    dt: Array
    weight: Array
    buoyancy: Array
    r_g: Array
    r_b: Array
    comp: Array
    dofs: tuple[int, ...] = static(ALL_DOFS)

    @classmethod
    def create(cls, *, kp: Any, ki: Any, kd: Any, i_max: Any, dt: Any, vehicle: Any = None,
               weight: Any = 0.0, buoyancy: Any = 0.0, r_g: Any = (0.0, 0.0, 0.0), r_b: Any = (0.0, 0.0, 0.0),
               comp: Any = 1.0, dofs: tuple[int, ...] = ALL_DOFS, dtype: Any = None) -> PIDParams:
        """Validated constructor. ``vehicle`` (a VehicleParams) fills the compensation model."""
        dtype = dtype or jnp.result_type(float)
        if vehicle is not None:
            weight, buoyancy, r_g, r_b = vehicle.weight, vehicle.buoyancy, vehicle.r_g, vehicle.r_b
        dofs = tuple(sorted(set(int(k) for k in dofs)))
        if not dofs or any(k < 0 or k > 5 for k in dofs):
            raise ValueError(f"PIDParams.dofs must be a non-empty subset of 0..5, got {dofs!r}")
        vec = lambda name, v: _vec6(name, v, dtype)  # noqa: E731
        out = cls(kp=vec("kp", kp), ki=vec("ki", ki), kd=vec("kd", kd), i_max=vec("i_max", i_max),
                  dt=jnp.asarray(dt, dtype), weight=jnp.asarray(weight, dtype), buoyancy=jnp.asarray(buoyancy, dtype),
                  r_g=jnp.asarray(r_g, dtype).reshape(3), r_b=jnp.asarray(r_b, dtype).reshape(3),
                  comp=jnp.asarray(comp, dtype), dofs=dofs)
        if float(out.dt) <= 0:
            raise ValueError(f"PIDParams.dt must be > 0 s, got {float(out.dt)!r}")
        check_leaves(out)
        return out


def _vec6(name: str, v: Any, dtype: Any) -> Array:
    a = jnp.broadcast_to(jnp.asarray(v, dtype), (6,))
    if bool(jnp.any(a < 0)):
        raise ValueError(f"PIDParams.{name} must be >= 0 (positive definite diagonal), got {a!r}")
    return a


@pytree_dataclass
class PIDState:
    """integral: (6,) int e dt in n (m s, rad s), clamped to +-i_max."""

    integral: Array


@pytree_dataclass
class PIDObs:
    """What the PID sees: eta (6,) NED pose, nu (6,) body twist (measured), eta_d (6,) and
    eta_d_dot (6,) the planner's reference and its rate (m, rad, m/s, rad/s)."""

    eta: Array
    nu: Array
    eta_d: Array
    eta_d_dot: Array


def pid_init(dtype: Any = None) -> PIDState:
    return PIDState(integral=jnp.zeros((6,), dtype or jnp.result_type(float)))


def _wrap(a: Array) -> Array:
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


def _compensation(p: PIDParams, eta: Array) -> Array:
    # g(eta) of (1.24), general form (same formula as hippojax.dynamics.restoring), from the
    # controller's model of the hydrostatics.
    cphi, sphi = jnp.cos(eta[3]), jnp.sin(eta[3])
    cth, sth = jnp.cos(eta[4]), jnp.sin(eta[4])
    e_z = jnp.stack([-sth, cth * sphi, cth * cphi])  # R^T [0 0 1]
    f_g = p.weight * e_z
    f_b = -p.buoyancy * e_z
    return -jnp.concatenate([f_g + f_b, jnp.cross(p.r_g, f_g) + jnp.cross(p.r_b, f_b)])


def pid(p: PIDParams, obs: PIDObs, state: PIDState) -> tuple[Array, PIDState]:
    """(5.28)-(5.29) for one vehicle.

    Returns:
      tau (6,) body wrench command, N and N m (zero on uncontrolled DOFs), and the next state.
    """
    mask = dof_mask(p.dofs, obs.eta.dtype)
    e = obs.eta_d - obs.eta
    e = jnp.concatenate([e[:3], _wrap(e[3:])]) * mask
    J = jacobian(obs.eta)
    e_dot = (obs.eta_d_dot - J @ obs.nu) * mask
    integral = jnp.clip(state.integral + p.dt * e, -p.i_max, p.i_max) * mask
    tau_pid = p.kp * e + p.kd * e_dot + p.ki * integral
    tau = J.T @ tau_pid + p.comp * _compensation(p, obs.eta) * mask
    return tau * mask, PIDState(integral=integral)


@pytree_dataclass
class ControllerParams:
    """PID plus thrust allocation of one vehicle.

    pid: PIDParams.  thrusters: ThrusterParams.
    alloc_table: (2^n, n, 6) precomputed allocation (``thrusters.allocation_table`` with the
      controlled-DOF weights), or None to solve the least squares in every step. Build with
      :meth:`create`, which fills it: same thrusts, no linear solves in the step.
    """

    pid: PIDParams
    thrusters: Any
    alloc_table: Array | None = None

    @classmethod
    def create(cls, pid: PIDParams, thrusters: Any) -> ControllerParams:
        table = _thr.allocation_table(thrusters, dof_mask(pid.dofs, thrusters.B.dtype))
        return cls(pid=pid, thrusters=thrusters, alloc_table=table)


def controller(p: ControllerParams, obs: PIDObs, state: PIDState) -> tuple[Array, PIDState]:
    """PID (5.28)-(5.29) then allocation (1.31)-(1.32) with saturation.

    The least squares of the allocation weighs only the controlled DOFs, so an under-actuated
    vehicle does not trade surge for a roll moment it was never asked for.

    Returns:
      (n,) thruster commands, N, each within its limits, and the next PID state.
    """
    tau, state = pid(p.pid, obs, state)
    if p.alloc_table is not None:
        return _thr.allocate_with_table(p.thrusters, p.alloc_table, tau), state
    u = _thr.allocate(p.thrusters, tau, weights=dof_mask(p.pid.dofs, tau.dtype))
    return u, state
