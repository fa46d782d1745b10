"""``hippojax demo``: the thesis's cooperative transport (§7.3), simulated, logged and summarised.

Four I-AUVs (FeelHippo made fully actuated, with the 7-DOF arm of table 5.1) grip a 0.8 m plate
at its corners and carry it past a spherical obstacle: potentials (chapter 6) plan the object's
and each vehicle's motion, a 6-DOF PID (5.28)-(5.29) flies each vehicle, a CLIK (§5.1.3.2) drives
each arm, and the grippers hold the plate through the closed-chain constraints (DAE (5.15),
Baumgarte), all in one ``lax.scan`` (:func:`hippojax.sim.transport_simulate`;
:mod:`hippojax.swarm.transport` for every number). Prints the metrics, writes the run as an
MCAP (``runs/demo.mcap``: vehicles, arm links and the plate as bodies; the obstacle and the
influence spheres of Fig. 7.16 as spheres; open it with ``hippojax view``) and a PNG like
Fig. 7.23. float64 by default (x64 is switched on for the demo only); ``--float32`` stays within
0.1 mm of it over the 70 s run (tests/swarm/test_transport.py).

Most of a first run's time is XLA compiling: the closed loop and the few hundred small
computations that build the scenario. The demo keeps JAX's persistent compilation cache, every
compiled computation however small, in ``~/.cache/hippojax/jax`` (``HIPPOJAX_CACHE=DIR`` moves it,
``HIPPOJAX_CACHE=off`` turns it off): on an idle 2-core CPU the whole command took 55 s the first
time and 17 s the second (2.4 MB of cache).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

VEHICLE_NAMES = [f"iauv{k + 1}" for k in range(4)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=90.0, help="simulated seconds (default 90)")
    parser.add_argument("--dt", type=float, default=0.02, help="control and integration step, s (default 0.02)")
    parser.add_argument("--float32", action="store_true", help="simulate in float32 (default float64)")
    parser.add_argument("--out", default="runs", help="folder for demo.mcap and demo.png (default runs/)")


def simulate(duration: float = 90.0, dt: float = 0.02, dtype=None, comms: str = "perfect"):
    """Runs §7.3 once. Returns (spec, traj, metrics dict of floats, wall seconds, steps).

    ``traj`` is the :class:`hippojax.sim.TransportTrajectory` of the one scenario (batch axis
    removed); wall time excludes the compile.
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    dtype = dtype or jnp.float64
    spec = sc.transport_7_3(duration=duration, dt=dt, dtype=dtype, comms=comms)
    w = spec.world
    s0 = sim.stack([sim.transport_init(w, spec.qs0, spec.key)])
    jax.block_until_ready(sim.transport_simulate(w, s0, spec.steps, check=False))  # compile
    t0 = time.perf_counter()
    _, traj = sim.transport_simulate(w, s0, spec.steps)
    jax.block_until_ready(traj.x)
    wall = time.perf_counter() - t0
    traj = jax.tree.map(lambda a: a[0], traj)
    m = metrics(spec, traj)
    return spec, traj, {k: float(v) for k, v in m.items() if np.ndim(v) == 0}, wall, spec.steps


def metrics(spec, traj):
    """:func:`hippojax.swarm.transport.transport_summary` of one unbatched trajectory."""
    from hippojax import sim
    from hippojax.swarm import transport as tr

    w = spec.world
    robot = w.chain.robot
    qs, _, q_obj, _ = sim.split_chain_state(traj.x, 4, robot.nq, robot.nv)
    return tr.transport_summary(w.params, w.mission, traj.t, q_obj, qs[..., :3], traj.x_ee, traj.psi, traj.tau, w.dt,
                                traj.arm_ext)


def record(spec, traj, m: dict, every: int = 10):
    """A RunRecord of one §7.3 trajectory, thinned to every ``every``-th step."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from hippojax import control, dynamics, sim
    from hippojax.dynamics import multibody as mb
    from hippojax.log import Body, RunRecord, Sphere

    w = spec.world
    robot, arm = w.chain.robot, spec.iauv.arm
    x = jnp.asarray(traj.x[::every], jnp.float64)
    t = np.asarray(traj.t[::every], np.float64)
    qs, vs, q_obj, _ = sim.split_chain_state(x, 4, robot.nq, robot.nv)
    euler = jax.vmap(jax.vmap(dynamics.euler_from_quat))(qs[..., 3:7])
    eta = np.concatenate([np.asarray(qs[..., :3]), np.asarray(euler)], axis=-1)
    poses = np.asarray(jax.vmap(jax.vmap(lambda q: mb.body_poses(robot.astype(jnp.float64), q)))(qs))  # (T, K, 8, 4, 4)
    bodies = []
    radius, length, centre = (np.asarray(a, np.float64) for a in (arm.link_radius, arm.link_length, arm.link_center))
    for k in range(4):
        for i in range(arm.n):
            T = poses[:, k, i + 1]
            pos = T[:, :3, 3] + T[:, :3, 2] * centre[i]
            quat = np.asarray(jax.vmap(control.quat_from_rotation)(jnp.asarray(T[:, :3, :3])))
            bodies.append(Body(f"{VEHICLE_NAMES[k]}/link{i + 1}", pos, quat, parent_vehicle=k, shape="cylinder",
                               size=(float(radius[i]), float(length[i]))))
    size = tuple(float(2 * h) for h in np.asarray(w.mission.object_half))
    bodies.append(Body("object", np.asarray(q_obj[:, :3]), np.asarray(q_obj[:, 3:7]), shape="box", size=size))
    mis, sw = w.mission, w.params.swarm
    spheres = []
    for j, (c, r) in enumerate(zip(np.asarray(mis.obstacles, np.float64), np.asarray(mis.obstacle_radius, np.float64))):
        spheres.append(Sphere(f"obstacle{j}", c, float(r), kind="obstacle"))
        spheres.append(Sphere(f"obstacle{j}/influence", c, float(r + sw.d_O), kind="obstacle_influence"))
    G = np.asarray(mis.G0, np.float64)[None] + np.asarray(mis.G_vel, np.float64)[None] * t[:, None]
    spheres.append(Sphere("goal G_d(t)", G, 0.05, kind="swarm"))
    x_ee = np.asarray(traj.x_ee[::every], np.float64)
    for k in range(4):  # Fig. 7.16: red, the vehicle-object potential; green, the vehicle-vehicle one
        # the arm-collision bound R_min around the gripper (R_max bounds the arm's own extension,
        # shoulder to wrist: hippojax.swarm.transport)
        spheres.append(Sphere(f"{VEHICLE_NAMES[k]}/arm collision R_min", x_ee[:, k], float(sw.R_min),
                              kind="object_influence"))
        spheres.append(Sphere(f"{VEHICLE_NAMES[k]}/collision d_c", np.asarray(qs[:, k, :3]), float(sw.d_c) / 2,
                              kind="vehicle_influence"))
    tau = np.asarray(traj.tau, np.float64)
    tau = np.concatenate([tau[:1], tau])[::every]
    psi = np.asarray(traj.psi[::every], np.float64)
    return RunRecord(
        t_ns=np.round(t * 1e9).astype(np.int64), vehicle_names=list(VEHICLE_NAMES), eta=eta, nu=np.asarray(vs[..., :6]),
        bodies=bodies, spheres=spheres,
        series={"control/tau": tau.reshape(len(t), -1), "chain/drift": np.linalg.norm(psi[..., :3], axis=-1),
                "object/plan": np.asarray(np.concatenate([traj.p_obj_d[:1], traj.p_obj_d])[::every], np.float64)},
        series_columns={"control/tau": [f"{VEHICLE_NAMES[k]}/{c}" for k in range(4) for c in
                                        ["X", "Y", "Z", "K", "M", "N"] + [f"q{i + 1}" for i in range(arm.n)]],
                        "chain/drift": list(VEHICLE_NAMES), "object/plan": ["x", "y", "z"]},
        metadata={"scenario": spec.name, "vehicle": "iauv", "thesis": "§7.3"},
        config={"dt_s": float(w.dt), "steps": int(spec.steps), **m},
    )


def plot_xy(path: Path, spec, traj, title: str = "§7.3 cooperative transport: XY plane (like Fig. 7.23)") -> Path:
    """XY view: vehicles' and object's paths, the obstacle, the object at the start (blue), at the
    obstacle's largest effect (black: the nearest approach) and at the end (red), and the object's
    error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from hippojax import sim
    from hippojax.dynamics import rotation_matrix_from_quat

    w = spec.world
    robot = w.chain.robot
    x = np.asarray(traj.x, np.float64)
    t = np.asarray(traj.t, np.float64)
    qs, _, q_obj, _ = sim.split_chain_state(x, 4, robot.nq, robot.nv)
    mis = w.mission
    c, r = np.asarray(mis.obstacles[0], np.float64), float(mis.obstacle_radius[0])
    d_obs = np.linalg.norm(q_obj[:, :3] - c[None], axis=1)
    k_near = int(np.argmin(d_obs))
    half = np.asarray(mis.object_half, np.float64)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 8), gridspec_kw=dict(height_ratios=[2.2, 1]))
    G = np.asarray(mis.G0)[None] + np.asarray(mis.G_vel)[None] * t[:, None]
    ax.plot(G[:, 0], G[:, 1], "r--", lw=1, label="goal G_d(t)")
    ax.add_patch(plt.Circle((c[0], c[1]), r, color="0.4", alpha=0.6, label="obstacle"))
    ax.add_patch(plt.Circle((c[0], c[1]), r + float(w.params.swarm.d_O), color="0.4", fill=False, ls=":"))
    for k in range(4):
        ax.plot(qs[:, k, 0], qs[:, k, 1], lw=0.8, label=VEHICLE_NAMES[k])
    ax.plot(q_obj[:, 0], q_obj[:, 1], "k", lw=1.5, label="object centre")
    corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1], [1, 1]]) * half[:2]
    for idx, colour, label in ((0, "b", "start"), (k_near, "k", "nearest the obstacle"), (-1, "r", "end")):
        R = np.asarray(rotation_matrix_from_quat(q_obj[idx, 3:7]))
        pts = q_obj[idx, None, :2] + corners @ R[:2, :2].T
        ax.fill(pts[:, 0], pts[:, 1], color=colour, alpha=0.35, label=f"object, {label} (t = {t[idx]:.0f} s)")
        for k in range(4):
            ax.plot(qs[idx, k, 0], qs[idx, k, 1], "o", color=colour, ms=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (north) [m]")
    ax.set_ylabel("y (east) [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc="lower left")
    err = np.linalg.norm(q_obj[:, :3] - G, axis=1)
    bx.plot(t, err, "k", lw=1, label="object position error to G_d(t) [m]")
    bx.plot(t, np.linalg.norm(np.asarray(traj.psi, np.float64)[..., :3], axis=-1).max(axis=1) * 100, "m", lw=1,
            label="max grasp drift [cm]")
    bx.set_xlabel("t [s]")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def compilation_cache() -> str | None:
    """Turns on JAX's persistent compilation cache (module doc); returns its folder, or None if off."""
    import jax

    path = os.environ.get("HIPPOJAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "hippojax", "jax"))
    if path.strip().lower() in ("", "0", "off", "none", "false"):
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return path


def run(args: argparse.Namespace) -> int:
    import jax
    import jax.numpy as jnp

    from hippojax.log import write_run

    jax.config.update("jax_enable_x64", True)
    compilation_cache()
    dtype = jnp.float32 if args.float32 else jnp.float64
    t0 = time.perf_counter()
    spec, traj, m, wall, steps = simulate(args.duration, args.dt, dtype)
    total = time.perf_counter() - t0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    every = max(1, int(round(0.1 / args.dt)))  # 10 Hz for the viewer
    mcap_path = write_run(out / "demo.mcap", record(spec, traj, m, every))
    png_path = plot_xy(out / "demo.png", spec, traj)
    sw = spec.world.params.swarm
    print("hippojax demo: §7.3 cooperative transport, four I-AUVs carry a plate past a spherical obstacle")
    print(f"  simulated            {args.duration:.1f} s in {steps} steps of {args.dt} s "
          f"({'float32' if args.float32 else 'float64'}, semi-implicit Euler)")
    print(f"  object error         final {m['final_object_error']:.3f} m, max {m['max_object_error']:.3f} m "
          f"(to the moving goal); attitude final {m['final_object_attitude_error']:.4f} rad")
    print(f"  obstacle clearance   object {m['min_object_clearance']:.3f} m, vehicles "
          f"{m['min_vehicle_clearance']:.3f} m (surface to surface / centre)")
    print(f"  end-effector dist.   [{m['min_ee_distance']:.3f}, {m['max_ee_distance']:.3f}] m "
          f"from the vehicle (>= R_min = {float(sw.R_min)} m)")
    print(f"  arm extension        [{m['min_arm_extension']:.3f}, {m['max_arm_extension']:.3f}] m shoulder-wrist "
          f"(<= R_max = {float(sw.R_max)} m; elbow straight at 0.300 m)")
    print(f"  constraint drift     {m['max_drift_position'] * 1e3:.3f} mm, {m['max_drift_rotation'] * 1e3:.3f} mrad")
    print(f"  control effort       {m['control_effort']:.1f} N^2 s")
    print(f"  settling time        {m['settling_time']:.1f} s (object within 5 cm of the goal)")
    print(f"  wall time            {wall:.2f} s (compile excluded; {total:.1f} s in all), "
          f"{4 * steps / wall:,.0f} I-AUV-steps/s")
    print(f"  run                  {mcap_path}  (hippojax view {mcap_path})")
    print(f"  plot                 {png_path}")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    sys.exit(run(parser.parse_args()))
