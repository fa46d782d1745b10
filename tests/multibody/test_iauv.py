"""The built-in I-AUV (iauv.toml): loads, is consistent, and its MJCF matches."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax.dynamics import multibody as mb
from hippojax.dynamics._mjcf import iauv_mjcf

# MuJoCo's total mass is a sum of the same float64 numbers
_MASS_TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def robot():
    return hv.iauv()


def test_iauv_loads_fully_actuated_with_arm(robot):
    assert robot.vehicle.controlled_dofs == (0, 1, 2, 3, 4, 5)
    assert robot.arm.n == 7
    assert robot.multibody.nv == 13
    # arm front-bottom (Fig. 5.6): mount ahead of the CG and below it
    assert float(robot.arm.b_p_0[0]) > 0 and float(robot.arm.b_p_0[2]) > 0
    tau = robot.saturate(jnp.asarray([100.0, -100.0, 0.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(tau[:2], [robot.wrench_max[0], -robot.wrench_max[1]])
    # the whole I-AUV in MuJoCo weighs what the multibody model weighs
    model = mujoco.MjModel.from_xml_string(iauv_mjcf(robot.vehicle, robot.arm))
    total = float(jnp.sum(robot.multibody.weight) / robot.vehicle.g)
    assert abs(sum(model.body_mass) - total) < _MASS_TOLERANCE * total
    # nearly neutral: the heavy arm roughly cancels FeelHippo's 1 % reserve buoyancy
    net = float(jnp.sum(robot.multibody.buoyancy) - jnp.sum(robot.multibody.weight))
    assert abs(net) < 0.02 * float(jnp.sum(robot.multibody.weight))


def test_iauv_toml_rejects_unknown_keys(tmp_path):
    from importlib import resources
    text = (resources.files("hippojax.vehicles") / "iauv.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("d3 = 0.15", "d3 = 0.15\nd4 = 0.1"))
    with pytest.raises(ValueError, match="d4"):
        hv._iauv.load_iauv(bad)


def test_iauv_hovers_nearly_still(robot):
    x0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), jnp.zeros(7), jnp.zeros(13)])
    xs = mb.rollout(robot.multibody, x0, jnp.zeros((50, 13)), 0.01)
    # half a second with no input: nearly neutral and damped, it barely moves
    assert float(jnp.max(jnp.abs(xs[-1, :3]))) < 0.05
    assert bool(jnp.all(jnp.isfinite(xs)))
