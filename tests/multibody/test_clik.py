"""DLS CLIK (5.6)-(5.11) tracking a Cartesian path while the I-AUV floats in a current."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax.dynamics import multibody as mb
from hippojax.dynamics.arm import manipulability

# the bound on the end-effector tracking error, m
_TRACKING_TOLERANCE = 1e-3
STEPS, DT = 400, 0.01


@pytest.fixture(scope="module")
def setup():
    robot = hv.iauv()
    mp, arm = robot.multibody, robot.arm
    q_arm = jnp.asarray([0.2, 0.4, -0.2, 0.9, 0.1, 0.5, 0.0])
    x0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), q_arm, jnp.zeros(13)])
    T0 = jax.jit(mb.end_effector_pose)(mp, x0[:14])
    current = jnp.asarray([0.1, 0.05, 0.0])  # 10 cm/s: the vehicle drifts ~0.4 m in the run

    @jax.jit
    def run(gains):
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

    return run


def _gains(k0):
    return mb.ClikGains(K=jnp.asarray(20.0), damping=jnp.asarray(1e-3), k0=jnp.asarray(k0), k_v=jnp.asarray(40.0))


def test_clik_tracks_path_while_vehicle_drifts(setup):
    _, (err, w, pos) = setup(_gains(50.0))
    err, w, pos = np.asarray(err), np.asarray(w), np.asarray(pos)
    assert err.max() < _TRACKING_TOLERANCE, err.max()
    assert np.linalg.norm(pos[-1] - pos[0]) > 0.1  # the vehicle really drifted
    # manipulability stays well away from zero along the whole run (5.10)
    assert w.min() > 0.5 * w[0], (w.min(), w[0])
