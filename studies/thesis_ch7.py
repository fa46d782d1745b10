"""Thesis chapter 7, §7.1-§7.3: the swarm simulations, their figures and a metrics table.

Runs (FeelHippo-like vehicles, potentials + comms + 4-DOF PID + allocation + RK4 dynamics):
  * §7.1 swarm control and §7.2 obstacle avoidance, each under the comms settings of
    ``scenarios.COMMS_SETTINGS`` (perfect, 1 s delay, 20 % dropout, 0.5 m range noise, TDMA),
    batched over the settings in one ``vmap``;
  * two local minima of the potential field: the symmetric line start, and the thesis's free
    sphere interior (k_in = 0) from the §7.1 start, which traps a vehicle at the centre.
Writes under runs/thesis_ch7/: PNG figures (initial/final configurations like Figs. 7.1/7.7/
7.8/7.14, XY views like 7.15, each vehicle's eta over time like 7.2-7.6 / 7.9-7.13),
metrics.md / metrics.json, and one MCAP per perfect-comms run (hippojax.log.write_run).
  * §7.3 cooperative transport (four I-AUVs with arms carry a plate past an obstacle; closed
    chain, 6-DOF PID, CLIK), 100 s at dt = 0.01 s in float64, under the four comms settings
    (perfect, 1 s delay, 20 % dropout, 0.5 m range noise: they reach the vehicle-collision
    potential; the object's position comes from each vehicle's own gripper), batched: the
    initial configuration with the influence spheres (Figs. 7.16/7.17), the XY view with the object
    at three instants (Figs. 7.22/7.23), each vehicle's eta (Figs. 7.18-7.21), its metrics table
    metrics_7_3.md (with the I-AUVs' steady roll/pitch, pitch oscillation and yaw error) and
    transport_7_3.mcap. The §7.1/§7.2 table carries FeelHippo's largest roll and pitch.

    python studies/thesis_ch7.py [--out runs/thesis_ch7] [--sections 7.1,7.2,7.3]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
import matplotlib
import numpy as np
from tqdm import tqdm

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from hippojax import sim  # noqa: E402
from hippojax.swarm import metrics as mt  # noqa: E402
from hippojax.swarm import potentials as pot  # noqa: E402
from hippojax.swarm import scenarios as sc  # noqa: E402

jax.config.update("jax_enable_x64", True)  # study only: float64 for the reference figures

NAMES = [f"vehicle {i + 1}" for i in range(5)]
ETA_LABELS = ["x [m]", "y [m]", "z [m]", "roll [rad]", "pitch [rad]", "yaw [rad]"]


def run_settings(make, settings):
    """One scenario under several comms settings, batched (same shapes: one compile)."""
    specs = [make(comms=name, seed=i) for i, name in enumerate(settings)]
    worlds = sim.stack([s.world for s in specs])
    s0 = sim.stack([sim.init_state(s.world, s.eta0, s.key) for s in specs])
    _, traj = sim.simulate(worlds, s0, specs[0].steps, batched_world=True)
    return specs, traj


def metrics_of(spec, traj, i):
    w = spec.world
    m = mt.summary(w.swarm, w.mission, traj.t[i], traj.x[i], traj.thrust[i], w.dt)
    out = {k: np.asarray(v) for k, v in m.items()}
    # roll and pitch are not controlled on FeelHippo (metacentric stability only): how far they went
    ang = np.abs(np.asarray(traj.x[i][..., 3:5]))
    out["max_abs_roll"], out["max_abs_pitch"] = ang[..., 0].max(), ang[..., 1].max()
    return out


def _sphere_circle(ax, G, R, **kw):
    a = np.linspace(0, 2 * np.pi, 100)
    ax.plot(G[1] + R * np.sin(a), G[0] + R * np.cos(a), **kw)


def fig_configs(path, spec, traj, i, title):
    """Initial and final configurations (XY, north up, like Figs. 7.1/7.7), with the swarm sphere."""
    w = spec.world
    x = np.asarray(traj.x[i])
    t = np.asarray(traj.t[i])
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, k, label in ((axes[0], 0, "initial"), (axes[1], -1, "final")):
        G = np.asarray(w.mission.G0 + w.mission.G_vel * t[k])
        _sphere_circle(ax, G, float(w.swarm.R), color="g", lw=1, label="swarm sphere R")
        r_star = float(mt.polygon_radius(w.swarm, 5))
        verts, _ = mt.polygon_vertices(x[k, :, :3], G, r_star)
        if label == "final":
            v = np.asarray(verts)
            ring = v[np.argsort(np.arctan2(v[:, 1] - G[1], v[:, 0] - G[0]))][[0, 1, 2, 3, 4, 0]]
            ax.plot(ring[:, 1], ring[:, 0], "k:", lw=1, label="regular polygon r*")
        for c, r in zip(np.asarray(w.mission.obstacles), np.asarray(w.mission.obstacle_radius)):
            ax.add_patch(plt.Circle((c[1], c[0]), r, color="r", alpha=0.4, label="obstacle"))
        for j in range(5):
            ax.plot(x[k, j, 1], x[k, j, 0], "o", ms=8)
            psi = x[k, j, 5]
            ax.arrow(x[k, j, 1], x[k, j, 0], 0.5 * np.sin(psi), 0.5 * np.cos(psi), head_width=0.15, color="k")
            ax.annotate(str(j + 1), (x[k, j, 1] + 0.2, x[k, j, 0] + 0.2))
        ax.plot(G[1], G[0], "g+", ms=12, label="G_d(t)")
        ax.set_aspect("equal")
        ax.set_xlabel("y (east) [m]")
        ax.set_ylabel("x (north) [m]")
        ax.set_title(f"{title}: {label}, t = {t[k]:.0f} s")
        ax.legend(loc="best", fontsize=7, framealpha=0.5)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_xy(path, spec, traj, i, title):
    """XY trajectories (like Figs. 7.15/7.23) with G_d's path and the obstacle."""
    w = spec.world
    x = np.asarray(traj.x[i])
    t = np.asarray(traj.t[i])
    fig, ax = plt.subplots(figsize=(12, 4.5))
    G = np.asarray(w.mission.G0)[None] + np.asarray(w.mission.G_vel)[None] * t[:, None]
    ax.plot(G[:, 0], G[:, 1], "g--", lw=1, label="G_d(t)")
    for c, r in zip(np.asarray(w.mission.obstacles), np.asarray(w.mission.obstacle_radius)):
        ax.add_patch(plt.Circle((c[0], c[1]), r, color="r", alpha=0.4))
        ax.add_patch(plt.Circle((c[0], c[1]), r + float(w.swarm.d_O), color="r", fill=False, ls=":"))
    for j in range(5):
        ax.plot(x[:, j, 0], x[:, j, 1], lw=1, label=NAMES[j])
        ax.plot(x[0, j, 0], x[0, j, 1], "ko", ms=3)
        ax.plot(x[-1, j, 0], x[-1, j, 1], "k^", ms=5)
    _sphere_circle(ax, G[-1][[1, 0, 2]], float(w.swarm.R), color="g", lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (north) [m]")
    ax.set_ylabel("y (east) [m]")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=6, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_eta(path, traj, i, title):
    """Each vehicle's eta over time (like Figs. 7.2-7.6): one row per vehicle, xyz | angles."""
    x = np.asarray(traj.x[i])
    _plot_eta_rows(path, np.asarray(traj.t[i]), x[..., :3], x[..., 3:6], NAMES[:x.shape[1]], title)


def _plot_eta_rows(path, t, pos, ang, names, title):
    """One row per vehicle: position (T, K, 3) in m | Euler angles (T, K, 3) in rad, over t (T,) s."""
    K = pos.shape[1]
    fig, axes = plt.subplots(K, 2, figsize=(12, 2.6 * K + 0.5), sharex=True)
    for j in range(K):
        for k in range(3):
            axes[j, 0].plot(t, pos[:, j, k], label=ETA_LABELS[k])
            axes[j, 1].plot(t, ang[:, j, k], label=ETA_LABELS[3 + k])
        axes[j, 0].set_ylabel(f"{names[j]}\nposition [m]")
        axes[j, 1].set_ylabel("angle [rad]")
        for a in axes[j]:
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc="right")
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig_error(path, rows):
    fig, ax = plt.subplots(figsize=(9, 4))
    for label, t, err in rows:
        ax.semilogy(t, np.maximum(err, 1e-5), label=label, lw=1)
    ax.axhline(mt.SETTLE_TOLERANCE, color="k", ls=":", lw=1, label="5 cm")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("formation error [m]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def save_mcap(path, spec, traj, i, m):
    try:
        from hippojax.log import write_run
        from hippojax.log._record import RunRecord, Sphere
    except ImportError:
        return None
    every = max(1, int(round(0.1 / float(spec.world.dt))))  # 10 Hz is plenty for the viewer
    t = np.asarray(traj.t[i])[::every]
    x = np.asarray(traj.x[i])[::every]
    w = spec.world
    G = np.asarray(w.mission.G0)[None] + np.asarray(w.mission.G_vel)[None] * t[:, None]
    spheres = [Sphere("swarm", G, float(w.swarm.R), kind="swarm")]
    spheres += [Sphere(f"obstacle{k}", c, float(r)) for k, (c, r) in
                enumerate(zip(np.asarray(w.mission.obstacles), np.asarray(w.mission.obstacle_radius)))]
    thrust = np.asarray(traj.thrust[i])
    thrust = np.concatenate([thrust[:1], thrust])[::every]
    rec = RunRecord(t_ns=np.round(t * 1e9).astype(np.int64), vehicle_names=NAMES, eta=x[..., :6], nu=x[..., 6:],
                    spheres=spheres, series={"control/thrust": thrust.reshape(len(t), -1)},
                    metadata={"scenario": spec.name, "study": "thesis_ch7"},
                    config={k: float(v) for k, v in m.items() if np.ndim(v) == 0})
    return write_run(path, rec)


def _fmt(v, unit=""):
    v = float(v)
    if not np.isfinite(v):
        return "never" if unit == "s" else "-"
    return f"{v:.3f}" if abs(v) < 100 else f"{v:.0f}"


TRANSPORT_COMMS = ["perfect", "delay 1 s", "dropout 20 %", "range noise 0.5 m"]


def fig_7_3_initial(path, spec, traj):
    """Initial configuration (like Figs. 7.16/7.17): vehicles, grippers, plate, the vehicle-object
    (red: the arm collision bound R_min around each gripper; the workspace bound R_max acts on
    the arm's shoulder-wrist extension, hippojax.swarm.transport) and vehicle-vehicle (green,
    d_c / 2 around each vehicle) influence circles, the goal's path (red line) and the obstacle."""
    from hippojax._demo import VEHICLE_NAMES
    from hippojax.dynamics import euler_from_quat

    w = spec.world
    x = np.asarray(traj.x)
    qs, _, q_obj, _ = sim.split_chain_state(x[0], 4, w.chain.robot.nq, w.chain.robot.nv)
    ee = np.asarray(traj.x_ee[0])
    sw, mis = w.params.swarm, w.mission
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    for ax, zoom in ((axes[0], False), (axes[1], True)):
        half = np.asarray(mis.object_half)
        ax.add_patch(plt.Rectangle((q_obj[0] - half[0], q_obj[1] - half[1]), 2 * half[0], 2 * half[1], color="b",
                                   alpha=0.3, label="object"))
        for k in range(4):
            psi = float(np.asarray(euler_from_quat(qs[k, 3:7]))[2])
            ax.plot(qs[k, 0], qs[k, 1], "ko", ms=6)
            ax.plot([qs[k, 0], qs[k, 0] + 0.175 * np.cos(psi)], [qs[k, 1], qs[k, 1] + 0.175 * np.sin(psi)], "k-", lw=3)
            ax.plot([qs[k, 0], ee[k, 0]], [qs[k, 1], ee[k, 1]], "c-", lw=1)
            ax.plot(ee[k, 0], ee[k, 1], "c^", ms=6)
            ax.add_patch(plt.Circle((ee[k, 0], ee[k, 1]), float(sw.R_min), color="r", fill=False, lw=0.8,
                                    label="vehicle-object, arm collision (R_min)" if k == 0 else None))
            ax.add_patch(plt.Circle((qs[k, 0], qs[k, 1]), float(sw.d_c) / 2, color="g", fill=False, lw=0.8,
                                    label="vehicle-vehicle (d_c / 2)" if k == 0 else None))
            ax.annotate(VEHICLE_NAMES[k], (qs[k, 0] + 0.05, qs[k, 1] + 0.05), fontsize=7)
        if not zoom:
            t_end = float(traj.t[-1])
            G = np.asarray(mis.G0)[None] + np.asarray(mis.G_vel)[None] * np.array([[0.0], [t_end]])
            ax.plot(G[:, 0], G[:, 1], "r-", lw=1, label="goal path G_d(t)")
            c, r = np.asarray(mis.obstacles[0]), float(mis.obstacle_radius[0])
            ax.add_patch(plt.Circle((c[0], c[1]), r, color="0.4", alpha=0.6, label="obstacle"))
        else:
            ax.set_xlim(-1.5, 1.5)
            ax.set_ylim(-1.5, 1.5)
        ax.set_aspect("equal")
        ax.set_xlabel("x (north) [m]")
        ax.set_ylabel("y (east) [m]")
        ax.grid(alpha=0.3)
        ax.set_title("§7.3 initial configuration" + (" (zoom, like Fig. 7.17)" if zoom else " (like Fig. 7.16)"))
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_7_3_eta(path, spec, traj):
    """Each I-AUV's eta over time (like Figs. 7.18-7.21)."""
    import jax.numpy as jnp

    from hippojax.dynamics import euler_from_quat

    w = spec.world
    every = 10
    x = np.asarray(traj.x)[::every]
    t = np.asarray(traj.t)[::every]
    qs, _, _, _ = sim.split_chain_state(x, 4, w.chain.robot.nq, w.chain.robot.nv)
    ang = np.asarray(jax.vmap(jax.vmap(euler_from_quat))(jnp.asarray(qs[..., 3:7])))
    _plot_eta_rows(path, t, qs[..., :3], ang, [f"I-AUV {j + 1}" for j in range(4)],
                   "§7.3: eta of each I-AUV (perfect comms)")


def _attitude_7_3(spec, traj):
    """Per-vehicle attitude metrics of one §7.3 run (hippojax.swarm.transport.attitude_summary):
    the worst vehicle's |steady roll|, |steady pitch|, pitch oscillation and yaw error go in the table."""
    import jax.numpy as jnp

    from hippojax.dynamics import euler_from_quat
    from hippojax.swarm import transport as tr

    w = spec.world
    qs, _, _, _ = sim.split_chain_state(np.asarray(traj.x), 4, w.chain.robot.nq, w.chain.robot.nv)
    rpy = np.asarray(jax.vmap(jax.vmap(euler_from_quat))(jnp.asarray(qs[..., 3:7])))
    a = tr.attitude_summary(np.asarray(traj.t), rpy, np.asarray(w.mission.yaw))
    return {k: a[k] for k in ("steady_roll", "steady_pitch", "pitch_oscillation", "max_yaw_error")}


def run_7_3(out: Path) -> str:
    """§7.3 under the four comms settings, batched; figures, MCAP, metrics table (markdown)."""
    from hippojax import _demo
    from hippojax.log import write_run

    specs = [sc.transport_7_3(comms=name, seed=i) for i, name in enumerate(TRANSPORT_COMMS)]
    worlds = sim.stack([s.world for s in specs])
    s0 = sim.stack([sim.transport_init(s.world, s.qs0, s.key) for s in specs])
    with tqdm(total=1, desc="§7.3 x 4 comms settings (compile + 100 s each)") as bar:
        _, traj = sim.transport_simulate(worlds, s0, specs[0].steps, batched_world=True)
        jax.block_until_ready(traj.x)
        bar.update(1)
    head = ("| case | comms | final object error [m] | max object error [m] | object clearance [m] "
            "| vehicle clearance [m] | EE distance [m] (>= R_min) | arm extension [m] (<= R_max) "
            "| drift [mm / mrad] | control effort | settling time (5 cm) [s] "
            "| steady roll / pitch [rad] | pitch oscillation [rad] | max yaw error [rad] |")
    lines = [head, "|" + "---|" * 14]
    results = {}
    for i, name in enumerate(TRANSPORT_COMMS):
        tr_i = jax.tree.map(lambda a, i=i: a[i], traj)
        m = {k: np.asarray(v) for k, v in _demo.metrics(specs[i], tr_i).items()}
        att = _attitude_7_3(specs[i], tr_i)
        m.update({k: np.max(np.abs(v)) for k, v in att.items()})
        sw = specs[i].world.params.swarm
        lines.append(
            f"| §7.3 | {name} | {_fmt(m['final_object_error'])} | {_fmt(m['max_object_error'])} | "
            f"{_fmt(m['min_object_clearance'])} | {_fmt(m['min_vehicle_clearance'])} | "
            f"{m['min_ee_distance']:.3f}-{m['max_ee_distance']:.3f} ({float(sw.R_min)}) | "
            f"{m['min_arm_extension']:.3f}-{m['max_arm_extension']:.3f} ({float(sw.R_max)}) | "
            f"{m['max_drift_position'] * 1e3:.2f} / {m['max_drift_rotation'] * 1e3:.2f} | "
            f"{_fmt(m['control_effort'])} | {_fmt(m['settling_time'], 's')} | "
            f"{m['steady_roll']:.3f} / {m['steady_pitch']:.3f} | {m['pitch_oscillation']:.3f} | "
            f"{m['max_yaw_error']:.3f} |")
        results[f"7.3 / {name}"] = {k: float(v) for k, v in m.items() if np.ndim(v) == 0}
        if i == 0:
            fig_7_3_initial(out / "fig_7_3_initial.png", specs[0], tr_i)
            _demo.plot_xy(out / "fig_7_3_xy.png", specs[0], tr_i)
            fig_7_3_eta(out / "fig_7_3_eta.png", specs[0], tr_i)
            write_run(out / "transport_7_3.mcap", _demo.record(specs[0], tr_i, results[f"7.3 / {name}"], every=10))
    md = "\n".join(lines)
    (out / "metrics_7_3.md").write_text(md + "\n")
    (out / "metrics_7_3.json").write_text(json.dumps(results, indent=1))
    return md


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/thesis_ch7")
    ap.add_argument("--sections", default="7.1,7.2,7.3", help="comma-separated subset of 7.1,7.2,7.3")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sections = {s.strip() for s in args.sections.split(",")}
    md_7_3 = ""
    if "7.3" in sections:
        md_7_3 = run_7_3(out)
        print(md_7_3)
        if not sections & {"7.1", "7.2"}:
            (out / "metrics.md").write_text(md_7_3 + "\n")
            return
    elif (out / "metrics_7_3.md").exists():  # keep the last §7.3 table beside the new 7.1/7.2 one
        md_7_3 = (out / "metrics_7_3.md").read_text().strip()
    settings = list(sc.COMMS_SETTINGS)
    table, err_rows, results = [], [], {}
    jobs = [("7.1", sc.swarm_7_1, settings), ("7.2", sc.swarm_7_2, settings)]
    for key, make, names in tqdm(jobs, desc="scenarios x comms settings"):
        specs, traj = run_settings(make, names)
        for i, name in enumerate(names):
            m = metrics_of(specs[i], traj, i)
            table.append((f"§{key}", name, m))
            err_rows.append((f"§{key} {name}", np.asarray(traj.t[i]), m["formation_error"]))
            results[f"{key} / {name}"] = {k: float(v) for k, v in m.items() if np.ndim(v) == 0}
        tag = key.replace(".", "_")
        fig_configs(out / f"fig_{tag}_configurations.png", specs[0], traj, 0, f"§{key} {specs[0].name}")
        fig_xy(out / f"fig_{tag}_xy.png", specs[0], traj, 0, f"§{key}: XY trajectories (perfect comms)")
        fig_eta(out / f"fig_{tag}_eta.png", traj, 0, f"§{key}: eta of each vehicle (perfect comms)")
        save_mcap(out / f"swarm_{tag}.mcap", specs[0], traj, 0, metrics_of(specs[0], traj, 0))
    # Local minima: symmetric line start; free interior (k_in = 0, the thesis's text).
    lm_specs = [sc.local_minimum(), sc.swarm_7_1(swarm=pot.SwarmParams.create(k_in=0.0))]
    lm_specs[1].name = "centre trap (k_in = 0)"
    worlds = sim.stack([s.world for s in lm_specs])
    s0 = sim.stack([sim.init_state(s.world, s.eta0, s.key) for s in lm_specs])
    _, traj = sim.simulate(worlds, s0, lm_specs[0].steps, batched_world=True)
    for i, spec in enumerate(lm_specs):
        m = metrics_of(spec, traj, i)
        table.append(("local min.", spec.name, m))
        err_rows.append((spec.name, np.asarray(traj.t[i]), m["formation_error"]))
        results[f"local minimum / {spec.name}"] = {k: float(v) for k, v in m.items() if np.ndim(v) == 0}
        tag = ["line", "centre"][i]
        fig_configs(out / f"fig_local_minimum_{tag}.png", spec, traj, i, spec.name)
    fig_error(out / "fig_formation_error.png", err_rows)

    head = ("| case | comms | final formation error [m] | min pair distance [m] | min obstacle clearance [m] "
            "| control effort [N² s] | settling time (5 cm) [s] | local minimum | max roll / pitch [rad] |")
    lines = [head, "|" + "---|" * 9]
    for case, name, m in table:
        lines.append(f"| {case} | {name} | {_fmt(m['final_formation_error'])} | {_fmt(m['min_pair_distance'])} | "
                     f"{_fmt(m['min_obstacle_clearance'])} | {_fmt(m['control_effort'])} | "
                     f"{_fmt(m['settling_time'], 's')} | {'yes' if m['local_minimum'] else 'no'} | "
                     f"{m['max_abs_roll']:.3f} / {m['max_abs_pitch']:.3f} |")
    md = "\n".join(lines)
    (out / "metrics.md").write_text(md + "\n" + (f"\n{md_7_3}\n" if md_7_3 else ""))
    (out / "metrics.json").write_text(json.dumps(results, indent=1))
    print(md)


if __name__ == "__main__":
    main()
