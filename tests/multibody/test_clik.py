"""DLS CLIK (5.6)-(5.11) tracking a Cartesian path while the I-AUV floats in a current, and the
null-space term (5.8)-(5.10) raising the manipulability on the way."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax.dynamics import multibody as mb
from hippojax.dynamics.arm import manipulability

# the bound on the end-effector tracking error, m
_TRACKING_TOLERANCE = 1e-3
STEPS, DT = 300, 0.01
# A start near a singularity that the self-motion can leave: the wrist almost aligned
# (q6 = 0.02, axes 5 and 7 nearly parallel) with the forearm rolled (q5 = 1.2), so the
# swivel's share of dw/dq is large (|N dw/dq| / |dw/dq| ~ 0.5; at an ordinary posture it is
# ~0.03). w0 = 6.2e-4, about a third of an ordinary posture's 1.8e-3.
Q_NEAR_SINGULAR = (0.2, 0.4, -0.2, 0.9, 1.2, 0.02, 0.0)
# 300 rad/s per unit of dw/dq moves the swivel at ~0.3 rad/s here (module doc of _clik)
K0 = 300.0
# Measured with K0 (float64, this path): w averaged over the run 1.49e-3 with the null-space
# term vs 1.06e-3 without (ratio 1.40), final 2.17e-3 vs 1.33e-3 (1.64). Asserted with margin:
_MEAN_RATIO = 1.25
_FINAL_RATIO = 1.4
# the stated positive floor on w along the k0 > 0 run: below the start's 6.2e-4, far from 0
_W_FLOOR = 5e-4


@pytest.fixture(scope="module")
def setup():
    robot = hv.iauv()
    mp, arm = robot.multibody, robot.arm
    current = jnp.asarray([0.05, 0.025, 0.0])  # 5.6 cm/s: the unactuated vehicle drifts ~6 cm in 3 s

    @jax.jit
    def run(gains, q_arm):
        x0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), q_arm, jnp.zeros(13)])
        T0 = mb.end_effector_pose(mp, x0[:14])

        def body(x, t):
            # a 3 cm circle in the n frame's x-y plane, 8 s period, orientation held
            w = 2 * jnp.pi / 8.0
            c = jnp.asarray([1.0, 0.0, 0.0])
            off = 0.03 * (jnp.asarray([jnp.cos(w * t), jnp.sin(w * t), 0.0]) - c)
            vel = 0.03 * w * jnp.asarray([-jnp.sin(w * t), jnp.cos(w * t), 0.0])
            p_d = T0[:3, 3] + off
            v_d = jnp.concatenate([vel, jnp.zeros(3)])
            x1, e = mb.clik_step(mp, arm, x, p_d, v_d, T0[:3, :3], gains, jnp.asarray(DT), current)
            return x1, (jnp.linalg.norm(e[:3]), manipulability(arm, x[7:14]), x[:3])

        return jax.lax.scan(body, x0, DT * jnp.arange(STEPS, dtype=jnp.float64))

    def go(k0):
        _, out = run(_gains(k0), jnp.asarray(Q_NEAR_SINGULAR))
        return tuple(np.asarray(a) for a in out)

    # both runs share one compile: k0 is a leaf
    return dict(on=go(K0), off=go(0.0), robot=robot)


def _gains(k0):
    return mb.ClikGains(K=jnp.asarray(20.0), damping=jnp.asarray(1e-3), k0=jnp.asarray(k0), k_v=jnp.asarray(40.0))


def test_clik_tracks_path_while_vehicle_drifts(setup):
    for key in ("on", "off"):
        err, _, pos = setup[key]
        assert err.max() < _TRACKING_TOLERANCE, (key, err.max())
        assert np.linalg.norm(pos[-1] - pos[0]) > 0.04  # the vehicle really drifted


def test_null_space_term_raises_manipulability(setup):
    (_, w_on, _), (_, w_off, _) = setup["on"], setup["off"]
    assert w_on[0] == w_off[0]  # the same start
    assert w_on.mean() > _MEAN_RATIO * w_off.mean(), (w_on.mean(), w_off.mean())
    assert w_on[-1] > _FINAL_RATIO * w_off[-1], (w_on[-1], w_off[-1])
    # kept away from zero along the whole run (5.10)
    assert w_on.min() > _W_FLOOR, w_on.min()


def test_floating_arm_block_has_the_fixed_base_manipulability(setup):
    # clik_rates climbs the fixed-base w(q_arm); the arm block of the floating Jacobian (in n)
    # must have the same w, or the gradient would climb the wrong function
    robot = setup["robot"]
    q = jnp.concatenate([jnp.asarray([0.3, -0.1, 0.2]), jnp.asarray([0.9, 0.1, -0.3, 0.2]) / np.sqrt(0.95),
                         jnp.asarray(Q_NEAR_SINGULAR)])
    J = jax.jit(mb.end_effector_jacobian)(robot.multibody, q)[:, 6:]
    w_n = np.sqrt(np.linalg.det(np.asarray(J @ J.T)))
    np.testing.assert_allclose(w_n, float(manipulability(robot.arm, q[7:])), rtol=1e-9)
