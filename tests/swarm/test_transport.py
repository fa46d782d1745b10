"""§7.3 cooperative transport: four I-AUVs carry a plate past a spherical obstacle (closed chain,
6-DOF PID, CLIK, potentials). One shared 70 s run at dt = 0.02 s (the study runs 100 s at 0.01 s)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax import sim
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
