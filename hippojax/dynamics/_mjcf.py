"""MJCF (MuJoCo XML) generated from hippojax parameters: the oracle's model.

The same ``VehicleParams`` and ``ArmParams`` that drive the JAX multibody build:

* :func:`arm_mjcf`: the arm alone, frame <0> at the world origin (kinematics oracle);
* :func:`iauv_mjcf`: the I-AUV, a free-joint vehicle body plus the 7 hinge joints;
* :func:`swarm_mjcf`: several I-AUVs and one free object, each gripper welded to the
  object by an equality constraint (§7.3, the rigid grasp of ch. 5).

Conventions: the MuJoCo world is the NED frame n (so gravity is +z, "0 0 g"), the
vehicle body frame is b (SNAME). Only rigid-body data go in: MuJoCo's inertia is a
rigid body's (scalar mass), so the anisotropic added mass cannot be expressed in it;
the hydrodynamic forces are applied from outside (see :mod:`hippojax.dynamics.multibody`).
By default contacts are disabled and geoms are massless visuals: the inertias are explicit.

Contact (``iauv_mjcf(..., contact=True)``, for the MJX/MuJoCo backends; hippojax's own
multibody has none): a seabed plane at NED depth ``seabed_depth`` (the world z of the plane;
NED z points down, so the plane geom is turned by pi about x and its normal, MuJoCo's local
+z, points up into the water), and massless collision geoms on every body: a capsule
enveloping the hull (total length L, radius R), a capsule per arm link over its tube, and a
sphere of the link radius at the gripper point <n>. Filtering: the seabed has contype 1,
conaffinity 0, every body geom contype 2, conaffinity 1, so a body geom touches the seabed
(1 & 1) and never another body geom (2 & 1 = 0): neighbouring links, which overlap at the
joint housings by construction, and the hull around the shoulder never make contacts. The
contact parameters are assumed, not measured: friction (sliding, torsional, rolling)
= (0.6, 0.005, 1e-4), a metal/plastic housing on compacted sand or silt (sliding 0.5-0.7 in
soil-mechanics tables); solref = (0.02 s, 1), MuJoCo's default critically damped soft contact,
time constant >= 2 dt for the steps used here (<= 5 ms); solimp MuJoCo's default.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hippojax.dynamics.arm._kinematics import link_tree
from hippojax.dynamics.arm._params import ArmParams

__all__ = ["arm_mjcf", "iauv_mjcf", "swarm_mjcf", "quat_from_matrix", "seabed_geom", "CONTACT_FRICTION",
           "CONTACT_SOLREF"]


def _f(x: Any) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(np.asarray(x, dtype=np.float64)))


def quat_from_matrix(R: Any) -> np.ndarray:
    """wxyz unit quaternion of a rotation matrix (Shepperd's method), float64 (4,)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def _pose(T: np.ndarray) -> str:
    return f'pos="{_f(T[:3, 3])}" quat="{_f(quat_from_matrix(T[:3, :3]))}"'


def _inertial(mass: Any, com: Any, inertia: Any) -> str:
    I = np.asarray(inertia, dtype=np.float64)
    full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return f'<inertial pos="{_f(com)}" mass="{_f(mass)}" fullinertia="{_f(full)}"/>'


def _from_spatial(I6: Any) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, com, inertia about the com) of a rigid-form spatial inertia about the body
    origin, angular first: [[I_c + m S(c) S(c)^T, m S(c)], [m S(c)^T, m I]]."""
    I6 = np.asarray(I6, np.float64)
    m = float(np.trace(I6[3:, 3:]) / 3.0)
    C = I6[:3, 3:] / m
    com = np.array([C[2, 1], C[0, 2], C[1, 0]])
    return m, com, I6[:3, :3] - m * C @ C.T


# assumed contact parameters (module doc): a housing on compacted sand or silt
CONTACT_FRICTION = (0.6, 0.005, 1e-4)
CONTACT_SOLREF = (0.02, 1.0)
# collision filtering (module doc): the seabed collides with body geoms, body geoms with nothing else
_SEABED_BITS = 'contype="1" conaffinity="0"'
_BODY_BITS = 'contype="2" conaffinity="1"'


def _contact_attrs() -> str:
    return f'{_BODY_BITS} condim="3" friction="{_f(CONTACT_FRICTION)}" solref="{_f(CONTACT_SOLREF)}" mass="0"'


def seabed_geom(depth: float) -> str:
    """The seabed: a plane at NED z = ``depth`` (m), its normal up (-z in n)."""
    return (f'<geom name="seabed" type="plane" pos="0 0 {float(depth)!r}" quat="0 1 0 0" size="0 0 1" '
            f'{_SEABED_BITS} condim="3" friction="{_f(CONTACT_FRICTION)}" solref="{_f(CONTACT_SOLREF)}"/>')


def _arm_bodies(arm: ArmParams, T_parent_0: np.ndarray, prefix: str, limits: bool,
                inertias: Any = None, contact: bool = False) -> str:
    """Nested link bodies of one arm; frame <0> at ``T_parent_0`` in the parent body.
    ``inertias``: (n, 6, 6) spatial inertias (angular first, link origin) to write instead
    of the links' rigid ones (the MJX backend folds part of the added mass in)."""
    X, X_ee = (np.asarray(x, dtype=np.float64) for x in link_tree(arm))
    com, inertia = (np.asarray(x, dtype=np.float64) for x in arm.link_inertia())
    mass = np.asarray(arm.link_mass, np.float64)
    r = np.asarray(arm.link_radius, np.float64)
    L = np.asarray(arm.link_length, np.float64)
    qmin, qmax = np.asarray(arm.q_min, np.float64), np.asarray(arm.q_max, np.float64)
    opens, closes = [], []
    for i in range(arm.n):
        T = T_parent_0 @ X[i] if i == 0 else X[i]
        rng = f' limited="true" range="{_f([qmin[i], qmax[i]])}"' if limits else ' limited="false"'
        geom_from = [0.0, 0.0, com[i, 2] - L[i] / 2]
        geom_to = [0.0, 0.0, com[i, 2] + L[i] / 2]
        body_inertia = (mass[i], com[i], inertia[i]) if inertias is None else _from_spatial(inertias[i])
        opens.append(
            f'<body name="{prefix}link{i + 1}" {_pose(T)}>'
            f'<joint name="{prefix}q{i + 1}" type="hinge" axis="0 0 1" pos="0 0 0"{rng}/>'
            f"{_inertial(*body_inertia)}"
            f'<geom type="cylinder" fromto="{_f(geom_from + geom_to)}" size="{_f(r[i])}"'
            ' contype="0" conaffinity="0" mass="0"/>'
        )
        if contact:
            opens.append(f'<geom name="{prefix}link{i + 1}_col" type="capsule" fromto="{_f(geom_from + geom_to)}" '
                         f'size="{_f(r[i])}" {_contact_attrs()}/>')
        closes.append("</body>")
    site = f'<site name="{prefix}ee" {_pose(X_ee)}/>'
    if contact:
        site += (f'<geom name="{prefix}gripper" type="sphere" pos="{_f(X_ee[:3, 3])}" size="{_f(r[-1])}" '
                 f"{_contact_attrs()}/>")
    return "".join(opens) + site + "".join(reversed(closes))


def _header(name: str, g: float, timestep: float, integrator: str = "RK4", contact: bool = False) -> str:
    flags = "" if contact else '<flag contact="disable"/>'
    return (
        f'<mujoco model="{name}"><compiler angle="radian" inertiafromgeom="false" autolimits="false"/>'
        f'<option gravity="0 0 {g!r}" timestep="{timestep!r}" integrator="{integrator}">'
        f"{flags}</option>"
    )


def arm_mjcf(arm: ArmParams, *, limits: bool = False) -> str:
    """The arm alone, its frame <0> at the world origin, no gravity; site ``ee`` is <n>."""
    return (
        _header("arm", 0.0, 1e-3)
        + f"<worldbody>{_arm_bodies(arm, np.eye(4), '', limits)}</worldbody></mujoco>"
    )


def _base_T(arm: ArmParams) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(arm.b_R_0, np.float64)
    T[:3, 3] = np.asarray(arm.b_p_0, np.float64)
    return T


def _vehicle_body(vehicle: Any, arm: ArmParams, prefix: str, pose: str, limits: bool, hull: Sequence[float],
                  inertias: Any = None, contact: bool = False) -> str:
    if inertias is None:
        m, r_g, I_g = (np.asarray(x, np.float64) for x in (vehicle.mass, vehicle.r_g, vehicle.inertia))
    else:
        m, r_g, I_g = _from_spatial(inertias[0])
    length, radius = hull
    half = max(length / 2 - radius, 0.0)  # the capsule's segment: its tips at +-length/2
    return (
        f'<body name="{prefix}vehicle" {pose}><freejoint name="{prefix}base"/>'
        f"{_inertial(m, r_g, I_g)}"
        f'<geom type="cylinder" fromto="{_f([-length / 2, 0, 0, length / 2, 0, 0])}" size="{_f(radius)}"'
        ' contype="0" conaffinity="0" mass="0"/>'
        + (f'<geom name="{prefix}hull" type="capsule" fromto="{_f([-half, 0, 0, half, 0, 0])}" size="{_f(radius)}" '
           f"{_contact_attrs()}/>" if contact else "")
        + f"{_arm_bodies(arm, _base_T(arm), prefix, limits, None if inertias is None else inertias[1:], contact)}"
        "</body>"
    )


def iauv_mjcf(
    vehicle: Any,
    arm: ArmParams,
    *,
    g: float | None = None,
    timestep: float = 1e-3,
    limits: bool = False,
    hull: Sequence[float] = (0.35, 0.105),
    body_inertias: Any = None,
    integrator: str = "RK4",
    contact: bool = False,
    seabed_depth: float = 10.0,
) -> str:
    """The I-AUV: a free-joint vehicle body (rigid part of ``vehicle``) carrying ``arm``.

    Args:
      vehicle: ``VehicleParams`` (mass, r_g, inertia used; M_A and damping are not MuJoCo's).
      arm: ``ArmParams``; frame <0> at (b_p_0, b_R_0) in the vehicle body.
      g: gravity in +z (NED down), m/s^2; default the vehicle's W/m; 0 to switch it off.
      hull: (length, radius) of the visual hull cylinder, m.
      body_inertias: (1+n, 6, 6) spatial inertias (angular first, about each body origin,
        rigid-body form) to write instead of the rigid ones, or None.
      integrator: MuJoCo's option (RK4, Euler, implicitfast).
      contact: add the seabed plane and the collision geoms (module doc); False (default)
        gives the contact-free model, unchanged.
      seabed_depth: NED z of the seabed plane, m (with ``contact``).

    qpos = [n_p_b (3), n_q_b wxyz (4), q (7)]; qvel = [n_v (3, world frame), b_omega (3), q_dot (7)].
    """
    gz = float(np.asarray(vehicle.weight) / np.asarray(vehicle.mass)) if g is None else float(g)
    body = _vehicle_body(vehicle, arm, "", 'pos="0 0 0"', limits, hull, body_inertias, contact)
    floor = seabed_geom(seabed_depth) if contact else ""
    return _header("iauv", gz, timestep, integrator, contact) + f"<worldbody>{floor}{body}</worldbody></mujoco>"


def swarm_mjcf(
    vehicle: Any,
    arm: ArmParams,
    n_vehicles: int,
    *,
    object_mass: float,
    object_inertia: Any,
    object_size: Sequence[float],
    vehicle_poses: Any,
    grasps: Any,
    object_pose: Any = None,
    g: float | None = None,
    timestep: float = 1e-3,
    limits: bool = False,
) -> str:
    """Several I-AUVs whose grippers are welded to one free object (§7.3).

    Args:
      n_vehicles: number of I-AUVs (bodies ``v{k}_vehicle``, ``v{k}_link1..7``).
      object_mass: kg.  object_inertia: (3, 3) about its CoM (its frame origin), kg m^2.
      object_size: box half-sizes (3,), m, for the visual geom.
      vehicle_poses: (n, 4, 4) initial vehicle poses in n.
      grasps: (n, 4, 4) pose of each gripper frame <n> in the object frame (the weld).
      object_pose: (4, 4) initial object pose in n (identity by default).
    """
    gz = float(np.asarray(vehicle.weight) / np.asarray(vehicle.mass)) if g is None else float(g)
    poses = np.asarray(vehicle_poses, np.float64)
    G = np.asarray(grasps, np.float64)
    To = np.eye(4) if object_pose is None else np.asarray(object_pose, np.float64)
    bodies = "".join(
        _vehicle_body(vehicle, arm, f"v{k}_", _pose(poses[k]), limits, (0.35, 0.105)) for k in range(n_vehicles)
    )
    obj = (
        f'<body name="object" {_pose(To)}><freejoint name="object_base"/>'
        f"{_inertial(object_mass, np.zeros(3), object_inertia)}"
        f'<geom type="box" size="{_f(object_size)}" contype="0" conaffinity="0" mass="0"/></body>'
    )
    # weld: body1 = link7 frame, body2 = object; relpose = object frame in link7's frame.
    X_ee = np.asarray(link_tree(arm)[1], np.float64)
    welds = []
    for k in range(n_vehicles):
        T_link7_obj = X_ee @ np.linalg.inv(G[k])
        rel = np.concatenate([T_link7_obj[:3, 3], quat_from_matrix(T_link7_obj[:3, :3])])
        welds.append(f'<weld name="grasp{k}" body1="v{k}_link{arm.n}" body2="object" relpose="{_f(rel)}"/>')
    return (
        _header("iauv_swarm", gz, timestep)
        + f"<worldbody>{bodies}{obj}</worldbody><equality>{''.join(welds)}</equality></mujoco>"
    )
