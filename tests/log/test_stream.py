"""stream_rollout: chunked simulate-and-log, pipelined on a thread or inline, gives the same run."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax.log import McapLogWriter, read_run, read_topics, stream_rollout, world_logger

_DT_NS = 20_000_000
_N = 3


def _step(x):
    """A damped, forced spin of each vehicle: x (N, 12) [eta, nu]; out = (x_next, tau)."""
    eta, nu = x[:, :6], x[:, 6:]
    tau = jnp.stack([jnp.full((_N,), 1.0), jnp.zeros(_N), 0.1 * jnp.sin(eta[:, 0]), jnp.zeros(_N),
                     jnp.zeros(_N), jnp.linspace(0.1, 0.3, _N)], axis=1)
    nu = nu + 0.02 * (tau - 0.5 * nu)
    x = jnp.concatenate([eta + 0.02 * nu, nu], axis=1)
    return x, (x, tau)


_X0 = jnp.zeros((_N, 12)).at[:, 1].set(jnp.arange(_N, dtype=jnp.float64))


def _write(path, *, pipelined, ros2=False, steps=237, chunk_steps=50, flush_interval_s=1.0, extra=None):
    names = [f"auv{i}" for i in range(_N)]
    calls = []
    with McapLogWriter(path, names, ros2=ros2, flush_interval_s=flush_interval_s) as w:
        x0 = np.asarray(_X0)
        w.write_states(np.array([0], np.int64), x0[None, :, :6], x0[None, :, 6:])

        def log(k0, outs):
            x, tau = outs
            assert isinstance(x, np.ndarray) and x.shape[0] == tau.shape[0]
            t = (k0 + np.arange(x.shape[0], dtype=np.int64)) * _DT_NS
            w.write_states(t + _DT_NS, x[..., :6], x[..., 6:])
            w.write_series("control/tau", t, tau)
            calls.append((k0, x.shape[0], threading.get_ident()))
            if extra is not None:
                extra(k0)

        final = stream_rollout(_step, _X0, steps, log, chunk_steps=chunk_steps, pipelined=pipelined)
    return np.asarray(final), calls


@pytest.mark.parametrize("ros2", [False, True])
def test_pipelined_and_inline_write_the_same_run(tmp_path, ros2):
    steps = 237
    f_pipe, calls_pipe = _write(tmp_path / "pipe.mcap", pipelined=True, ros2=ros2)
    f_inl, calls_inl = _write(tmp_path / "inline.mcap", pipelined=False, ros2=ros2)
    # chunks of 50 and a last one of 37, in order; the pipelined ones on another thread
    expect = [(k0, min(50, steps - k0)) for k0 in range(0, steps, 50)]
    assert [c[:2] for c in calls_pipe] == [c[:2] for c in calls_inl] == expect
    assert {c[2] for c in calls_pipe} != {threading.get_ident()}
    assert {c[2] for c in calls_inl} == {threading.get_ident()}
    np.testing.assert_array_equal(f_pipe, f_inl)

    a, b = read_run(tmp_path / "pipe.mcap"), read_run(tmp_path / "inline.mcap")
    assert a.n_steps == b.n_steps == steps + 1
    np.testing.assert_array_equal(a.t_ns, np.arange(steps + 1) * _DT_NS)
    np.testing.assert_array_equal(a.t_ns, b.t_ns)
    np.testing.assert_array_equal(a.eta, b.eta)
    np.testing.assert_array_equal(a.nu, b.nu)
    assert sorted(a.series) == sorted(b.series) == ["control/tau"]
    np.testing.assert_array_equal(a.series["control/tau"], b.series["control/tau"])

    # and the same run as one scan of all the steps, with the last state returned
    _, (xs, taus) = jax.lax.scan(lambda c, _: _step(c), _X0, None, length=steps)
    xs = np.asarray(xs)
    np.testing.assert_allclose(a.eta[1:], xs[..., :6], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.nu[1:], xs[..., 6:], rtol=1e-12, atol=1e-12)
    # tau of step k is logged at t_k; read_run holds the last one onto t_T
    np.testing.assert_allclose(a.series["control/tau"][:-1], np.asarray(taus), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f_pipe, xs[-1], rtol=1e-12, atol=1e-12)
    # the viewing topics are there at the full rate for every vehicle
    topic = "/auv2/pose"
    assert read_topics(tmp_path / "pipe.mcap", topics=[topic])[topic]["log_time_ns"].shape[0] == steps + 1


def test_a_failing_logger_stops_the_run_and_raises_here(tmp_path):
    seen = []

    def log(k0, outs):
        seen.append(k0)
        if k0 == 20:
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        stream_rollout(_step, _X0, 200, log, chunk_steps=10, pipelined=True)
    assert seen[:3] == [0, 10, 20] and len(seen) == 3  # nothing logged after the failure
    with pytest.raises(ValueError, match="chunk_steps"):
        stream_rollout(_step, _X0, 10, log, chunk_steps=0)


def test_timed_flush_holds_while_streaming(tmp_path):
    """With logging on the stream's thread, what was logged > flush_interval_s ago is in the file."""
    path = tmp_path / "live.mcap"
    seen: dict[int, int] = {}

    def peek(k0):
        if k0 == 40:  # chunks 0..3 logged: wait past the flush interval, then read the open file
            time.sleep(0.6)
            seen[k0] = read_run(path).n_steps

    _write(path, pipelined=True, steps=100, chunk_steps=10, flush_interval_s=0.2, extra=peek)
    assert seen[40] >= 1 + 50  # the initial state and steps 0..49 (chunks up to k0 = 40)
    assert read_run(path).n_steps == 101


class _State(NamedTuple):
    k: jax.Array
    x: jax.Array


def test_world_logger_writes_states_swarm_sphere_obstacles_and_internals(tmp_path):
    """The swarm world's outputs (x, eta_d, thrust, tau) at the right times, with a stand-in world."""
    dt = 0.05
    world = SimpleNamespace(
        dt=np.float32(dt), swarm=SimpleNamespace(R=np.float32(3.0)),
        mission=SimpleNamespace(G0=np.array([0.0, 0.0, 5.0]), G_vel=np.array([0.1, 0.0, 0.0]),
                                obstacles=np.array([[12.0, 0.3, 5.0]]), obstacle_radius=np.array([1.0])))

    def step(s):
        x_next, (_, tau) = _step(s.x)
        eta_d = s.x[:, :6] + 1.0
        thrust = jnp.stack([tau[:, 0], tau[:, 5], -tau[:, 0], jnp.full((_N,), s.k, tau.dtype)], axis=1)
        return _State(s.k + 1, x_next), (x_next, eta_d, thrust, tau)

    s0 = _State(jnp.asarray(7, jnp.int32), _X0)  # a run that goes on from step 7
    steps = 45
    path = tmp_path / "world.mcap"
    with McapLogWriter(path, [f"auv{i}" for i in range(_N)]) as w:
        final = stream_rollout(step, s0, steps, world_logger(w, world, s0), chunk_steps=20)
    assert int(final.k) == 7 + steps
    rec = read_run(path)
    dt_ns = 50_000_000
    np.testing.assert_array_equal(rec.t_ns, (7 + np.arange(steps + 1)) * dt_ns)
    _, (xs, taus) = jax.lax.scan(lambda c, _: _step(c), _X0, None, length=steps)
    np.testing.assert_allclose(rec.eta[0], np.asarray(_X0)[:, :6])
    np.testing.assert_allclose(rec.eta[1:], np.asarray(xs)[..., :6], rtol=1e-12, atol=1e-12)
    spheres = {s.name: s for s in rec.spheres}
    assert spheres["swarm"].kind == "swarm" and spheres["swarm"].radius == 3.0
    t_s = rec.t_ns * 1e-9
    np.testing.assert_allclose(spheres["swarm"].center, world.mission.G0 + world.mission.G_vel * t_s[:, None])
    np.testing.assert_array_equal(spheres["obstacle0"].center, [12.0, 0.3, 5.0])
    assert spheres["obstacle0"].radius == 1.0
    # internals at t_k (the step's start): row j is step j; thrust's last column is k
    assert rec.series["control/thrust"].shape == (steps + 1, _N, 4)
    np.testing.assert_array_equal(rec.series["control/thrust"][:-1, 0, 3], 7 + np.arange(steps))
    np.testing.assert_allclose(rec.series["control/tau"][:-1], np.asarray(taus), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rec.series["control/eta_d"][1:-1], np.asarray(xs)[:-1, :, :6] + 1.0, rtol=1e-12)
