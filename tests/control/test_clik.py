"""Arm CLIK controller (§5.1.3.2): quaternion orientation error, and tracking on the floating I-AUV."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax import control as ctl
from hippojax.dynamics import multibody as mb
from hippojax.dynamics import quat_from_euler, rotation_matrix, rotation_matrix_from_quat

# round-off of a few float64 trig and sqrt evaluations
_ROUNDOFF_TOLERANCE = 1e-12
# the tracking bound of the multibody DLS CLIK test (1 mm), relaxed to 2 mm: this loop goes through a
# joint-position reference and a PD servo (Fig. 5.9) instead of exact computed torques
_TRACKING_TOLERANCE = 2e-3
STEPS, DT = 400, 0.01


def test_quat_from_rotation_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q = q / np.linalg.norm(q) * np.sign(q[0])
        back = ctl.quat_from_rotation(rotation_matrix_from_quat(jnp.asarray(q)))
        np.testing.assert_allclose(np.asarray(back), q, atol=_ROUNDOFF_TOLERANCE)
    # a rotation by pi (trace -1): the branch that divides by 1 + tr R would fail here
    R = rotation_matrix(jnp.asarray([np.pi, 0.0, 0.0]))
    np.testing.assert_allclose(np.abs(np.asarray(ctl.quat_from_rotation(R))), [0, 1, 0, 0], atol=_ROUNDOFF_TOLERANCE)


def test_quaternion_error_is_the_rotation_vector_and_ignores_the_double_cover():
    q_e = quat_from_euler(jnp.asarray([0.3, -0.2, 1.0]))
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    for angle in (1e-3, 0.5, 2.0):
        dq = jnp.concatenate([jnp.asarray([np.cos(angle / 2)]), jnp.sin(angle / 2) * jnp.asarray(axis)])
        from hippojax.dynamics import quat_multiply

        q_d = quat_multiply(dq, q_e)  # turned by `angle` about `axis` in n
        e = np.asarray(ctl.quaternion_error(q_e, q_d))
        np.testing.assert_allclose(e, 2 * np.sin(angle / 2) * axis, atol=_ROUNDOFF_TOLERANCE)
        np.testing.assert_allclose(np.asarray(ctl.quaternion_error(q_e, -q_d)), e, atol=_ROUNDOFF_TOLERANCE)
    np.testing.assert_allclose(np.asarray(ctl.quaternion_error(q_e, q_e)), 0.0, atol=_ROUNDOFF_TOLERANCE)


@pytest.fixture(scope="module")
def tracking():
    robot = hv.iauv()
    mp, arm = robot.multibody, robot.arm
    p = ctl.ClikParams.create(mp, arm, K_p=10.0, K_o=10.0, kp=400.0, kd=40.0, q_band=0.2, dt=DT)
    q_arm = jnp.asarray([0.04, -0.37, 0.02, -0.51, 0.29, 0.47, 0.0])
    x0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), q_arm, jnp.zeros(13)])
    T0 = mb.end_effector_pose(mp, x0[:14])
    quat0 = ctl.quat_from_rotation(T0[:3, :3])
    current = jnp.asarray([0.1, 0.05, 0.0])  # the vehicle is unactuated and drifts ~0.4 m

    @jax.jit
    def run(p):
        def body(carry, t):
            x, s = carry
            w = 2 * jnp.pi / 8.0  # a 3 cm circle in 8 s, attitude held
            off = 0.03 * jnp.asarray([jnp.cos(w * t) - 1.0, jnp.sin(w * t), 0.0])
            vel = 0.03 * w * jnp.asarray([-jnp.sin(w * t), jnp.cos(w * t), 0.0])
            obs = ctl.ClikObs(q=x[:14], v=x[14:], p_d=T0[:3, 3] + off, quat_d=quat0,
                              v_d=jnp.concatenate([vel, jnp.zeros(3)]))
            tau_q, s = ctl.clik(p, obs, s)
            T = mb.end_effector_pose(mp, x[:14])
            err = jnp.linalg.norm(T[:3, 3] - obs.p_d)
            x1 = mb.step(mp, x, jnp.concatenate([jnp.zeros(6), tau_q]), DT, "semi_implicit_euler", current)
            return (x1, s), (err, x[:3])

        return jax.lax.scan(body, (x0, ctl.clik_init(q_arm)), DT * jnp.arange(STEPS, dtype=jnp.float64))

    return p, run


def test_clik_tracks_a_circle_while_the_vehicle_drifts(tracking):
    p, run = tracking
    _, (err, pos) = run(p)
    err, pos = np.asarray(err), np.asarray(pos)
    assert err[100:].max() < _TRACKING_TOLERANCE, err[100:].max()  # after 1 s of transient
    assert np.linalg.norm(pos[-1] - pos[0]) > 0.1  # the vehicle really drifted


def test_clik_without_feedback_does_not_track(tracking):
    # the same loop with K = 0 (feed-forward only) drifts off: the feedback is what tracks
    p, run = tracking
    from hippojax.types import replace

    _, (err, _) = run(replace(p, K_p=p.K_p * 0, K_o=p.K_o * 0))
    # 9.6 mm, 14 times the tracked error (0.68 mm); 10.0 mm before FeelHippo's added mass became the
    # spheroid's (issue 4), when this bound was 5x the tolerance and held by 0.2 %
    assert np.asarray(err).max() > 3 * _TRACKING_TOLERANCE
