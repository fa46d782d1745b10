"""§7.3 cooperative transport: four I-AUVs carry a plate past a spherical obstacle (closed chain,
6-DOF PID, CLIK, potentials). One shared 70 s run at dt = 0.02 s (the study runs 100 s at 0.01 s)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax import control as ctl
from hippojax import sim
from hippojax.dynamics import euler_from_quat, quat_from_euler, rotation_matrix
from hippojax.dynamics import multibody as mb
from hippojax.swarm import scenarios as sc
from hippojax.swarm import transport as tr
from hippojax.types import replace

# §7.2's margin beyond the obstacle's radius (a FeelHippo hull radius plus 0.2 m), for the
# vehicles' centres; the plate's surface must keep 0.2 m
_VEHICLE_MARGIN = 0.105 + 0.2
_OBJECT_MARGIN = 0.2
# grasp drift bound: 1 cm and 0.05 rad (a fifth of the plate's 5 cm thickness, ~3 degrees); the
# semi-implicit Euler step at dt = 0.02 s with Baumgarte gains 10 1/s (hippojax.sim) gave 0.5 mm
# and 2.5 mrad at the worst instant, turning around the obstacle (4.5 mm and 17.5 mrad while the
# arms still ran into their elbow singularity, before the workspace bound acted on the arm's
# extension; RK4 would give ~1e-6 m)
_DRIFT_TOLERANCE = (1e-2, 5e-2)
# the workspace bound is a potential (a soft wall, saturated at f_ws_max) that the vehicles'
# PID follows with a lag: R_max may be overshot by 1 cm (0.7 cm seen), which keeps 1 cm from
# the elbow's singularity at d_3 + d_5 = 0.30 m
_WORKSPACE_OVERSHOOT = 0.01
_ELBOW_REACH = 0.30
# float32 against float64 over the whole 70 s run: the object's position to 1 mm (0.11 mm seen;
# float32 round-off of ~1e-7 relative grows through 3500 steps of a stable closed loop)
_FLOAT32_TOLERANCE = 1e-3
# Issue 4: desired roll and pitch are 0 (Figs. 7.18-7.21: "the errors are very low"). Before the
# fix every I-AUV held pitch -0.40 to -0.42 rad and roll +-0.12 to 0.15 rad over the last 20 s, its
# pitch command on the 1 N m limit 88-96 % of the time, and two vehicles rang in pitch (half
# peak-to-peak about the 5 s mean 0.06 and 0.12 rad); with the whole-I-AUV compensation and the
# attitude gains of hippojax.swarm.transport this run gives |steady| <= 0.016 rad, oscillation
# <= 0.013 rad and no saturation. The bounds: 0.05 rad (~3 deg) steady, 0.03 rad of ringing.
_STEADY_ATTITUDE = 0.05
_ATTITUDE_OSCILLATION = 0.03
# yaw held at its initial value: 0.17 rad of error at worst before, 0.036 after
_YAW_ERROR = 0.1
# share of the steps with a roll/pitch/yaw command on its limit (0.88-0.96 in pitch before, 0 after)
_SATURATED_SHARE = 0.01
DURATION, DT = 70.0, 0.02


def _run(dtype):
    spec = sc.transport_7_3(duration=DURATION, dt=DT, dtype=dtype)
    s0 = sim.stack([sim.transport_init(spec.world, spec.qs0, spec.key)])
    _, traj = sim.transport_simulate(spec.world, s0, spec.steps)  # raises NonFiniteError if not finite
    traj = jax.tree.map(lambda a: a[0], traj)
    w = spec.world
    qs, _, q_obj, _ = sim.split_chain_state(traj.x, 4, w.chain.robot.nq, w.chain.robot.nv)
    m = tr.transport_summary(w.params, w.mission, traj.t, q_obj, qs[..., :3], traj.x_ee, traj.psi, traj.tau, w.dt,
                             traj.arm_ext)
    return spec, traj, np.asarray(q_obj), {k: np.asarray(v) for k, v in m.items()}


@pytest.fixture(scope="module")
def run():
    return _run(jnp.float64)


def test_object_passes_the_obstacle_with_clearance(run):
    spec, _, q_obj, m = run
    c = np.asarray(spec.world.mission.obstacles[0])
    assert q_obj[-1, 0] > c[0] + 1.0  # carried past it
    assert np.abs(q_obj[:, 1]).max() > 0.5  # around it, not through: the obstacle stands on the path
    assert m["min_object_clearance"] > _OBJECT_MARGIN, m["min_object_clearance"]
    assert m["min_vehicle_clearance"] > _VEHICLE_MARGIN, m["min_vehicle_clearance"]


def test_end_effectors_stay_in_the_workspace(run):
    spec, _, _, m = run
    sw = spec.world.params.swarm
    # R_min: the gripper off the hull (vehicle-gripper distance); R_max: the arm's extension
    # (shoulder to wrist centre), never the elbow's singular straight posture
    assert m["min_ee_distance"] >= float(sw.R_min), m["min_ee_distance"]
    assert m["max_arm_extension"] <= float(sw.R_max) + _WORKSPACE_OVERSHOOT, m["max_arm_extension"]
    assert m["max_arm_extension"] < _ELBOW_REACH - 0.5 * _WORKSPACE_OVERSHOOT, m["max_arm_extension"]


def test_float32_run_is_finite_and_close_to_float64(run):
    # the GPU benchmark's precision: before the workspace bound acted on the arm's extension the
    # arms reached their elbow singularity (sigma_min(J) ~ 1e-5), where the manipulability's
    # Cholesky of J J^T fails in float32, and the run went NaN after 36 s
    _, traj64, q64, m64 = run
    spec, traj32, q32, m32 = _run(jnp.float32)
    assert traj32.x.dtype == jnp.float32
    dev = np.linalg.norm(q32[:, :3].astype(np.float64) - q64[:, :3], axis=1)
    assert dev.max() < _FLOAT32_TOLERANCE, dev.max()
    assert abs(float(m32["max_drift_position"]) - float(m64["max_drift_position"])) < _FLOAT32_TOLERANCE


def test_constraint_drift_bounded(run):
    _, traj, _, m = run
    assert np.all(np.isfinite(np.asarray(traj.x)))
    assert m["max_drift_position"] < _DRIFT_TOLERANCE[0], m["max_drift_position"]
    assert m["max_drift_rotation"] < _DRIFT_TOLERANCE[1], m["max_drift_rotation"]


def test_iauvs_hold_roll_and_pitch_level(run):
    spec, traj, _, _ = run
    w = spec.world
    qs, _, _, _ = sim.split_chain_state(traj.x, 4, w.chain.robot.nq, w.chain.robot.nv)
    rpy = np.asarray(jax.vmap(jax.vmap(euler_from_quat))(qs[..., 3:7]))
    a = tr.attitude_summary(np.asarray(traj.t), rpy, np.asarray(w.mission.yaw))
    assert np.abs(a["steady_pitch"]).max() < _STEADY_ATTITUDE, a["steady_pitch"]
    assert np.abs(a["steady_roll"]).max() < _STEADY_ATTITUDE, a["steady_roll"]
    assert a["pitch_oscillation"].max() < _ATTITUDE_OSCILLATION, a["pitch_oscillation"]
    assert a["roll_oscillation"].max() < _ATTITUDE_OSCILLATION, a["roll_oscillation"]
    assert a["max_yaw_error"].max() < _YAW_ERROR, a["max_yaw_error"]
    # the attitude loop keeps its authority: its torques are (almost) never on the wrench limit
    tau = np.abs(np.asarray(traj.tau[:, :, 3:6]))
    share = np.mean(tau >= np.asarray(w.wrench_max[3:6]) * (1 - 1e-9), axis=(0, 1))
    assert share.max() < _SATURATED_SHARE, share


def test_whole_iauv_compensation_is_the_multibody_restoring_force():
    # (5.29)'s tau_comp with the model of iauv_hydrostatics equals, at any attitude, the weight and
    # buoyancy part of the multibody's bias forces on the base (C(q, 0) with no current); a load
    # at the gripper adds its own force and moment about the origin
    from hippojax import vehicles
    from hippojax.control._pid import _compensation

    robot = vehicles.iauv(jnp.float64).multibody
    k = jax.random.split(jax.random.key(4), 3)
    q_arm = jax.random.uniform(k[0], (7,), jnp.float64, -1.5, 1.5)
    h = tr.iauv_hydrostatics(robot, q_arm)
    pid = ctl.PIDParams.create(kp=0.0, ki=0.0, kd=0.0, i_max=0.0, dt=0.1, **h)
    load = (3.0, 1.0)  # N: weight, buoyancy of the load
    pid_l = ctl.PIDParams.create(kp=0.0, ki=0.0, kd=0.0, i_max=0.0, dt=0.1,
                                 **tr.iauv_hydrostatics(robot, q_arm, load=load))
    for rpy in jax.random.uniform(k[1], (5, 3), jnp.float64, -1.2, 1.2):
        quat = quat_from_euler(rpy)
        q = jnp.concatenate([jnp.asarray([1.0, -2.0, 5.0]), quat, q_arm])
        C0 = mb.bias_forces(robot, q, jnp.zeros(robot.nv))[:6]
        eta = jnp.concatenate([q[:3], rpy])
        np.testing.assert_allclose(_compensation(pid, eta), C0, rtol=0, atol=1e-12 * float(jnp.sum(robot.weight)))
        # the load: f = (W - B) R^T e_z at the gripper r (body frame): tau_comp adds -[f; r x f]
        R = rotation_matrix(rpy)
        q0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0.0, 0.0, 0.0]), q_arm])
        r = mb.end_effector_pose(robot, q0)[:3, 3]
        f = (load[0] - load[1]) * R.T @ jnp.asarray([0.0, 0.0, 1.0])
        np.testing.assert_allclose(_compensation(pid_l, eta) - _compensation(pid, eta),
                                   -jnp.concatenate([f, jnp.cross(r, f)]), rtol=0, atol=1e-12)


def test_iauv_attitude_loops_are_no_softer_than_the_hydrostatics_they_cancel():
    # the compensation removes the I-AUV's hydrostatic roll/pitch stiffness k_h = W z_g - B z_b;
    # the attitude loops' kp gives about as much back (at the translational w = 0.8 rad/s it was
    # a tenth of it, and the arm's 0.5 N m tipped the vehicles to -0.4 rad)
    spec = sc.transport_7_3(duration=0.02, dt=DT)
    p = spec.world.pid
    k_h = float(p.weight * p.r_g[2] - p.buoyancy * p.r_b[2])
    assert k_h > 0  # metacentrically stable I-AUV
    assert float(jnp.min(p.kp[3:5])) > 0.8 * k_h, (np.asarray(p.kp[3:5]), k_h)
    with pytest.raises(ValueError, match="compensation"):
        sc.transport_7_3(duration=0.02, dt=DT, compensation="arm")


def test_box_clearance_exact():
    # sphere of radius 0.5 at (2, 0, 0) and a unit cube at the origin: the face at x = 0.5
    d = tr.box_clearance(jnp.zeros(3), jnp.eye(3), jnp.full(3, 0.5), jnp.asarray([2.0, 0.0, 0.0]), jnp.asarray(0.5))
    assert abs(float(d) - 1.0) < 1e-12
    # towards an edge: distance to the corner line (0.5, 0.5, z)
    d = tr.box_clearance(jnp.zeros(3), jnp.eye(3), jnp.full(3, 0.5), jnp.asarray([1.5, 1.5, 0.0]), jnp.asarray(0.0))
    assert abs(float(d) - np.sqrt(2.0)) < 1e-12


@pytest.mark.slow
def test_gradient_of_a_short_cost_matches_finite_differences():
    # d(cost)/d(k_slot) by reverse mode against a central difference, 10 steps (the backward
    # pass through the closed chain compiles for minutes on a 2-core CPU: slow-marked)
    spec = sc.transport_7_3(duration=0.2, dt=DT)
    w = spec.world
    s0 = sim.transport_init(w, spec.qs0, spec.key)

    def cost(k_slot):
        ww = replace(w, params=replace(w.params, k_slot=k_slot))
        _, traj = sim.transport_rollout(ww, s0, 10)
        return jnp.sum(traj.x[-1, :3] ** 2) + 1e-3 * jnp.mean(traj.tau ** 2)

    k = w.params.k_slot
    g = jax.jit(jax.grad(cost))(k)
    f = jax.jit(cost)
    eps = 1e-5
    fd = (f(k + eps) - f(k - eps)) / (2 * eps)
    # central difference in float64: truncation ~eps^2, round-off ~1e-16 / eps relative
    assert abs(float(g) - float(fd)) < 1e-6 * max(1.0, abs(float(fd))), (float(g), float(fd))
