"""§7.3 cooperative transport: four I-AUVs at the corners of a rigid object carry it past a
spherical obstacle (thesis §7.3, potentials of §6.2, control of §5.1.3 and §6.3).

The thesis gives no numbers for §7.3 (Figs. 7.16-7.23 are images); our choices, written here:

* object: a 0.8 m x 0.8 m x 0.05 m plate (:func:`object_plate`), gripped at its four corners,
  below the vehicles (the arms reach forward and down, Fig. 5.6); slightly heavy in water.
* vehicles: the project's I-AUV (``hippojax.vehicles.iauv()``), one on each corner's diagonal,
  facing the object's centre (yaw 225, 315, 45, 135 deg), their grippers at b = (0.40, 0, 0.25) m:
  the arms' initial posture comes from the inverse differential kinematics with the null-space
  manipulability gradient (:func:`initial_arm_posture`, "computed by the inverse differential
  kinematics algorithm to avoid singularity positions", §7.3).
* mission: the object's goal G_d(t) starts at the object's initial centre (0, 0, 5) m and moves
  north at 0.1 m/s (the speed of §7.1-7.2); the spherical obstacle, radius 0.5 m, stands
  across the path at (4.0, 0.9, 5.0) m, at the plate's depth: the group (bounding radius 1.17 m)
  cannot pass without turning aside. 0.9 m off the line (not §7.2's 0.3 m): with 0.3 m the
  obstacle's push is nearly opposite to the goal's pull and the group creeps sideways for a
  minute, close to the symmetric local minimum of §6.1.

The planner (Fig. 6.7), written once for the group and once per vehicle:

* object (the moving goal past the obstacle): v_obj = k_ff dG_d/dt + sat(k_v F_obj), with
  F_obj = F_att(x_obj - G_d) (6.3)-(6.5) + F_obstacle of the object's bounding sphere (6.20)-(6.21),
  the distance measured from the group's bounding radius (object and vehicles) to the obstacle's
  surface; its integral is the object's planned position p_obj,d(t) (orientation held). The
  object's position comes from each vehicle's own gripper (the grasp is rigid: x_obj = p_e - R_o p_g),
  so no message is needed for it; the mean of the four (equal up to the constraint drift) is used.
* vehicle i: v_i = v_obj + sat(k_v F_i), F_i = F_att(x_i - slot_i) towards its place around the
  planned object + workspace (6.16)-(6.17) and arm collision (6.18)-(6.19) on x_i - x_ee,i +
  vehicle collision (6.13)-(6.14) on what it knows of the others (comms) + its own obstacle term.
  Desired roll and pitch 0, yaw held (the angular controllers of Figs. 7.18-7.21).
* arm i: CLIK (:mod:`hippojax.control`) towards the planned object's grasp frame i.

The vehicles' PID (5.28)-(5.29), :func:`iauv_pid`: its hydrostatic compensation is that of the
whole I-AUV, the manipulator "assimilated to a static element fixed to the body-vehicle" (§5.1.3):
vehicle + arm in its initial posture + a quarter of the plate's weight and buoyancy at the gripper
(:func:`iauv_hydrostatics`; the vehicle's own g(eta) alone left the arm's 0.5 N m nose-down moment
to the PID). Its roll, pitch and yaw loops run at the hydrostatic frequency (:data:`W_ATTITUDE`),
its integral clamps are sized from the grasp loads measured on the run (:data:`IAUV_I_MAX`).

Workspace bounds (assumed). The thesis measures (6.16)-(6.17) from the vehicle to the end
effector, with R_max "the maximum extension of the robotic arm". Measured from the vehicle's
origin that bound does not keep the arm off its elbow singularity: the arm's mount sits 0.16 m
from the origin, and with R_max = 0.55 m every arm ran straight (shoulder-wrist 0.300 m, sigma_min
of its Jacobian 1e-5 to 3e-6) while the group turned around the obstacle, at a vehicle-gripper
distance of only 0.49 m; there the manipulability's Cholesky of J J^T fails in float32 and the run
went non-finite. So the workspace force acts on the arm's own extension, the wrist centre's
distance from the shoulder (:func:`arm_extension`, at most d_3 + d_5 = 0.30 m with the elbow
straight, 0.258 m at the start): R_max = 0.28 m (the elbow at least ~40 deg from straight), with a
stiff saturated pull beyond it (k_WS = 2000, f_ws_max = 5: the pull saturates 5 mm past R_max;
the vehicles' PID lags it by < 1 cm). The arm collision (6.18)-(6.19) keeps its thesis form, on
the vehicle-gripper distance: R_min = 0.25 m keeps the gripper off the hull (radius 0.105 m) with
room for the wrist.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax import control as ctl
from hippojax.dynamics import VehicleParams, quat_from_euler, rotation_matrix, rotation_matrix_from_quat
from hippojax.dynamics import arm as _arm
from hippojax.dynamics import multibody as mb
from hippojax.types import Array, check_leaves, pytree_dataclass

from . import potentials as pot
from .planner import saturate_velocity
from .potentials import SwarmParams

__all__ = ["TransportParams", "TransportMission", "TransportPlannerState", "K_VEHICLES", "GRIPPER_B",
           "PLATE_SIZE", "object_plate", "initial_arm_posture", "iauv_hydrostatics", "W_ATTITUDE", "IAUV_I_MAX",
           "iauv_pid", "mission_7_3", "transport_params",
           "object_pose_from_grippers", "arm_extension", "object_velocity", "vehicle_velocity",
           "transport_planner_init", "transport_planner_step", "box_clearance", "transport_summary", "SETTLE_TOLERANCE",
           "attitude_summary"]

K_VEHICLES = 4
# assumed: the gripper's position in the body frame at the start (module doc), m
GRIPPER_B = (0.40, 0.0, 0.25)
# assumed: the plate's size, m
PLATE_SIZE = (0.8, 0.8, 0.05)
# "settled": the object within 5 cm of its goal (the §7.1 tolerance of issue 4, applied to the object)
SETTLE_TOLERANCE = 0.05


@pytree_dataclass
class TransportParams:
    """Gains of §7.3 (all () arrays except ``swarm``).

    swarm: SwarmParams for the shared potentials (k_WS, R_min, R_max, f_ws_max, k_RA, k_c, d_c,
      k_O, d_O, k_v, v_max, k_ff).  k_obj: attraction of the object to G_d(t) (6.3).
    k_slot: attraction of each vehicle to its place around the planned object (6.3).
    """

    swarm: SwarmParams
    k_obj: Array
    k_slot: Array


@pytree_dataclass
class TransportMission:
    """What the group is asked to do, in n.

    G0: (3,) the object's goal at t = 0, m.  G_vel: (3,) its constant velocity, m/s.
    quat_obj: (4,) the object's desired attitude (held), wxyz.
    obstacles: (M, 3) sphere centres, m.  obstacle_radius: (M,) m.
    group_radius: () bounding radius of object + vehicles about the object's centre, m.
    object_half: (3,) the object's half extents (a box), m.
    slots: (K, 3) each vehicle's place in the object frame, m.  yaw: (K,) desired yaws, rad.
    R_g: (K, 3, 3), p_g: (K, 3): the grasps (gripper frames in the object frame).
    b_p_shoulder: (3,) the arm's shoulder (DH frame 1's origin) in the body frame, m.
    wrist_offset: () the gripper's distance from the wrist centre along its z axis (DH d_n), m.
    """

    G0: Array
    G_vel: Array
    quat_obj: Array
    obstacles: Array
    obstacle_radius: Array
    group_radius: Array
    object_half: Array
    slots: Array
    yaw: Array
    R_g: Array
    p_g: Array
    b_p_shoulder: Array
    wrist_offset: Array


@pytree_dataclass
class TransportPlannerState:
    """p_obj: (3,) the object's planned position, m.  eta_d: (K, 6) the vehicles' references."""

    p_obj: Array
    eta_d: Array


def object_plate(dtype: Any = None) -> mb.MultibodyParams:
    """The carried object (module doc): a 0.8 x 0.8 x 0.05 m plate as a free body with its own
    hydrodynamics. Every value is assumed, from the plate's shape:

    * mass 12 kg (an 8 mm aluminium plate with stiffeners), 2 % heavy in water;
    * inertia of a thin plate: m (a^2 + t^2) / 12 about x and y, m a^2 / 6 about z;
    * added mass of a disc of the same area (r = a / sqrt(pi)): heave (8/3) rho r^3, roll and pitch
      (16/45) rho r^5; edge-on surge and sway 1 kg, yaw 0.05 kg m^2 (thin plate);
    * drag 1/2 rho C_D A: edge-on C_D 1.2 on a x t, broadside C_D 1.9 on a^2 (flat plate), small
      linear terms for the creeping regime.
    """
    dtype = dtype or jnp.result_type(float)
    rho, a, t, m = 1025.0, PLATE_SIZE[0], PLATE_SIZE[2], 12.0
    r = a / np.sqrt(np.pi)
    heave, rot = 8.0 / 3.0 * rho * r**3, 16.0 / 45.0 * rho * r**5
    q_edge, q_flat = 0.5 * rho * 1.2 * a * t, 0.5 * rho * 1.9 * a * a
    veh = VehicleParams.from_fossen(
        mass=m, r_g=(0.0, 0.0, 0.0),
        inertia=np.diag([m * (a * a + t * t) / 12, m * (a * a + t * t) / 12, m * a * a / 6]),
        M_A=np.diag([1.0, 1.0, heave, rot, rot, 0.05]),
        D_lin=np.diag([2.0, 2.0, 10.0, 1.0, 1.0, 0.5]),
        D_quad=np.diag([q_edge, q_edge, q_flat, 0.5 * rho * 1.9 * a**5 / 32, 0.5 * rho * 1.9 * a**5 / 32, 0.5]),
        buoyancy=0.98 * m * 9.81, r_b=(0.0, 0.0, 0.0), g=9.81, dtype=dtype,
    )
    return mb.MultibodyParams.from_vehicle_arm(veh)


@partial(jax.jit, static_argnames=("iters",))
def initial_arm_posture(arm: _arm.ArmParams, b_p_target: Array, q_guess: Array, k0: Array, iters: int = 400) -> Array:
    """The arm's starting joint angles (n,): position-only CLIK of the fixed-base arm towards
    b_p_target (3,) in the body frame, with the null-space motion up the manipulability
    gradient (5.8)-(5.10) and DLS (5.11), in ``iters`` steps of 0.05 s from q_guess."""

    def body(_, q):
        T = _arm.forward_kinematics_b(arm, q)
        J = arm.b_R_0 @ _arm.jacobian(arm, q)[:3]
        J_inv = _arm.dls_inverse(J, jnp.asarray(0.01, q.dtype))
        qd = J_inv @ (2.0 * (b_p_target - T[:3, 3])) + _arm.null_space_projector(J) @ (
            k0 * _arm.manipulability_gradient(arm, q))
        return _arm.clamp_to_limits(arm, q + 0.05 * qd)

    return jax.lax.fori_loop(0, iters, body, q_guess)


def iauv_hydrostatics(robot: mb.MultibodyParams, q_arm: Array, load: Any = (0.0, 0.0)) -> dict[str, Array]:
    """The weight and buoyancy of one whole I-AUV as one rigid body: vehicle + arm frozen at
    ``q_arm`` (n,) + a load hanging from the gripper, in the vehicle's body frame.

    Thesis §5.1.3: "when the AUV is moving, the manipulator is assimilated to a static element
    fixed to the body-vehicle"; the compensation of (5.29) is the force "opposite to the
    resultant force between the weight and buoyancy" of that whole. All weights are parallel, so
    W r_g = sum_i W_i r_g,i (and B r_b likewise) makes g(eta) of (1.24) with these four numbers
    equal, for any attitude, to the sum of every body's restoring wrench at the vehicle's origin:
    exact while the arm stays at ``q_arm``.

    Args:
      robot: the I-AUV's MultibodyParams.  q_arm: (n,) joint angles, rad.
      load: [weight, buoyancy] (N) applied at the gripper's grasp point, e.g. a K-th of a
        carried object's (an equal share: the K grasp points of §7.3 are symmetric about the
        object's centre, so K equal forces balance the object's weight without a moment).

    Returns:
      dict weight, buoyancy (N), r_g, r_b ((3,) m in b), as :meth:`PIDParams.create` takes them.
    """
    dtype = robot.weight.dtype
    q = jnp.concatenate([jnp.zeros(3, dtype), jnp.asarray([1.0, 0.0, 0.0, 0.0], dtype), jnp.asarray(q_arm, dtype)])
    R, p = mb.body_transforms(robot, q)  # body frames in b (the base at the origin, level)
    cg = p + jnp.einsum("nij,nj->ni", R, robot.r_g)
    cb = p + jnp.einsum("nij,nj->ni", R, robot.r_b)
    grip = mb.end_effector_pose(robot, q)[:3, 3]
    w_l, b_l = (jnp.asarray(v, dtype) for v in load)
    W = jnp.sum(robot.weight) + w_l
    B = jnp.sum(robot.buoyancy) + b_l
    return dict(weight=W, buoyancy=B, r_g=(robot.weight @ cg + w_l * grip) / W,
                r_b=(robot.buoyancy @ cb + b_l * grip) / B)


# The I-AUV PID's attitude loops and integral clamps (assumed; numbers measured on the §7.3 run
# of tests/swarm/test_transport.py, 70 s at dt = 0.02 s, before the fix of issue 4):
# * W_ATTITUDE: the compensation of (5.29) cancels the I-AUV's hydrostatic roll/pitch stiffness
#   k_h = W z_g - B z_b = 4.2 N m/rad (vehicle, arm and a quarter of the plate), so a roll/pitch
#   loop at the translational w = 0.8 rad/s (kp = m* w^2 = 0.37-0.44 N m/rad) was ten times softer
#   than the vehicle left alone: the arm's and the grasp's moments (0.5 N m) tipped every vehicle
#   to -0.4 rad, where the compensation alone passed the 1 N m pitch limit, the command sat on it
#   (88-96 % of the time) and, with no feedback damping left, two vehicles rang at the metacentric
#   frequency (0.37 Hz, 0.06-0.12 rad). 2.5 rad/s is that hydrostatic frequency sqrt(k_h / m*)
#   (2.5-2.7 rad/s): the loop gives back the stiffness it removes, critically damped. Yaw gets the
#   same: the grasp's internal forces load it with 0.25-0.29 N m, 0.3 rad of error at kp = 0.8.
# * IAUV_I_MAX: what is left after the compensation, the grasp's internal forces, needed integral
#   terms of up to 0.20 (roll), 0.16 (pitch) and 0.29 N m (yaw) with the clamp lifted; i_max = 1 rad s
#   lets ki i_max = kp / 10 reach 0.36-0.79 N m, about twice that. The translational clamps (2 m s,
#   up to 3.4-4.8 N) were not reached (0.5 m s at most).
W_ATTITUDE = 2.5
IAUV_I_MAX = (2.0, 2.0, 2.0, 1.0, 1.0, 1.0)


def iauv_pid(vehicle: VehicleParams, dt: float, dtype: Any = None, w: float = 0.8, *,
             hydrostatics: dict[str, Array] | None = None, i_max: Any = IAUV_I_MAX,
             w_attitude: float = W_ATTITUDE) -> ctl.PIDParams:
    """6-DOF PID (5.28)-(5.29) of each I-AUV (assumed: the §7.1 design per DOF, kp = m* w^2,
    kd = 2 m* w - D_lin (critical damping), ki = kp / 10, with m* the vehicle's own rigid + added
    inertia; w = 0.8 rad/s in x, y, z because the vehicle carries a quarter of the plate through its
    arm, ``w_attitude`` in roll, pitch and yaw, and the clamps ``i_max``: :data:`W_ATTITUDE`,
    :data:`IAUV_I_MAX` for why).

    ``hydrostatics`` (:func:`iauv_hydrostatics`) is the model of the compensation tau_comp of
    (5.29); None: the vehicle's own W, B, r_g, r_b (which leaves the arm's and the load's moments
    to the integral)."""
    m_star = np.diag(np.asarray(vehicle.M))
    wv = np.array([w, w, w, w_attitude, w_attitude, w_attitude])
    kp = m_star * wv**2
    kd = np.maximum(2 * m_star * wv - np.diag(np.asarray(vehicle.D_lin)), 0.0)
    model = dict(vehicle=vehicle) if hydrostatics is None else hydrostatics
    return ctl.PIDParams.create(kp=kp, kd=kd, ki=kp / 10, i_max=i_max, dt=dt, dofs=ctl.ALL_DOFS, dtype=dtype,
                                **model)


def transport_params(dtype: Any = None, **overrides: Any) -> TransportParams:
    """The §7.3 gains (assumed; module doc for the workspace bounds). ``overrides`` go to
    SwarmParams, except k_obj and k_slot."""
    dtype = dtype or jnp.result_type(float)
    k_obj = overrides.pop("k_obj", 1.0)
    k_slot = overrides.pop("k_slot", 2.0)
    sw = dict(R_min=0.25, R_max=0.28, k_WS=2000.0, f_ws_max=5.0, k_RA=0.05, k_c=1.0, d_c=1.0, k_O=0.5, d_O=1.0,
              k_v=0.2, v_max=0.3, k_ff=1.0)
    sw.update(overrides)
    out = TransportParams(swarm=SwarmParams.create(dtype=dtype, **sw), k_obj=jnp.asarray(k_obj, dtype),
                          k_slot=jnp.asarray(k_slot, dtype))
    check_leaves(out)
    return out


def mission_7_3(robot: mb.MultibodyParams, arm: _arm.ArmParams, *, obstacle: Any = (4.0, 0.9, 5.0),
                obstacle_radius: float = 0.5, dtype: Any = None) -> tuple[TransportMission, Array]:
    """The §7.3 mission and the I-AUVs' initial coordinates (K, 7+n) (module doc)."""
    dtype = dtype or jnp.result_type(float)
    q_arm = initial_arm_posture(arm, jnp.asarray(GRIPPER_B, dtype), jnp.asarray([0.2, 0.4, -0.2, 0.9, 0.1, 0.5, 0.0],
                                                                                   dtype), jnp.asarray(0.5, dtype))
    p_ee_b = np.asarray(_arm.forward_kinematics_b(arm, q_arm)[:3, 3])
    centre = np.array([0.0, 0.0, 5.0])  # the plate's centre
    half = np.asarray(PLATE_SIZE) / 2
    corner_r = float(np.hypot(half[0], half[1]))
    qs, yaws = [], []
    for k in range(K_VEHICLES):
        theta = 5 * np.pi / 4 + k * np.pi / 2  # corner bearings SW, SE, NE, NW (k = 0..3)
        yaw = np.arctan2(np.sin(theta + np.pi), np.cos(theta + np.pi))  # facing the centre
        u = np.array([np.cos(theta), np.sin(theta), 0.0])
        R = np.asarray(rotation_matrix(jnp.asarray([0.0, 0.0, yaw])))
        x_v = centre + corner_r * u - R @ p_ee_b  # its gripper on the corner
        quat = quat_from_euler(jnp.asarray([0.0, 0.0, yaw], dtype))
        qs.append(jnp.concatenate([jnp.asarray(x_v, dtype), quat, q_arm]))
        yaws.append(yaw)
    qs = jnp.stack(qs)
    T = jax.vmap(lambda q: mb.end_effector_pose(robot, q))(qs)
    q_obj = jnp.concatenate([jnp.mean(T[:, :3, 3], axis=0), jnp.asarray([1.0, 0.0, 0.0, 0.0], dtype)])
    R_g, p_g = mb.closed.grasps_from(robot, qs, q_obj)
    slots = qs[:, :3] - q_obj[None, :3]  # object frame = n at the start
    # bounding radius of the group: the farthest hull end (0.175 m beyond the origin) from the centre
    group_r = jnp.max(jnp.linalg.norm(slots, axis=1)) + 0.175
    a, al, d = np.asarray(arm.a), np.asarray(arm.alpha), np.asarray(arm.d)
    if a[0] != 0 or a[-1] != 0 or al[-1] != 0:
        raise ValueError("mission_7_3: the arm-extension measure needs a_1 = a_n = 0 and alpha_n = 0 "
                         f"(a wrist centre on the gripper's z axis), got a={a}, alpha={al}")
    b_p_shoulder = np.asarray(arm.b_p_0) + np.asarray(arm.b_R_0) @ np.array([0.0, 0.0, d[0]])
    m = TransportMission(
        G0=q_obj[:3], G_vel=jnp.asarray([0.1, 0.0, 0.0], dtype), quat_obj=q_obj[3:],
        obstacles=jnp.asarray([obstacle], dtype), obstacle_radius=jnp.asarray([obstacle_radius], dtype),
        group_radius=group_r, object_half=jnp.asarray(half, dtype), slots=slots,
        yaw=jnp.asarray(yaws, dtype), R_g=R_g, p_g=p_g, b_p_shoulder=jnp.asarray(b_p_shoulder, dtype),
        wrist_offset=jnp.asarray(d[-1], dtype),
    )
    return m, qs


def object_pose_from_grippers(m: TransportMission, T_e: Array) -> tuple[Array, Array]:
    """Each vehicle's estimate of the object from its own gripper. T_e: (K, 4, 4) in n.

    Returns:
      p_obj (K, 3) m, R_obj (K, 3, 3): R_o = R_e R_g^T, p_o = p_e - R_o p_g.
    """
    R_o = jnp.einsum("kij,klj->kil", T_e[:, :3, :3], m.R_g)
    return T_e[:, :3, 3] - jnp.einsum("kij,kj->ki", R_o, m.p_g), R_o


def arm_extension(m: TransportMission, qs: Array, T_e: Array) -> Array:
    """Each arm's extension vector, wrist centre minus shoulder, in n: (K, 3) m.

    qs: (K, 7+n) I-AUV coordinates; T_e: (K, 4, 4) gripper poses in n. The shoulder is DH frame
    1's origin (fixed on the vehicle), the wrist centre the gripper moved back by d_n along its z
    axis. Its length is the elbow's reach, |S - W| <= d_3 + d_5 (0.30 m), reached with the elbow
    straight: the singularity that the workspace bound keeps the arm from (module doc).
    """
    R_b = jax.vmap(rotation_matrix_from_quat)(qs[:, 3:7])
    shoulder = qs[:, :3] + R_b @ m.b_p_shoulder
    wrist = T_e[:, :3, 3] - m.wrist_offset * T_e[:, :3, 2]
    return wrist - shoulder


def object_velocity(p: TransportParams, m: TransportMission, x_obj: Array, t: Array) -> Array:
    """The object's desired velocity (3,) m/s at its position x_obj (3,) (module doc)."""
    G = m.G0 + m.G_vel * t
    F = pot.attractive_force(x_obj - G, p.k_obj)
    obs = jax.vmap(lambda c, r: pot.obstacle_force(p.swarm, x_obj - c, r + m.group_radius))(m.obstacles,
                                                                                            m.obstacle_radius)
    F = F + jnp.sum(obs, axis=0)
    return p.swarm.k_ff * m.G_vel + saturate_velocity(p.swarm.k_v * F, p.swarm.v_max)


def vehicle_velocity(p: TransportParams, m: TransportMission, x_i: Array, slot_i: Array, x_ee_i: Array, ext_i: Array,
                     rel_i: Array, others: Array, v_obj: Array) -> Array:
    """One vehicle's desired velocity (3,) m/s.

    Args:
      x_i: (3,) own position.  slot_i: (3,) its place around the planned object, in n.
      x_ee_i: (3,) own gripper position.  ext_i: (3,) own arm's extension (:func:`arm_extension`).
      rel_i: (K, 3) known x_j - x_i.  others: (K,) 1 for j != i.  v_obj: (3,) the object's planned velocity.
    """
    sw = p.swarm
    F = pot.attractive_force(x_i - slot_i, p.k_slot)
    # workspace (6.16)-(6.17) on the arm's own extension (shoulder - wrist: the vehicle moves the
    # shoulder), arm collision (6.18)-(6.19) on the vehicle-gripper distance (module doc)
    F = F + pot.workspace_force(sw, -ext_i) + pot.arm_collision_force(sw, x_i - x_ee_i)
    F = F + jnp.sum(jax.vmap(lambda d: pot.collision_force(sw, d))(-rel_i) * others[:, None], axis=0)
    F = F + jnp.sum(jax.vmap(lambda c, r: pot.obstacle_force(sw, x_i - c, r))(m.obstacles, m.obstacle_radius), axis=0)
    return v_obj + saturate_velocity(sw.k_v * F, sw.v_max)


def transport_planner_init(m: TransportMission, eta0: Array) -> TransportPlannerState:
    """Plan from the goal's start and the vehicles' initial poses (K, 6), roll and pitch levelled."""
    return TransportPlannerState(p_obj=m.G0, eta_d=eta0.at[:, 3:5].set(0.0).at[:, 5].set(m.yaw))


def transport_planner_step(p: TransportParams, m: TransportMission, s: TransportPlannerState, x_obj: Array,
                           x_v: Array, x_ee: Array, ext: Array, rel: Array, t: Array, dt: Array):
    """One planner tick.

    Args:
      x_obj: (3,) the object's (estimated) position.  x_v: (K, 3) vehicle positions.
      x_ee: (K, 3) gripper positions.  ext: (K, 3) arm extensions (:func:`arm_extension`).
      rel: (K, K, 3) known x_j - x_i.  t, dt: () s.

    Returns:
      p_obj_d (3,), v_obj_d (3,), eta_d (K, 6), eta_d_dot (K, 6), next state.
    """
    n = x_v.shape[0]
    v_obj = object_velocity(p, m, x_obj, t)
    R_o = rotation_matrix_from_quat(m.quat_obj)
    slots = s.p_obj[None, :] + m.slots @ R_o.T
    others = 1.0 - jnp.eye(n, dtype=x_v.dtype)
    v = jax.vmap(vehicle_velocity, in_axes=(None, None, 0, 0, 0, 0, 0, 0, None))(p, m, x_v, slots, x_ee, ext, rel,
                                                                                  others, v_obj)
    eta_d_dot = jnp.concatenate([v, jnp.zeros((n, 3), v.dtype)], axis=1)
    nxt = TransportPlannerState(p_obj=s.p_obj + dt * v_obj, eta_d=s.eta_d + dt * eta_d_dot)
    return s.p_obj, v_obj, s.eta_d, eta_d_dot, nxt


def box_clearance(centre: Array, R: Array, half: Array, c: Array, r: Array) -> Array:
    """Distance (m) from a sphere (centre c (3,), radius r) to a box (centre (3,), n_R_box (3, 3),
    half extents (3,)); negative when they overlap."""
    local = R.T @ (c - centre)
    nearest = jnp.clip(local, -half, half)
    return pot.safe_norm(local - nearest) - r


def transport_summary(p: TransportParams, m: TransportMission, t: Array, q_obj: Array, x_v: Array, x_ee: Array,
                      psi: Array, tau: Array, dt: Array, arm_ext: Array) -> dict[str, Array]:
    """Metrics of one §7.3 run.

    Args:
      t: (T,) s.  q_obj: (T, 7) object pose.  x_v: (T, K, 3) vehicles.  x_ee: (T, K, 3) grippers.
      psi: (T, K, 6) closed-chain constraint violation [m, rad].  tau: (T-1, K, 6+n) commands.
      arm_ext: (T, K) arm extensions |wrist - shoulder| (:func:`arm_extension`), m.

    Returns: final/max object position error to G_d(t) (m), final object attitude error (rad),
      minimum obstacle clearance of the object (box) and of the vehicles (centre to surface), the
      end-effector distance's min and max (m), the constraint drift (max |psi| position m,
      rotation rad), control effort (integral of |tau|^2, N^2 s + (N m)^2 s), settling time of
      the object error below :data:`SETTLE_TOLERANCE` (s), and the error series.
    """
    G = m.G0[None] + m.G_vel[None] * t[:, None]
    err = pot.safe_norm(q_obj[:, :3] - G)
    qe = jax.vmap(lambda q: ctl.quaternion_error(q, m.quat_obj))(q_obj[:, 3:7])
    att = pot.safe_norm(qe)
    R_o = jax.vmap(rotation_matrix_from_quat)(q_obj[:, 3:7])
    obj_clear = jax.vmap(lambda c, r: jax.vmap(lambda pc, Rc: box_clearance(pc, Rc, m.object_half, c, r))(
        q_obj[:, :3], R_o))(m.obstacles, m.obstacle_radius)
    veh_clear = pot.safe_norm(x_v[:, :, None, :] - m.obstacles[None, None]) - m.obstacle_radius[None, None]
    d_ee = pot.safe_norm(x_v - x_ee)
    above = err >= SETTLE_TOLERANCE
    last = jnp.max(jnp.where(above, jnp.arange(err.shape[0]), -1))
    settle = jnp.where(above[-1], jnp.inf, t[jnp.clip(last + 1, 0, err.shape[0] - 1)])
    return dict(
        final_object_error=err[-1], max_object_error=jnp.max(err), final_object_attitude_error=att[-1],
        max_object_attitude_error=jnp.max(att),
        min_object_clearance=jnp.min(obj_clear, initial=jnp.inf), min_vehicle_clearance=jnp.min(veh_clear,
                                                                                                initial=jnp.inf),
        min_ee_distance=jnp.min(d_ee), max_ee_distance=jnp.max(d_ee),
        max_drift_position=jnp.max(pot.safe_norm(psi[..., :3])),
        max_drift_rotation=jnp.max(pot.safe_norm(psi[..., 3:])),
        control_effort=jnp.sum(tau * tau) * dt, settling_time=settle, object_error=err,
        max_arm_extension=jnp.max(arm_ext), min_arm_extension=jnp.min(arm_ext),
    )


def attitude_summary(t: Any, rpy: Any, yaw_d: Any, *, window: float = 20.0, start: float = 20.0,
                     smooth: float = 5.0) -> dict[str, np.ndarray]:
    """How well the I-AUVs hold their attitude (desired roll = pitch = 0, yaw held), per vehicle.

    Host-side (NumPy) post-processing of a rollout. Args: t (T,) s; rpy (T, K, 3) roll, pitch,
    yaw, rad; yaw_d (K,) desired yaws, rad. ``window``: the last seconds that count as steady;
    ``start``: the oscillation is measured from this time on (after the start transient; from
    the last ``window`` when the run is shorter);
    ``smooth``: the length of the centred moving mean removed before measuring it, s.

    Returns (each (K,), rad): steady_roll, steady_pitch (means over the last ``window``),
    max_abs_roll, max_abs_pitch (whole run), pitch_oscillation, roll_oscillation (half the
    peak-to-peak of the angle minus its moving mean, from ``start`` on), max_yaw_error.
    """
    t, rpy = np.asarray(t), np.asarray(rpy)
    dt = float(t[1] - t[0])
    n = max(int(round(smooth / dt)), 1)

    def detrended(a):
        pad = np.pad(a, ((n // 2, n - 1 - n // 2), (0, 0)), mode="edge")
        c = np.cumsum(np.concatenate([np.zeros((1, a.shape[1])), pad]), axis=0)
        return a - (c[n:] - c[:-n]) / n

    # a run shorter than start + window measures the oscillation over its last window
    last, late = t >= t[-1] - window, t >= min(start, max(float(t[-1]) - window, float(t[0])))
    e_yaw = np.angle(np.exp(1j * (rpy[..., 2] - np.asarray(yaw_d)[None])))
    osc = lambda a: 0.5 * np.ptp(detrended(a)[late], axis=0)  # noqa: E731
    return dict(
        steady_roll=rpy[last, :, 0].mean(0), steady_pitch=rpy[last, :, 1].mean(0),
        max_abs_roll=np.abs(rpy[..., 0]).max(0), max_abs_pitch=np.abs(rpy[..., 1]).max(0),
        roll_oscillation=osc(rpy[..., 0]), pitch_oscillation=osc(rpy[..., 1]), max_yaw_error=np.abs(e_yaw).max(0),
    )
