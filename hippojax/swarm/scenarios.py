"""The thesis's swarm simulations §7.1 and §7.2 as data: vehicle, gains, mission, initial poses.

The thesis does not print its initial conditions (Figs. 7.1/7.8 are images), so we choose
them and write them down here (``SCATTERED_7_1``): five vehicles scattered over a 7 m x 6 m
box and 1.5 m of depth around the start of the swarm centre, headings spread over +-90 deg,
no two closer than 1.5 m (above the collision bound d_c = 1 m).

* §7.1 (:func:`swarm_7_1`): swarm, polygon and collision potentials (plus depth keeping);
  the sphere (R = 2 m) starts at (0, 0, 5) m and moves at 0.1 m/s along north; desired yaw
  held at its initial value. The vehicles converge to a regular pentagon around G_d(t).
* §7.2 (:func:`swarm_7_2`): the same plus a spherical obstacle of radius 1 m on G_d's path,
  at (12, 0.3, 5) m, reached after about 2 minutes; desired yaw from the direction of motion.
* local minimum (:func:`local_minimum`): the five vehicles start on the line of motion through
  G_d (a symmetric configuration). Every force then lies on that line, so the swarm settles
  into a line equilibrium of the potential and never forms the polygon.

The vehicle is the project's FeelHippo, ``hippojax.vehicles.feelhippo()`` (thesis §1.3: 25 kg,
I = diag(0.6832, 0.5707, 1.1413) kg m^2, 1 % positively buoyant, 4 thrusters of +-6 N, controlled
DOFs x y z yaw; every other value with its source in ``vehicles/feelhippo.toml``).
:func:`feelhippo_like`, the stand-in these scenarios used before (more damping, +-20 N
thrusters), stays for the controller tests that were tuned on it.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax import control as ctl
from hippojax.dynamics import ThrusterParams, VehicleParams

from .comms import CommsParams
from .planner import Mission
from .potentials import SwarmParams

__all__ = ["SCATTERED_7_1", "LINE_SYMMETRIC", "feelhippo_like", "feelhippo_controller", "mission_7_1",
           "mission_7_2", "COMMS_SETTINGS", "comms_setting", "ScenarioSpec", "swarm_7_1", "swarm_7_2",
           "local_minimum", "TransportSpec", "transport_7_3"]

# Initial NED poses [x y z phi theta psi] (m, rad) of the five vehicles (our choice, module doc).
SCATTERED_7_1 = np.array(
    [
        [-3.0, -2.5, 4.5, 0.0, 0.0, 0.6],
        [2.5, -3.0, 5.5, 0.0, 0.0, -1.2],
        [0.5, 0.4, 5.0, 0.0, 0.0, 0.0],
        [-2.0, 2.8, 5.8, 0.0, 0.0, 1.5],
        [4.0, 2.0, 4.3, 0.0, 0.0, -0.4],
    ]
)

# Symmetric start: on the line of motion (north) through G_d(0), same depth, heading north.
LINE_SYMMETRIC = np.array([[x, 0.0, 5.0, 0.0, 0.0, 0.0] for x in (-3.0, -1.5, 0.0, 1.5, 3.0)])


def feelhippo_like(dtype: Any = None) -> VehicleParams:
    """FeelHippo-like Fossen model, the stand-in used before ``hippojax.vehicles.feelhippo()`` (module doc)."""
    dtype = dtype or jnp.result_type(float)
    c30, s30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    thr = ThrusterParams.create(
        # assumed: rear pair 0.3 m aft, 0.15 m off the centre line (surge and yaw); lateral V pair
        # inclined 30 deg to the horizontal (§1.3), mounted so each line of action passes through
        # the body origin (sway and heave without roll), i.e. z = 0.15 tan 30 deg.
        positions=[[-0.3, 0.15, 0.0], [-0.3, -0.15, 0.0], [0.0, 0.15, 0.15 * s30 / c30],
                   [0.0, -0.15, 0.15 * s30 / c30]],
        directions=[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, c30, s30], [0.0, -c30, s30]],
        thrust_min=-20.0, thrust_max=20.0,  # assumed: ~2 kgf class thrusters, bidirectional
        time_constant=0.1,  # assumed: small brushless thrusters spin up in ~0.1 s
        dtype=dtype,
    )
    mass = 25.0
    rho, r_hull, l_hull = 1025.0, 0.105, 0.35
    m_cyl = rho * np.pi * r_hull**2 * l_hull  # strip theory (5.23): sway/heave added mass of the hull
    return VehicleParams.from_fossen(
        mass=mass, r_g=[0.0, 0.0, 0.0], inertia=np.diag([0.6832, 0.5707, 1.1413]),
        # assumed: surge added mass 10 % of the mass (slender body); rotational added inertia
        # from strip theory of the same cylinder, m_cyl L^2 / 12 for pitch/yaw, small for roll.
        M_A=np.diag([0.1 * mass, m_cyl, m_cyl, 0.01, m_cyl * l_hull**2 / 12, m_cyl * l_hull**2 / 12]),
        # assumed: linear and quadratic drag of the order of (5.24)-(5.25) for a 0.2 m, 25 kg hull.
        D_lin=np.diag([8.0, 15.0, 15.0, 1.0, 2.0, 2.0]),
        D_quad=np.diag([20.0, 60.0, 60.0, 0.5, 1.5, 1.5]),
        buoyancy=1.01 * mass * 9.81, r_b=[0.0, 0.0, -0.02],  # 1 % positive (§1.3); assumed BG = 2 cm
        thrusters=thr, name="feelhippo_like", controlled_dofs=ctl.FEELHIPPO_DOFS, dtype=dtype,
    )


def feelhippo_controller(vehicle: VehicleParams, dt: float, dtype: Any = None, **gains: Any) -> ctl.ControllerParams:
    """4-DOF PID + allocation for a FeelHippo model (``hippojax.vehicles.feelhippo()`` in the scenarios).

    Gains (assumed: second-order design on each DOF with the rigid + added inertia m*, natural
    frequency 1.2 rad/s, damping about 1): kp = m* w^2, kd = 2 m* w - D_lin, ki = kp / 10.
    """
    m_star = np.diag(np.asarray(vehicle.M))
    w = 1.2
    kp = m_star * w**2
    kd = np.maximum(2 * m_star * w - np.diag(np.asarray(vehicle.D_lin)), 0.0)
    values = dict(kp=kp, kd=kd, ki=kp / 10, i_max=np.array([2.0, 2.0, 2.0, 1.0, 1.0, 1.0]))
    values.update(gains)
    pid = ctl.PIDParams.create(**values, dt=dt, vehicle=vehicle, dofs=ctl.FEELHIPPO_DOFS, dtype=dtype)
    return ctl.ControllerParams.create(pid=pid, thrusters=vehicle.thrusters)


def mission_7_1(dtype: Any = None) -> Mission:
    dtype = dtype or jnp.result_type(float)
    return Mission(G0=jnp.asarray([0.0, 0.0, 5.0], dtype), G_vel=jnp.asarray([0.1, 0.0, 0.0], dtype),
                   obstacles=jnp.zeros((0, 3), dtype), obstacle_radius=jnp.zeros((0,), dtype), yaw_from_motion=False)


def mission_7_2(dtype: Any = None) -> Mission:
    dtype = dtype or jnp.result_type(float)
    return Mission(G0=jnp.asarray([0.0, 0.0, 5.0], dtype), G_vel=jnp.asarray([0.1, 0.0, 0.0], dtype),
                   obstacles=jnp.asarray([[12.0, 0.3, 5.0]], dtype), obstacle_radius=jnp.asarray([1.0], dtype),
                   yaw_from_motion=True)


# The four comms settings of issue 4 (each isolates one effect) and a TDMA one.
COMMS_SETTINGS = {
    "perfect": dict(),
    "delay 1 s": dict(delay_s=1.0, dead_reckoning=1.0),  # a modem scheme extrapolates its stale fixes
    "delay 1 s, no dead reckoning": dict(delay_s=1.0),
    "dropout 20 %": dict(dropout=0.2),
    "range noise 0.5 m": dict(range_sigma=0.5),
    "TDMA 0.4 s slots": dict(slot_s=0.4, dead_reckoning=1.0),  # each fix is up to 2 s old: extrapolated
}


def comms_setting(name: str, dt: float, dtype: Any = None) -> CommsParams:
    """One of :data:`COMMS_SETTINGS`; the ring buffer holds 1.5 s of history (fixed, so all
    settings share one compiled rollout). "delay 1 s" extrapolates the delayed fixes by dead
    reckoning (:mod:`hippojax.swarm.comms`); "delay 1 s, no dead reckoning" uses them as they come."""
    if name not in COMMS_SETTINGS:
        raise KeyError(f"unknown comms setting {name!r}; choose from {sorted(COMMS_SETTINGS)}")
    return CommsParams.create(**COMMS_SETTINGS[name], history=int(round(1.5 / dt)) + 1, dtype=dtype)


class ScenarioSpec:
    """A scenario: ``world`` (hippojax.sim.World), ``eta0`` (N, 6), ``key``, ``steps`` and name."""

    def __init__(self, name: str, world: Any, eta0: Any, key: Any, steps: int):
        self.name, self.world, self.eta0, self.key, self.steps = name, world, eta0, key, steps


def _build(name: str, mission: Mission, eta0: np.ndarray, duration: float, dt: float, comms: str, seed: int,
           dtype: Any, swarm: SwarmParams | None) -> ScenarioSpec:
    from hippojax.sim import World  # sim composes swarm; import lazily to keep swarm below sim

    dtype = dtype or jnp.result_type(float)
    from hippojax import vehicles

    vehicle = vehicles.feelhippo(dtype)
    world = World(vehicle=vehicle, control=feelhippo_controller(vehicle, dt, dtype),
                  swarm=swarm if swarm is not None else SwarmParams.create(dtype=dtype), mission=mission,
                  comms=comms_setting(comms, dt, dtype), dt=jnp.asarray(dt, dtype))
    return ScenarioSpec(name, world, jnp.asarray(eta0, dtype), jax.random.key(seed), int(round(duration / dt)))


def swarm_7_1(*, duration: float = 120.0, dt: float = 0.05, comms: str = "perfect", seed: int = 0,
              dtype: Any = None, swarm: SwarmParams | None = None, eta0: Any = None) -> ScenarioSpec:
    """§7.1: scattered start -> regular pentagon in a sphere moving on a straight line."""
    eta0 = SCATTERED_7_1 if eta0 is None else eta0
    return _build("7.1 swarm control", mission_7_1(dtype), eta0, duration, dt, comms, seed, dtype, swarm)


def swarm_7_2(*, duration: float = 240.0, dt: float = 0.05, comms: str = "perfect", seed: int = 0,
              dtype: Any = None, swarm: SwarmParams | None = None, eta0: Any = None) -> ScenarioSpec:
    """§7.2: §7.1 plus a spherical obstacle on the path; yaw from the direction of motion."""
    eta0 = SCATTERED_7_1 if eta0 is None else eta0
    return _build("7.2 swarm obstacle avoidance", mission_7_2(dtype), eta0, duration, dt, comms, seed, dtype, swarm)


def local_minimum(*, duration: float = 120.0, dt: float = 0.05, comms: str = "perfect", seed: int = 0,
                  dtype: Any = None, swarm: SwarmParams | None = None) -> ScenarioSpec:
    """§6.1's known drawback: the symmetric line start of :data:`LINE_SYMMETRIC` under §7.1."""
    return _build("local minimum (line start)", mission_7_1(dtype), LINE_SYMMETRIC, duration, dt, comms, seed, dtype,
                  swarm)


class TransportSpec:
    """A §7.3 scenario: ``world`` (hippojax.sim.TransportWorld), ``qs0`` (K, 7+n) initial I-AUV
    coordinates, ``key``, ``steps``, name, and ``iauv`` (the hippojax.vehicles.IAUV)."""

    def __init__(self, name: str, world: Any, qs0: Any, key: Any, steps: int, iauv: Any):
        self.name, self.world, self.qs0, self.key, self.steps, self.iauv = name, world, qs0, key, steps, iauv


def transport_7_3(*, duration: float = 100.0, dt: float = 0.01, comms: str = "perfect", seed: int = 0,
                  dtype: Any = None, params: Any = None, method: str = "semi_implicit_euler",
                  current: Any = (0.0, 0.0, 0.0), obstacle: Any = (4.0, 0.9, 5.0),
                  compensation: str = "iauv+load", pid_options: dict | None = None) -> TransportSpec:
    """§7.3: four I-AUVs at the corners of a plate carry it past a spherical obstacle
    (:mod:`hippojax.swarm.transport` for every number). Baumgarte gains alpha = beta = 10 1/s
    (assumed: the closed-chain tests' values; beta dt = 0.1 at dt = 0.01 s).

    ``compensation``, the model of each PID's hydrostatic compensation (5.29)
    (:func:`hippojax.swarm.transport.iauv_hydrostatics`): "vehicle" (the vehicle alone, as
    before issue 4's fix), "iauv" (vehicle + arm in its initial posture), "iauv+load" (also a
    K-th of the plate's weight and buoyancy at the gripper)."""
    from hippojax import vehicles
    from hippojax.dynamics.multibody import closed
    from hippojax.sim import TransportWorld

    from . import transport as tr

    dtype = dtype or jnp.result_type(float)
    robot = vehicles.iauv(dtype)
    mission, qs0 = tr.mission_7_3(robot.multibody, robot.arm, obstacle=obstacle, dtype=dtype)
    chain = closed.ClosedChain(robot=robot.multibody, obj=tr.object_plate(dtype), R_g=mission.R_g, p_g=mission.p_g,
                               alpha=jnp.asarray(10.0, dtype), beta=jnp.asarray(10.0, dtype))
    choices = ("vehicle", "iauv", "iauv+load")
    if compensation not in choices:
        raise ValueError(f"transport_7_3: compensation must be one of {choices}, got {compensation!r}")
    hydro = None
    if compensation != "vehicle":
        obj = chain.obj
        share = (obj.weight[0] / qs0.shape[0], obj.buoyancy[0] / qs0.shape[0]) if compensation == "iauv+load" else (
            0.0, 0.0)
        hydro = tr.iauv_hydrostatics(robot.multibody, qs0[0, 7:], load=share)  # the four start alike
    pid = tr.iauv_pid(robot.vehicle, dt, dtype, hydrostatics=hydro, **(pid_options or {}))
    world = TransportWorld(
        chain=chain, pid=pid, wrench_max=robot.wrench_max,
        clik=ctl.ClikParams.create(robot.multibody, robot.arm, dt=dt, dtype=dtype),
        params=params if params is not None else tr.transport_params(dtype),
        mission=mission, comms=comms_setting(comms, dt, dtype), current=jnp.asarray(current, dtype),
        dt=jnp.asarray(dt, dtype), method=method,
    )
    return TransportSpec("7.3 cooperative transport", world, qs0, jax.random.key(seed), int(round(duration / dt)),
                         robot)
