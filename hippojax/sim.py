"""The world step and rollout that the studies compose, batched over scenarios.

One step of the swarm world (each stage a ``jax.named_scope``):

  true state -> comms (what each vehicle knows) -> planner (potentials, chapter 6)
             -> controllers (PID (5.28)-(5.29) + allocation, per vehicle) -> thruster lag
             -> vehicle dynamics (Fossen, ``hippojax.dynamics.step``, per vehicle)

Navigation is taken as perfect (each vehicle knows its own eta and nu); what it knows of the
others comes from :mod:`hippojax.swarm.comms`. Vehicles are one ``vmap``, time one
``lax.scan``, scenarios another ``vmap`` (:func:`simulate`); no Python loop over either.

The second world, :class:`TransportWorld` (§7.3), is the I-AUV case: four I-AUVs (vehicle +
7-DOF arm, :mod:`hippojax.dynamics.multibody`) whose grippers rigidly hold one object (the
closed chain, DAE (5.15) with Baumgarte stabilisation, the object's own hydrodynamics):

  true state -> gripper forward kinematics (each vehicle's estimate of the object)
             -> comms (what each vehicle knows of the others)
             -> transport planner (object goal past the obstacle; per-vehicle potentials)
             -> 6-DOF PID on each vehicle (saturated body wrench) + CLIK on each arm (joint torques)
             -> closed-chain dynamics (semi-implicit Euler, or the chain's RK4)

Integrator: the chain's own :func:`hippojax.dynamics.multibody.closed.step` is RK4 with its
stages in a scan; on this 2-core CPU it compiled in 42 s and ran 6 ms/step (4 I-AUVs, float64),
against 10 s and 0.7 ms for one evaluation of the DAE. ``method="semi_implicit_euler"`` (the
default) takes one evaluation per step: v += dt v_dot, then q += dt q_dot(q, v_new); at
dt = 0.01 s it is stable for the stiffest mode here (the arm joints' PD, sqrt(kp/I) dt ~ 0.3),
and the Baumgarte terms hold the grasp drift at the level the tests bound.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import jax
import jax.numpy as jnp

from hippojax import control as ctl
from hippojax import dynamics as dyn
from hippojax.dynamics import multibody as mbd
from hippojax.swarm import comms as cm
from hippojax.swarm import planner as pl
from hippojax.swarm import potentials as pot
from hippojax.swarm import transport as tr
from hippojax.swarm.potentials import SwarmParams
from hippojax.types import Array, pytree_dataclass, static

__all__ = ["World", "WorldState", "Trajectory", "init_state", "world_step", "rollout", "simulate", "stack",
           "TransportWorld", "TransportState", "TransportTrajectory", "transport_init", "transport_step",
           "transport_rollout", "transport_simulate", "split_chain_state"]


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


# --- §7.3: four I-AUVs carrying one object (the closed chain) ------------------------------------


@pytree_dataclass
class TransportWorld:
    """Everything a §7.3 run is made of (one scenario).

    chain: ClosedChain (I-AUV MultibodyParams, object MultibodyParams, grasps, Baumgarte gains).
    pid: PIDParams of each vehicle (6 DOF).  wrench_max: (6,) body-wrench saturation, N and N m.
    clik: ClikParams of each arm.  params: TransportParams (gains).  mission: TransportMission.
    comms: CommsParams.  current: (3,) ocean current in n, m/s.  dt: () step and control period, s.
    method (static): "semi_implicit_euler" or "rk4" (the chain's own step).
    """

    chain: Any
    pid: ctl.PIDParams
    wrench_max: Array
    clik: ctl.ClikParams
    params: Any
    mission: Any
    comms: cm.CommsParams
    current: Array
    dt: Array
    method: str = static("semi_implicit_euler")


@pytree_dataclass
class TransportState:
    """k: () int32 step; x: flat closed-chain state [K x (q (7+n), v (6+n)), q_obj (7), v_obj (6)];
    pid: PIDState (K, 6); clik: ClikState (K, n); planner: TransportPlannerState; comms: CommsState."""

    k: Array
    x: Array
    pid: ctl.PIDState
    clik: ctl.ClikState
    planner: Any
    comms: cm.CommsState


@pytree_dataclass
class TransportTrajectory:
    """A §7.3 rollout, time first. t: (T+1,) s; x: (T+1, D) flat states; eta_d: (T, K, 6);
    p_obj_d: (T, 3) the object's plan; tau: (T, K, 6+n) [body wrench, joint torques];
    x_ee: (T+1, K, 3) gripper positions; psi: (T+1, K, 6) constraint violation [m, rad];
    arm_ext: (T+1, K) each arm's extension |wrist centre - shoulder|, m."""

    t: Array
    x: Array
    eta_d: Array
    p_obj_d: Array
    tau: Array
    x_ee: Array
    psi: Array
    arm_ext: Array


def split_chain_state(x: Array, K: int, nq: int, nv: int) -> tuple[Array, Array, Array, Array]:
    """Flat closed-chain state -> (qs (K, nq), vs (K, nv), q_obj (7,), v_obj (6,)); works on
    leading batch/time axes too."""
    o = K * (nq + nv)
    xr = x[..., :o].reshape(x.shape[:-1] + (K, nq + nv))
    return xr[..., :nq], xr[..., nq:], x[..., o:o + 7], x[..., o + 7:]


def transport_init(world: TransportWorld, qs: Array, key: Array) -> TransportState:
    """At rest with the I-AUVs at qs (K, 7+n) and the object where the grasps put it."""
    cc = world.chain
    K = qs.shape[0]
    dtype = world.dt.dtype
    T = jax.vmap(lambda q: mbd.end_effector_pose(cc.robot, q))(qs)
    p_obj, R_obj = tr.object_pose_from_grippers(world.mission, T)
    q_obj = jnp.concatenate([jnp.mean(p_obj, axis=0), ctl.quat_from_rotation(R_obj[0])])
    x = jnp.concatenate([jnp.concatenate([qs, jnp.zeros((K, cc.robot.nv), dtype)], axis=1).reshape(-1), q_obj,
                         jnp.zeros(6, dtype)])
    eta0 = jnp.concatenate([qs[:, :3], jax.vmap(dyn.euler_from_quat)(qs[:, 3:7])], axis=1)
    return TransportState(k=jnp.zeros((), jnp.int32), x=x, pid=ctl.PIDState(integral=jnp.zeros((K, 6), dtype)),
                          clik=ctl.ClikState(q_ref=qs[:, 7:]), planner=tr.transport_planner_init(world.mission, eta0),
                          comms=cm.comms_init(world.comms, qs[:, :3], key))


def _chain_step(world: TransportWorld, x: Array, taus: Array, K: int, kin: dict | None = None) -> Array:
    cc = world.chain
    tau_obj = jnp.zeros(6, x.dtype)
    if world.method == "rk4":
        return mbd.closed.step(cc, x, taus, tau_obj, world.dt, world.current)
    if world.method != "semi_implicit_euler":
        raise ValueError(f"TransportWorld.method must be 'semi_implicit_euler' or 'rk4', got {world.method!r}")
    nq, nv = cc.robot.nq, cc.robot.nv
    qs, vs, q_o, v_o = split_chain_state(x, K, nq, nv)
    vdots, vdot_o, _ = mbd.closed.accelerations(cc, qs, vs, q_o, v_o, taus, tau_obj, world.current, kin=kin)
    vs1, v_o1 = vs + world.dt * vdots, v_o + world.dt * vdot_o
    qs1 = qs + world.dt * jax.vmap(lambda q, v: mbd.qdot(cc.robot, q, v))(qs, vs1)
    q_o1 = q_o + world.dt * mbd.qdot(cc.obj, q_o, v_o1)
    qs1 = qs1.at[:, 3:7].set(qs1[:, 3:7] / jnp.linalg.norm(qs1[:, 3:7], axis=1, keepdims=True))
    q_o1 = q_o1.at[3:7].set(dyn.quat_normalize(q_o1[3:7]))
    return jnp.concatenate([jnp.concatenate([qs1, vs1], axis=1).reshape(-1), q_o1, v_o1])


def _chain_observe(world: TransportWorld, x: Array, K: int, kin: dict | None = None):
    """Coordinates, velocities, gripper poses, constraint violation and arm extensions of x; the
    poses from ``kin`` (:func:`hippojax.dynamics.multibody.closed.robot_kinematics`) when given."""
    cc = world.chain
    qs, vs, q_o, _ = split_chain_state(x, K, cc.robot.nq, cc.robot.nv)
    T = jax.vmap(lambda q: mbd.end_effector_pose(cc.robot, q))(qs) if kin is None else kin["T"]
    psi = mbd.closed.constraint_violation_from_poses(cc, T, q_o)
    ext = tr.arm_extension(world.mission, qs, T)
    return qs, vs, T, psi, ext


def transport_step(world: TransportWorld, s: TransportState):
    """One step of the §7.3 world; returns the next state and (x_next, eta_d, p_obj_d, tau, x_ee, psi,
    |arm_ext|) where the last three are those of the state the step started from.

    The I-AUVs' kinematics, mass matrices (Cholesky-factored) and bias forces are computed once
    (:func:`hippojax.dynamics.multibody.closed.robot_kinematics`) and shared by the observation, the
    CLIK and the DAE solve; so the CLIK's model here is ``world.chain.robot`` (``world.clik.robot``
    is not read; :func:`hippojax.swarm.scenarios.transport_7_3` builds both from the same I-AUV)."""
    dt = world.dt
    K = s.pid.integral.shape[0]
    t = s.k.astype(dt.dtype) * dt
    m = world.mission
    with jax.named_scope("kinematics"):
        # one FK / mass-matrix pass per step, shared by the observation, the CLIK and the DAE
        qs, vs, _, _ = split_chain_state(s.x, K, world.chain.robot.nq, world.chain.robot.nv)
        kin = mbd.closed.robot_kinematics(world.chain, qs, vs, world.current)
        _, _, T, psi, ext = _chain_observe(world, s.x, K, kin)
        p_est, _ = tr.object_pose_from_grippers(m, T)
        x_obj = jnp.mean(p_est, axis=0)
    with jax.named_scope("comms"):
        rel, comms = cm.comms_step(world.comms, s.comms, qs[:, :3], dt)
    with jax.named_scope("planner"):
        p_obj_d, v_obj_d, eta_d, eta_d_dot, planner = tr.transport_planner_step(
            world.params, m, s.planner, x_obj, qs[:, :3], T[:, :3, 3], ext, rel, t, dt)
    with jax.named_scope("controller"):
        eta = jnp.concatenate([qs[:, :3], jax.vmap(dyn.euler_from_quat)(qs[:, 3:7])], axis=1)
        obs = ctl.PIDObs(eta=eta, nu=vs[:, :6], eta_d=eta_d, eta_d_dot=eta_d_dot)
        tau_b, pid = jax.vmap(ctl.pid, in_axes=(None, 0, 0))(world.pid, obs, s.pid)
        tau_b = jnp.clip(tau_b, -world.wrench_max[None], world.wrench_max[None])
        R_od = dyn.rotation_matrix_from_quat(m.quat_obj)
        p_d = p_obj_d[None, :] + m.p_g @ R_od.T
        quat_d = jax.vmap(lambda Rg: ctl.quat_from_rotation(R_od @ Rg))(m.R_g)
        v_d = jnp.broadcast_to(jnp.concatenate([v_obj_d, jnp.zeros(3, dt.dtype)]), (K, 6))
        cobs = ctl.ClikObs(q=qs, v=vs, p_d=p_d, quat_d=quat_d, v_d=v_d)
        # the CLIK's model is the chain's robot (transport_7_3 builds both from one I-AUV)
        tau_q, clik = jax.vmap(ctl.clik, in_axes=(None, 0, 0, 0))(world.clik, cobs, s.clik,
                                                                   (T, kin["J"], kin["L"]))
        taus = jnp.concatenate([tau_b, tau_q], axis=1)
    with jax.named_scope("dynamics"):
        x = _chain_step(world, s.x, taus, K, kin)
    nxt = TransportState(k=s.k + 1, x=x, pid=pid, clik=clik, planner=planner, comms=comms)
    return nxt, (x, eta_d, p_obj_d, taus, T[:, :3, 3], psi, pot.safe_norm(ext))


def transport_rollout(world: TransportWorld, s0: TransportState, steps: int) -> tuple[TransportState,
                                                                                      TransportTrajectory]:
    """``steps`` §7.3 world steps with ``lax.scan`` (one scenario)."""
    final, (xs, eta_d, p_obj_d, tau, x_ee, psi, ext) = jax.lax.scan(lambda s, _: transport_step(world, s), s0, None,
                                                                     length=steps)
    K = s0.pid.integral.shape[0]
    _, _, T_end, psi_end, ext_end = _chain_observe(world, final.x, K)
    t = (s0.k + jnp.arange(steps + 1, dtype=jnp.int32)).astype(world.dt.dtype) * world.dt
    return final, TransportTrajectory(
        t=t, x=jnp.concatenate([s0.x[None], xs], axis=0), eta_d=eta_d, p_obj_d=p_obj_d, tau=tau,
        x_ee=jnp.concatenate([x_ee, T_end[None, :, :3, 3]], axis=0), psi=jnp.concatenate([psi, psi_end[None]], axis=0),
        arm_ext=jnp.concatenate([ext, pot.safe_norm(ext_end)[None]], axis=0))


@partial(jax.jit, static_argnames=("steps", "batched_world"))
def _transport_simulate(world, s0, steps, batched_world):
    return jax.vmap(transport_rollout, in_axes=(0 if batched_world else None, 0, None))(world, s0, steps)


def transport_simulate(world: TransportWorld, s0: TransportState, steps: int, *, batched_world: bool = False,
                       check: bool = True) -> tuple[TransportState, TransportTrajectory]:
    """Batched §7.3 rollout (leading scenario axis S on ``s0``, and on ``world`` if ``batched_world``).

    With ``check``, raises :class:`hippojax.dynamics.NonFiniteError` naming the first non-finite
    scenario and step.
    """
    final, traj = _transport_simulate(world, s0, steps, batched_world)
    if check:
        dyn.check_finite(traj.x, what="transport rollout", time_axis=1)
    return final, traj
