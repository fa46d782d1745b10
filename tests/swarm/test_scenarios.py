"""§7.1 and §7.2 closed loops (potentials + PID + FeelHippo-like dynamics) and the local minimum."""

import jax
import numpy as np
import pytest

from hippojax import sim
from hippojax.swarm import metrics as mt
from hippojax.swarm import scenarios as sc

# Issue 4: formation within 5 cm of the polygon vertices at the end of §7.1.
_FORMATION_TOLERANCE = 0.05
# §7.2 safety margin beyond the obstacle's radius: a FeelHippo hull radius plus 0.2 m.
_OBSTACLE_MARGIN = 0.105 + 0.2
# Issue 4: FeelHippo controls x y z yaw; roll and pitch are left to its metacentric stability (CB
# 15 mm above CG). With strip-theory added mass the Munk moment pitched it to 0.85 rad in §7.1 and
# §7.2 (roll 0.10 rad); with the spheroid's it peaks at 0.11 (§7.1) and 0.19 rad (§7.2), roll 0.03.
_MAX_PITCH = 0.25
_MAX_ROLL = 0.05


def _metrics(spec, traj, i):
    w = spec.world
    return {k: np.asarray(v) for k, v in mt.summary(w.swarm, w.mission, traj.t[i], traj.x[i], traj.thrust[i],
                                                      w.dt).items()}


@pytest.fixture(scope="module")
def run_7_1():
    # One compile for both starts: the §7.1 scattered one and the symmetric line (local minimum).
    spec = sc.swarm_7_1()
    lm = sc.local_minimum()
    s0 = sim.stack([sim.init_state(spec.world, spec.eta0, spec.key), sim.init_state(spec.world, lm.eta0, lm.key)])
    _, traj = sim.simulate(spec.world, s0, spec.steps)
    return spec, traj


@pytest.fixture(scope="module")
def run_7_2():
    spec = sc.swarm_7_2()
    _, traj = sim.simulate(spec.world, sim.stack([sim.init_state(spec.world, spec.eta0, spec.key)]), spec.steps)
    return spec, traj


def test_7_1_converges_to_pentagon_without_collision(run_7_1):
    spec, traj = run_7_1
    m = _metrics(spec, traj, 0)
    assert m["final_formation_error"] < _FORMATION_TOLERANCE
    assert m["min_pair_distance"] > float(spec.world.swarm.d_c)
    assert np.isfinite(m["settling_time"]) and not m["local_minimum"]
    # The vehicles sit on a circle of radius r* around G_d(t), evenly spread (regular pentagon).
    G = np.asarray(spec.world.mission.G0 + spec.world.mission.G_vel * traj.t[0, -1])
    d = np.asarray(traj.x[0, -1, :, :3]) - G
    ang = np.sort(np.arctan2(d[:, 1], d[:, 0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    np.testing.assert_allclose(gaps, 2 * np.pi / 5, atol=_FORMATION_TOLERANCE / 2.0)  # rad ~ m / R


def test_symmetric_start_is_a_local_minimum_detected_by_metrics(run_7_1):
    spec, traj = run_7_1
    m = _metrics(spec, traj, 1)
    assert m["local_minimum"]
    assert m["final_formation_error"] > mt.LOCAL_MINIMUM_ERROR
    assert not np.isfinite(m["settling_time"])
    # It is the symmetry: every vehicle stays on the line of motion (to 1 mm: round-off in the
    # allocation's solve breaks the mirror symmetry at ~1e-5 m, far too weakly to escape).
    np.testing.assert_allclose(np.asarray(traj.x[1, :, :, 1]), 0.0, atol=1e-3)


def test_7_2_avoids_obstacle_and_recovers_formation(run_7_2):
    spec, traj = run_7_2
    m = _metrics(spec, traj, 0)
    assert m["min_obstacle_clearance"] > _OBSTACLE_MARGIN
    assert m["final_formation_error"] < _FORMATION_TOLERANCE
    err = m["formation_error"]
    assert err.max() > 10 * _FORMATION_TOLERANCE  # the obstacle did disturb the formation ...
    assert m["min_pair_distance"] > float(spec.world.swarm.d_c)  # ... without collisions
    # Desired yaw from the direction of motion: at the end every vehicle heads along G_d's velocity (north).
    yaw = np.asarray(traj.x[0, -1, :, 5])
    np.testing.assert_allclose(np.angle(np.exp(1j * yaw)), 0.0, atol=0.05)


@pytest.mark.parametrize("which", ["7.1", "7.2"])
def test_feelhippo_pitch_and_roll_stay_small(which, run_7_1, run_7_2):
    _, traj = run_7_1 if which == "7.1" else run_7_2
    ang = np.abs(np.asarray(traj.x[0, :, :, 3:5]))  # the scattered start (not the line)
    assert ang[..., 1].max() < _MAX_PITCH, ang[..., 1].max(axis=0)
    assert ang[..., 0].max() < _MAX_ROLL, ang[..., 0].max(axis=0)


def test_polygon_radius_balances_forces():
    from hippojax.swarm import planner as pl
    from hippojax.swarm import potentials as pot

    p = pot.SwarmParams.create()
    r = mt.polygon_radius(p, 5)
    ang = 2 * np.pi * np.arange(5) / 5
    pos = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros(5)], axis=1)
    m = sc.mission_7_1()
    m = pl.Mission(G0=m.G0 * 0, G_vel=m.G_vel * 0, obstacles=m.obstacles, obstacle_radius=m.obstacle_radius)
    rel = pos[None, :, :] - pos[:, None, :]
    v = pl.desired_velocity(p, m, jax.numpy.asarray(pos), jax.numpy.asarray(rel), jax.numpy.asarray(0.0))
    assert float(r) > float(p.R)
    np.testing.assert_allclose(np.asarray(v), 0.0, atol=1e-12)  # bisection to 2^-60 of R


@pytest.fixture(scope="module")
def run_7_1_delay():
    # the same 1 s delay with and without dead reckoning, one compile (the worlds differ in values)
    specs = [sc.swarm_7_1(comms="delay 1 s"), sc.swarm_7_1(comms="delay 1 s, no dead reckoning")]
    worlds = sim.stack([s.world for s in specs])
    s0 = sim.stack([sim.init_state(s.world, s.eta0, s.key) for s in specs])
    _, traj = sim.simulate(worlds, s0, specs[0].steps, batched_world=True)
    return specs, traj


def test_7_1_keeps_d_c_under_1_s_delay_with_dead_reckoning(run_7_1_delay):
    specs, traj = run_7_1_delay
    m = _metrics(specs[0], traj, 0)
    assert m["min_pair_distance"] > float(specs[0].world.swarm.d_c), m["min_pair_distance"]
    assert m["final_formation_error"] < _FORMATION_TOLERANCE, m["final_formation_error"]
    # without it the planner acts on 1 s-old positions and the pair that closes fastest overshoots
    # d_c by about its closing speed x 1 s (the reason dead reckoning is on in "delay 1 s")
    raw = _metrics(specs[1], traj, 1)
    assert raw["min_pair_distance"] < m["min_pair_distance"], (raw["min_pair_distance"], m["min_pair_distance"])
