"""The world step and rollout that the studies compose, batched over scenarios.

One step of the swarm world (each stage a ``jax.named_scope``):

  true state -> comms (what each vehicle knows) -> planner (potentials, chapter 6)
             -> controllers (PID (5.28)-(5.29) + allocation, per vehicle) -> thruster lag
             -> vehicle dynamics (Fossen, ``hippojax.dynamics.step``, per vehicle)

Navigation is taken as perfect (each vehicle knows its own eta and nu); what it knows of the
others comes from :mod:`hippojax.swarm.comms`. Vehicles are one ``vmap``, time one
``lax.scan``, scenarios another ``vmap`` (:func:`simulate`); no Python loop over either.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import jax
import jax.numpy as jnp

from hippojax import control as ctl
from hippojax import dynamics as dyn
from hippojax.swarm import comms as cm
from hippojax.swarm import planner as pl
from hippojax.swarm.potentials import SwarmParams
from hippojax.types import Array, pytree_dataclass, static

__all__ = ["World", "WorldState", "Trajectory", "init_state", "world_step", "rollout", "simulate"]


@pytree_dataclass
class World:
    """Everything a swarm run is made of (one scenario).

    vehicle: VehicleParams shared by the swarm (with ``thrusters``).
    control: ControllerParams (PID + allocation) shared by the swarm.
    swarm: SwarmParams (gains).  mission: Mission (G_d(t), obstacles).
    comms: CommsParams.  dt: () step, s (also the controller period).
    method (static): integrator of the vehicle dynamics.
    """

    vehicle: Any
    control: Any
    swarm: SwarmParams
    mission: pl.Mission
    comms: cm.CommsParams
    dt: Array
    method: str = static("rk4")


@pytree_dataclass
class WorldState:
    """k: () int32 step index; x: (N, 12) [eta, nu] per vehicle; thrust: (N, n) delivered
    thrusts, N; pid: PIDState with (N, 6) leaves; planner: PlannerState; comms: CommsState."""

    k: Array
    x: Array
    thrust: Array
    pid: ctl.PIDState
    planner: pl.PlannerState
    comms: cm.CommsState


@pytree_dataclass
class Trajectory:
    """A rollout, time first. t: (T+1,) s; x: (T+1, N, 12); eta_d: (T, N, 6) references;
    thrust: (T, N, n) delivered thrusts, N; tau: (T, N, 6) delivered body wrenches."""

    t: Array
    x: Array
    eta_d: Array
    thrust: Array
    tau: Array


def init_state(world: World, eta0: Array, key: Array) -> WorldState:
    """At rest at eta0 (N, 6) NED poses; ``key`` drives the comms randomness."""
    eta0 = jnp.asarray(eta0, world.dt.dtype)
    n = eta0.shape[0]
    x = jnp.concatenate([eta0, jnp.zeros_like(eta0)], axis=1)
    n_thr = world.vehicle.thrusters.count
    return WorldState(
        k=jnp.zeros((), jnp.int32), x=x, thrust=jnp.zeros((n, n_thr), eta0.dtype),
        pid=ctl.PIDState(integral=jnp.zeros((n, 6), eta0.dtype)), planner=pl.planner_init(eta0),
        comms=cm.comms_init(world.comms, eta0[:, :3], key),
    )


def world_step(world: World, s: WorldState) -> tuple[WorldState, tuple[Array, Array, Array, Array]]:
    """One step of the world; returns the next state and (x_next, eta_d, thrust, tau)."""
    dt = world.dt
    t = s.k.astype(dt.dtype) * dt
    pos = s.x[:, :3]
    with jax.named_scope("comms"):
        rel, comms = cm.comms_step(world.comms, s.comms, pos, dt)
    with jax.named_scope("planner"):
        eta_d, eta_d_dot, planner = pl.planner_step(world.swarm, world.mission, s.planner, pos, rel, t, dt)
    with jax.named_scope("controller"):
        obs = ctl.PIDObs(eta=s.x[:, :6], nu=s.x[:, 6:], eta_d=eta_d, eta_d_dot=eta_d_dot)
        cmd, pid = jax.vmap(ctl.controller, in_axes=(None, 0, 0))(world.control, obs, s.pid)
    tp = world.vehicle.thrusters
    with jax.named_scope("thrusters"):
        thrust = jax.vmap(dyn.thrusters.lag_step, in_axes=(None, 0, 0, None))(tp, s.thrust, cmd, dt)
        tau = jax.vmap(dyn.thrusters.wrench, in_axes=(None, 0))(tp, thrust)
    with jax.named_scope("dynamics"):
        x = jax.vmap(dyn.step, in_axes=(None, 0, 0, None, None))(world.vehicle, s.x, tau, dt, world.method)
    nxt = WorldState(k=s.k + 1, x=x, thrust=thrust, pid=pid, planner=planner, comms=comms)
    return nxt, (x, eta_d, thrust, tau)


def rollout(world: World, s0: WorldState, steps: int) -> tuple[WorldState, Trajectory]:
    """``steps`` world steps with ``lax.scan`` (one scenario)."""
    final, (xs, eta_d, thrust, tau) = jax.lax.scan(lambda s, _: world_step(world, s), s0, None, length=steps)
    t = (s0.k + jnp.arange(steps + 1, dtype=jnp.int32)).astype(world.dt.dtype) * world.dt
    x = jnp.concatenate([s0.x[None], xs], axis=0)
    return final, Trajectory(t=t, x=x, eta_d=eta_d, thrust=thrust, tau=tau)


@partial(jax.jit, static_argnames=("steps", "batched_world"))
def _simulate(world, s0, steps, batched_world):
    return jax.vmap(rollout, in_axes=(0 if batched_world else None, 0, None))(world, s0, steps)


def simulate(world: World, s0: WorldState, steps: int, *, batched_world: bool = False,
             check: bool = True) -> tuple[WorldState, Trajectory]:
    """Batched rollout: every leaf of ``s0`` (and of ``world`` if ``batched_world``) has a
    leading scenario axis S. Returns the final states and a Trajectory with leaves (S, T+1, ...).

    With ``check``, raises :class:`hippojax.dynamics.NonFiniteError` naming the first
    non-finite scenario and step (a host sync).
    """
    final, traj = _simulate(world, s0, steps, batched_world)
    if check:
        dyn.check_finite(traj.x, what="swarm rollout", time_axis=1)
    return final, traj


def stack(items: list[Any]) -> Any:
    """Stacks pytrees (states or worlds) along a new leading scenario axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *items)
