"""World step and batched rollout: no recompilation on new values, non-finite reporting,
and gradients of a scenario cost with respect to the swarm gains."""

import jax
import jax.numpy as jnp
import pytest
from jax.test_util import check_grads

from hippojax import dynamics as dyn
from hippojax import sim
from hippojax.swarm import metrics as mt
from hippojax.swarm import scenarios as sc

STEPS = 40  # 2 s: enough for the thrusters and PID to respond, short enough for CI


@pytest.fixture(scope="module")
def spec():
    return sc.swarm_7_1(duration=STEPS * 0.05)


def _batch(spec, n=2):
    return sim.stack([sim.init_state(spec.world, spec.eta0 + 0.1 * k, jax.random.key(k)) for k in range(n)])


def test_no_recompile_when_only_values_change(spec):
    s0 = _batch(spec)
    sim.simulate(spec.world, s0, STEPS)
    before = sim._simulate._cache_size()
    w2 = sim.World(vehicle=spec.world.vehicle, control=spec.world.control,
                   swarm=dyn_replace(spec.world.swarm, k_p=spec.world.swarm.k_p * 1.5, R=spec.world.swarm.R + 0.5),
                   mission=spec.world.mission, comms=sc.comms_setting("dropout 20 %", 0.05), dt=spec.world.dt)
    _, traj = sim.simulate(w2, _batch(spec), STEPS)
    assert sim._simulate._cache_size() == before
    assert traj.x.shape == (2, STEPS + 1, 5, 12)


def dyn_replace(obj, **kw):
    from hippojax.types import replace

    return replace(obj, **kw)


def test_non_finite_reports_scenario_and_step(spec):
    s0 = _batch(spec, 2)  # the batch size of the other test: no extra compile
    bad_x = s0.x.at[1, 2, 6].set(jnp.nan)
    s0 = dyn_replace(s0, x=bad_x)
    with pytest.raises(dyn.NonFiniteError) as e:
        sim.simulate(spec.world, s0, STEPS)
    assert e.value.scenario == 1 and e.value.step == 0


def test_check_grads_of_cost_wrt_gains(spec):
    # Euler keeps the differentiated graph (and CI's compile time) small; the gradient path
    # through potentials, PID, allocation and dynamics is the same as with RK4.
    world = dyn_replace(spec.world, method="euler")
    s0 = sim.init_state(world, spec.eta0, spec.key)
    steps = 10

    def cost(gains):
        k_s, k_p, k_v = gains
        sw = dyn_replace(world.swarm, k_s=k_s, k_p=k_p, k_v=k_v)
        w = dyn_replace(world, swarm=sw)
        _, traj = sim.rollout(w, s0, steps)
        err = mt.formation_error(sw, w.mission, traj.t, traj.x[..., :3])
        return jnp.mean(err**2) + 1e-4 * jnp.mean(traj.thrust**2)

    gains = (world.swarm.k_s, world.swarm.k_p, world.swarm.k_v)
    jcost = jax.jit(cost)
    # check_grads compares reverse mode with central differences along random directions
    # (eps 1e-5 in float64: truncation ~1e-10 relative, so 1e-4 leaves room for round-off).
    check_grads(jcost, (gains,), order=1, modes=("rev",), eps=1e-5, atol=1e-5, rtol=1e-4)
