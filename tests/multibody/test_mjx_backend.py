"""The MJX backend (hippojax.dynamics.mjx_backend) against hippojax's exact multibody."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax.dynamics import mjx_backend as mxb
from hippojax.dynamics import multibody as mb
from hippojax.dynamics._mjcf import iauv_mjcf

# the folded MJCF's mass matrix vs hippojax's rigid + fold: the same test as the rigid
# comparison with MuJoCo C (round-off times the condition of H): the rtol 1e-8
_FOLD_RTOL = 1e-8
# Backend agreement. MJX differs from hippojax by two first-order effects: the added
# mass not folded into the MJCF acts with last step's acceleration (error ~ M_rem a_dot dt)
# and qfrc_applied is held over MuJoCo's four RK4 stages (error ~ f_dot dt). So the
# difference must halve with the step (first order) and, at dt = 4 ms over 0.2 s, stay
# below 2 % of the velocity scale (measured 0.3-0.6 %; a missing or doubled force term,
# a frame slip or an unstable feedback gives O(1) or growing errors).
_AGREEMENT_RTOL = 2e-2
_ORDER_RATIO = (0.35, 0.65)  # err(dt/2) / err(dt) for a first-order difference
_CHUNK = 50
# MuJoCo's semi-implicit Euler: first order like the two effects above, and its MJX step
# compiles in a fraction of the time of MJX's RK4 (three unrolled stages); the benchmark
# runs RK4
_INTEGRATOR = "Euler"


@pytest.fixture(scope="module")
def setup():
    robot = hv.iauv()
    rng = np.random.default_rng(0)
    q0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), jnp.asarray([0.2, 0.4, -0.2, 0.9, 0.1, 0.5, 0.0])])
    v0 = jnp.asarray(np.concatenate([rng.normal(scale=0.2, size=6), rng.normal(scale=0.3, size=7)]))
    tau = jnp.concatenate([jnp.asarray([3.0, 0.0, 1.0, 0.0, 0.0, 0.2]), jnp.zeros(7)])
    current = jnp.asarray([0.1, 0.05, 0.0])

    def chunk(system, carry):
        def body(c, _):
            d, a = c
            d1, a1, x1 = mxb.mjx_step(system, d, a, tau, current)
            return (d1, a1), x1

        return jax.lax.scan(body, carry, None, length=_CHUNK)

    # MJX's internals rely on NumPy-style promotion; our conftest makes it strict
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        run = jax.jit(chunk)
        init = jax.jit(lambda s, x: mxb.mjx_init(s, x, tau, current))

    def mjx_final(dt, chunks):
        system = mxb.MjxIAUV.create(robot.multibody, robot.vehicle, robot.arm, dt, integrator=_INTEGRATOR)
        with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
            carry = init(system, jnp.concatenate([q0, v0]))
            for _ in range(chunks):
                carry, xs = run(system, carry)
        return xs[-1]

    def hj_final(dt, chunks):
        x = jnp.concatenate([q0, v0])
        taus = jnp.tile(tau, (_CHUNK, 1))
        for _ in range(chunks):
            x = mb.rollout(robot.multibody, x, taus, dt, current=current)[-1]
        return x

    return robot, q0, v0, mjx_final, hj_final


def test_folded_mjcf_holds_rigid_form_added_mass(setup):
    robot, q0, _, _, _ = setup
    mp = robot.multibody
    F = jax.jit(mxb.fold_added_mass)(mp)
    model = mujoco.MjModel.from_xml_string(
        iauv_mjcf(robot.vehicle, robot.arm, g=0.0, body_inertias=np.asarray(mp.inertia_rb + F)))
    data = mujoco.MjData(model)
    data.qpos[:] = np.asarray(q0)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    R = np.asarray(jax.jit(mb.body_transforms)(mp, q0)[0][0])
    T = np.eye(13)
    T[:3, :3] = R
    M_of = jax.jit(mb.mass_matrix)
    ours = np.asarray(M_of(mp.replace(inertia_rb=mp.inertia_rb + F, added_mass=0 * mp.added_mass), q0))
    ref = T.T @ M @ T
    assert np.max(np.abs(ours - ref)) / np.max(np.abs(ref)) < _FOLD_RTOL
    # the fold is a real part of the added mass: what is left stays positive semidefinite
    rem = np.asarray(M_of(mp.replace(inertia_rb=0 * F, added_mass=mp.added_mass - F), q0))
    assert np.linalg.eigvalsh(rem).min() > -1e-12
    # the lag's per-step gain (acceleration feedback): below 1, and the fold lowers it
    radius = jax.jit(mxb.feedback_radius, static_argnums=2)
    r_fold, r_none = float(radius(mp, q0, True)), float(radius(mp, q0, False))
    assert r_fold < r_none < 1.0, (r_fold, r_none)


def _error(setup, dt, chunks):
    _, _, v0, mjx_final, hj_final = setup
    xm, xh = mjx_final(dt, chunks), hj_final(dt, chunks)
    scale = float(jnp.max(jnp.abs(v0)))
    # positions after 0.2 s: the velocity error integrated, so well inside scale * 0.2 s
    assert float(jnp.max(jnp.abs(xm[:3] - xh[:3]))) < _AGREEMENT_RTOL * scale * 0.2
    return float(jnp.max(jnp.abs(xm[14:] - xh[14:]))), scale


def test_mjx_backend_agrees_with_hippojax(setup):
    err, scale = _error(setup, 4e-3, 1)
    assert err < _AGREEMENT_RTOL * scale, (err, scale)


@pytest.mark.slow
def test_mjx_backend_difference_is_first_order(setup):
    # the fast test above runs the same path at one step size
    (e1, scale), (e2, _) = _error(setup, 4e-3, 1), _error(setup, 2e-3, 2)
    assert e1 < _AGREEMENT_RTOL * scale, (e1, scale)
    assert _ORDER_RATIO[0] < e2 / e1 < _ORDER_RATIO[1], (e1, e2)


# --- contact: the seabed plane and the collision geoms (iauv_mjcf(contact=True)) ----------------

_CONTACT_DT = 4e-3
# the I-AUV made 3 % heavy in water (the vehicle's buoyancy 0.97 W): 9.4 N net weight with the arm
_HEAVY = 0.97
# arm laid back under the hull as a keel (joint 1 turned by pi, elbow straight), held by a stiff
# inertia-scaled joint PD (50 rad/s, critically damped; a soft one lets the keel sag and rock)
_KEEL = (np.pi, 0.0, 0.0, -np.pi / 2, 0.0, 0.0, 0.0)
_PD = (2500.0, 100.0)
_SEABED = 0.19  # NED z of the seabed, m: 15 mm below the keel's lowest point at the start
# MuJoCo's soft contact under ~10 N: measured steady penetration ~2e-5 m; 1 mm is "at the plane"
_PENETRATION_TOL = 1e-3
# at rest after 2 s: measured max |qvel| ~2e-3 (m/s, rad/s); contact force ~ net weight to 10 %
_REST_SPEED = 2e-2


def _heavy(robot):
    mp = robot.multibody
    return mp.replace(buoyancy=mp.buoyancy.at[0].set(_HEAVY * mp.weight[0]))


def _arm_hold(mp, q_hold):
    kp, kd = _PD

    def tau(x):
        H = mb.mass_matrix(mp, x[:14])
        H_eff = H[6:, 6:] - H[6:, :6] @ jnp.linalg.solve(H[:6, :6], H[:6, 6:])
        return jnp.concatenate([jnp.zeros(6, x.dtype), H_eff @ (-kp * (x[7:14] - q_hold) - kd * x[20:27])])

    return tau


def _run_c(mp, robot, q_arm, depth, steps, wrench=(0.0,) * 6):
    """MuJoCo C on the contact MJCF, hippojax's hydrodynamics applied through qfrc_applied
    (the same :func:`hydro_qfrc` the MJX step uses). Returns (model, data, max |qvel| per step)."""
    m = mujoco.MjModel.from_xml_string(mxb.system_mjcf(mp, robot.vehicle, robot.arm, _CONTACT_DT,
                                                       integrator="Euler", contact=True, seabed_depth=depth))
    d = mujoco.MjData(m)
    system = mxb.MjxIAUV(model=None, full=mp, fold=mxb.fold_added_mass(mp))
    hold = _arm_hold(mp, jnp.asarray(q_arm))
    w = jnp.concatenate([jnp.asarray(wrench), jnp.zeros(7)])

    @jax.jit
    def force(qpos, qvel, a_prev):
        R = mxb.rotation_matrix_from_quat(qpos[3:7])
        x = jnp.concatenate([qpos, R.T @ qvel[:3], qvel[3:]])
        qfrc, R, v = mxb.hydro_qfrc(system, qpos, qvel, a_prev, hold(x) + w)
        return qfrc, R, v

    d.qpos[:] = np.r_[0, 0, 0, 1, 0, 0, 0, q_arm]
    x0 = jnp.asarray(np.r_[d.qpos, np.zeros(13)])
    a = mb.forward_dynamics(mp, x0[:14], x0[14:], hold(x0) + w)
    speed = []
    for _ in range(steps):
        qfrc, R, v = force(jnp.asarray(d.qpos), jnp.asarray(d.qvel), a)
        d.qfrc_applied[:] = np.asarray(qfrc)
        mujoco.mj_step(m, d)
        a = mxb.accel_from_mujoco(R, v, jnp.asarray(d.qacc))
        speed.append(np.abs(d.qvel).max())
    return m, d, np.asarray(speed)


def _contact_normal_forces(m, d):
    f6 = np.zeros(6)
    out = []
    for c in range(d.ncon):
        mujoco.mj_contactForce(m, d, c, f6)
        names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in (d.contact[c].geom1, d.contact[c].geom2)}
        out.append((names, f6[0], -d.contact[c].dist))
    return out


def test_default_mjcf_has_no_contact(setup):
    robot = setup[0]
    xml = iauv_mjcf(robot.vehicle, robot.arm)
    assert xml == iauv_mjcf(robot.vehicle, robot.arm, contact=False, seabed_depth=3.0)
    assert '<flag contact="disable"/>' in xml and "seabed" not in xml and "capsule" not in xml
    model = mujoco.MjModel.from_xml_string(xml)
    assert not np.any(model.geom_contype) and not np.any(model.geom_conaffinity)
    # with contact: one plane, and the body geoms collide with it only (never with each other)
    mc = mujoco.MjModel.from_xml_string(iauv_mjcf(robot.vehicle, robot.arm, contact=True, seabed_depth=3.0))
    col = [i for i in range(mc.ngeom) if mc.geom_contype[i]]
    names = [mujoco.mj_id2name(mc, mujoco.mjtObj.mjOBJ_GEOM, i) for i in col]
    assert names[0] == "seabed" and {"hull", "gripper", "link1_col", "link7_col"} <= set(names)
    for i in col[1:]:
        for j in col[1:]:
            assert not (mc.geom_contype[i] & mc.geom_conaffinity[j])
    # the plane's normal points up in NED (-z), at the given depth
    sb = col[0]
    data = mujoco.MjData(mc)
    mujoco.mj_forward(mc, data)
    np.testing.assert_allclose(data.geom_xmat[sb].reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-12)
    assert data.geom_xpos[sb][2] == 3.0


@pytest.fixture(scope="module")
def settled_c(setup):
    robot = setup[0]
    mp = _heavy(robot)
    return _run_c(mp, robot, _KEEL, _SEABED, 500)


def test_heavy_iauv_settles_on_the_seabed(settled_c):
    m, d, speed = settled_c
    contacts = _contact_normal_forces(m, d)
    assert contacts, "no contact: the I-AUV did not reach the seabed"
    assert max(pen for _, _, pen in contacts) < _PENETRATION_TOL
    assert speed[-50:].max() < _REST_SPEED, speed[-50:].max()
    assert speed.max() > 0.05  # it really moved (sank) before stopping
    # the seabed carries the net weight (weight - buoyancy of all bodies)
    robot = hv.iauv()
    mp = _heavy(robot)
    net = float(jnp.sum(mp.weight) - jnp.sum(mp.buoyancy))
    total = sum(f for _, f, _ in contacts)
    assert abs(total - net) < 0.1 * net, (total, net)
    # only the seabed is ever in contact (no body-body contacts)
    assert all("seabed" in names for names, _, _ in contacts)
    print(f"settled: z {d.qpos[2]:.5f} m, penetration {max(p for _, _, p in contacts):.2e} m, "
          f"contact force {total:.3f} N vs net weight {net:.3f} N, |qvel| {speed[-1]:.2e}")


def test_gripper_touching_the_seabed_feels_a_contact_force(setup):
    robot = setup[0]
    mp = robot.multibody
    q_arm = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # upper arm forward, forearm and gripper down
    m0 = mujoco.MjModel.from_xml_string(iauv_mjcf(robot.vehicle, robot.arm, contact=True, seabed_depth=5.0))
    d0 = mujoco.MjData(m0)
    d0.qpos[:] = np.r_[0, 0, 0, 1, 0, 0, 0, q_arm]
    mujoco.mj_forward(m0, d0)
    gid = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "gripper")
    depth = d0.geom_xpos[gid][2] + m0.geom_size[gid][0] + 0.005  # 5 mm below the gripper
    # a 5 N downward body force (heave) pushes the (1 % buoyant) I-AUV onto its gripper
    m, d, _ = _run_c(mp, robot, q_arm, depth, 150, wrench=(0.0, 0.0, 5.0, 0.0, 0.0, 0.0))
    forces = [f for names, f, _ in _contact_normal_forces(m, d) if "gripper" in names]
    assert forces and sum(forces) > 1.0, forces
    print(f"gripper contact normal force {sum(forces):.3f} N")


# MJX vs MuJoCo C on the same contact MJCF, driven by the same hydro_qfrc, after the 2 s settle
# (float64): measured |dz| = 1.3e-9 m and |dquat| = 5.2e-9 (both engines' Newton solvers converge
# on the same resting contact set). Not round-off (different contact pipelines, float
# summation orders); asserted at 1e-5 m and 1e-5, far below any physical difference
_BACKEND_Z_TOL = 1e-5
_BACKEND_QUAT_TOL = 1e-5


@pytest.mark.slow
def test_mjx_settles_like_mujoco_c(setup, settled_c):
    # slow: the contact mjx.step compiles in ~1.5 min on a 2-core CPU and runs at ~0.1-0.3 s a
    # step there; the C-engine settling test above covers the same MJCF and applied forces fast
    robot = setup[0]
    mp = _heavy(robot)
    _, d_c, _ = settled_c
    system = mxb.MjxIAUV.create(mp, robot.vehicle, robot.arm, _CONTACT_DT, integrator="Euler", contact=True,
                                seabed_depth=_SEABED)
    hold = _arm_hold(mp, jnp.asarray(_KEEL))
    x0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), jnp.asarray(_KEEL), jnp.zeros(13)])

    def run(system, x0):
        d0, a0 = mxb.mjx_init(system, x0, hold(x0))

        def body(c, _):
            d, a, x = c
            d1, a1, x1 = mxb.mjx_step(system, d, a, hold(x))
            return (d1, a1, x1), jnp.max(jnp.abs(d1.qvel))

        (d, _, x), speed = jax.lax.scan(body, (d0, a0, x0), None, length=500)
        return d.qpos, speed

    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        qpos, speed = jax.jit(run)(system, x0)
    qpos, speed = np.asarray(qpos), np.asarray(speed)
    assert speed[-50:].max() < _REST_SPEED, speed[-50:].max()
    assert abs(qpos[2] - d_c.qpos[2]) < _BACKEND_Z_TOL, (qpos[2], d_c.qpos[2])
    assert np.abs(qpos[3:7] - d_c.qpos[3:7]).max() < _BACKEND_QUAT_TOL, (qpos[3:7], d_c.qpos[3:7])
    print(f"MJX vs C after 2 s: dz {qpos[2] - d_c.qpos[2]:.3e} m, dquat {np.abs(qpos[3:7] - d_c.qpos[3:7]).max():.3e}")
