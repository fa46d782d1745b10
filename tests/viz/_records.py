"""Synthetic RunRecords for the viewer tests: a small swarm carrying an object, and a big swarm."""

from __future__ import annotations

import numpy as np

from hippojax.log._record import Body, RunRecord, Sphere
from hippojax.viz import eta_to_wxyz


def transport_record(n_vehicles: int = 4, n_steps: int = 200, dt_s: float = 0.1, seed: int = 0) -> RunRecord:
    """Vehicles circling an object that moves north at 0.2 m/s, 2 m deep; one arm link each.

    Influence spheres: one around each vehicle (vehicle-vehicle) and one around the object
    (vehicle-object), moving with them, as in the thesis's Fig. 7.16; one fixed obstacle.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps) * dt_s
    obj = np.stack([0.2 * t, np.zeros_like(t), np.full_like(t, 2.0)], 1)  # (T, 3) in n
    ang = 2 * np.pi * np.arange(n_vehicles) / n_vehicles + rng.uniform(0, 0.1)
    eta = np.zeros((n_steps, n_vehicles, 6))
    eta[:, :, 0] = obj[:, None, 0] + 1.5 * np.cos(ang + 0.1 * t[:, None])
    eta[:, :, 1] = 1.5 * np.sin(ang + 0.1 * t[:, None])
    eta[:, :, 2] = 2.0 + 0.2 * np.sin(0.3 * t[:, None] + ang)
    eta[:, :, 5] = ang + 0.1 * t[:, None] + np.pi
    names = [f"auv{k}" for k in range(n_vehicles)]
    bodies = [
        Body("object", obj, np.tile([1.0, 0, 0, 0], (n_steps, 1)), -1, "box", (0.6, 0.3, 0.2)),
    ]
    for k in range(n_vehicles):
        # A link from the vehicle's nose towards the object, axis along its local z.
        mid = 0.5 * (eta[:, k, :3] + obj)
        e = np.zeros((n_steps, 6))
        e[:, 4] = np.pi / 2  # pitch the z axis onto the body x axis
        e[:, 5] = eta[:, k, 5] + np.pi
        bodies.append(Body(f"auv{k}/link1", mid, eta_to_wxyz(e), k, "cylinder", (0.03, 1.2)))
    spheres = [
        Sphere("rock", np.array([4.0, 3.0, 3.0]), 0.8, "obstacle"),
        Sphere("object", obj, 1.0, "object_influence"),
    ]
    spheres += [Sphere(f"auv{k}", eta[:, k, :3], 0.6, "vehicle_influence") for k in range(n_vehicles)]
    return RunRecord(
        t_ns=(t * 1e9).astype(np.int64),
        vehicle_names=names,
        eta=eta,
        bodies=bodies,
        spheres=spheres,
        metadata={"scenario": f"transport seed {seed}"},
    )


def swarm_record(n_vehicles: int = 1000, n_steps: int = 300, dt_s: float = 0.01) -> RunRecord:
    """A grid of vehicles swimming in waves, every vehicle moving every step (the viewer benchmark's scene)."""
    from hippojax._bench.viewer import swarm_record as bench_swarm_record

    return bench_swarm_record(n_vehicles=n_vehicles, n_steps=n_steps, dt_s=dt_s)
