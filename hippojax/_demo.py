"""``hippojax demo``: FeelHippo dives to 2 m, holds depth and turns 90 degrees.

SAUC-e task 1's first leg (thesis §4.2) in closed loop: the 4-DOF PID (5.26)-(5.29) with
hydrostatic compensation, thrust allocation with saturation, first-order thruster lag and
the rk4 Fossen model, all inside one ``lax.scan``. Prints a summary, writes the run as an
MCAP (``runs/demo.mcap``, open it with ``hippojax view``) and a PNG of depth and heading.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default 60)")
    parser.add_argument("--dt", type=float, default=0.05, help="control and integration step, s (default 0.05)")
    parser.add_argument("--depth", type=float, default=2.0, help="target depth, m (default 2)")
    parser.add_argument("--turn-deg", type=float, default=90.0, help="heading change, deg (default 90)")
    parser.add_argument("--out", default="runs", help="folder for demo.mcap and demo.png (default runs/)")


def simulate(duration: float = 60.0, dt: float = 0.05, depth: float = 2.0, turn_deg: float = 90.0):
    """Runs the closed loop; returns (t (T+1,), x (T+1, 12), thrust (T, 4), wall seconds, steps)."""
    import jax
    import jax.numpy as jnp

    from hippojax import control, dynamics, vehicles

    p = vehicles.feelhippo()
    dtype = p.mass.dtype
    steps = int(round(duration / dt))
    gains = control.PIDParams.create(
        kp=[4.0, 4.0, 20.0, 0.0, 0.0, 2.0], ki=[0.1, 0.1, 1.0, 0.0, 0.0, 0.2], kd=[10.0, 10.0, 40.0, 0.0, 0.0, 3.0],
        i_max=[0.5, 0.5, 0.5, 0.0, 0.0, 0.5], dt=dt, vehicle=p, dofs=control.FEELHIPPO_DOFS, dtype=dtype,
    )
    ctrl = control.ControllerParams.create(pid=gains, thrusters=p.thrusters)
    eta_d = jnp.zeros(6, dtype).at[2].set(depth).at[5].set(math.radians(turn_deg))
    h = jnp.asarray(dt, dtype)

    def step(carry, _):
        x, thrust, cs = carry
        obs = control.PIDObs(eta=x[:6], nu=x[6:], eta_d=eta_d, eta_d_dot=jnp.zeros(6, dtype))
        cmd, cs = control.controller(ctrl, obs, cs)
        thrust = dynamics.thrusters.lag_step(p.thrusters, thrust, cmd, h)
        x = dynamics.step(p, x, dynamics.thrusters.wrench(p.thrusters, thrust), h, "rk4")
        return (x, thrust, cs), (x, thrust)

    @jax.jit
    def run(x0):
        carry0 = (x0, jnp.zeros(p.thrusters.count, dtype), control.pid_init(dtype))
        _, (xs, thrusts) = jax.lax.scan(step, carry0, None, length=steps)
        return jnp.concatenate([x0[None], xs]), thrusts

    x0 = jnp.zeros(12, dtype)
    jax.block_until_ready(run(x0))  # compile
    t0 = time.perf_counter()
    xs, thrusts = jax.block_until_ready(run(x0))
    wall = time.perf_counter() - t0
    dynamics.check_finite(xs, "demo rollout")
    t = jnp.arange(steps + 1, dtype=dtype) * dt
    return t, xs, thrusts, wall, steps


def run(args: argparse.Namespace) -> int:
    import numpy as np

    t, xs, thrusts, wall, steps = simulate(args.duration, args.dt, args.depth, args.turn_deg)
    xs, thrusts, t = np.asarray(xs), np.asarray(thrusts), np.asarray(t)
    depth_err = float(xs[-1, 2] - args.depth)
    heading_err = math.degrees(math.atan2(math.sin(xs[-1, 5] - math.radians(args.turn_deg)),
                                          math.cos(xs[-1, 5] - math.radians(args.turn_deg))))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap_path = _write_mcap(out / "demo.mcap", t, xs, thrusts, args)
    png_path = _plot(out / "demo.png", t, xs, args)
    print("hippojax demo: FeelHippo dives, holds depth and turns (SAUC-e task 1, first leg)")
    print(f"  simulated        {args.duration:.1f} s in {steps} rk4 steps of {args.dt} s")
    print(f"  final depth      {xs[-1, 2]:.4f} m (target {args.depth} m, error {depth_err:+.2e} m)")
    print(f"  final heading    {math.degrees(xs[-1, 5]):.3f} deg (target {args.turn_deg} deg, "
          f"error {heading_err:+.2e} deg)")
    print(f"  max |thrust|     {np.abs(thrusts).max():.2f} N (limit {6.0} N)")
    print(f"  wall time        {wall * 1e3:.2f} ms (compile excluded), {steps / wall:,.0f} steps/s")
    print(f"  run              {mcap_path}  (hippojax view {mcap_path})")
    print(f"  plot             {png_path}")
    return 0


def _write_mcap(path: Path, t, xs, thrusts, args) -> Path:
    import numpy as np

    from hippojax.log import RunRecord, write_run

    rec = RunRecord(
        t_ns=np.round(t * 1e9).astype(np.int64), vehicle_names=["feelhippo"], eta=xs[:, None, :6], nu=xs[:, None, 6:],
        series={"control/thrust": np.concatenate([np.zeros((1, thrusts.shape[1])), thrusts])},
        series_columns={"control/thrust": ["rear_stbd", "rear_port", "lat_stbd", "lat_port"]},
        metadata={"scenario": "demo: dive to depth, hold, turn", "vehicle": "feelhippo"},
        config={"duration_s": args.duration, "dt_s": args.dt, "depth_m": args.depth, "turn_deg": args.turn_deg},
    )
    return write_run(path, rec)


def _plot(path: Path, t, xs, args) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a.plot(t, xs[:, 2], label="depth z")
    a.axhline(args.depth, color="k", ls="--", lw=0.8, label="target")
    a.invert_yaxis()
    a.set_ylabel("depth [m] (NED z, down)")
    a.legend()
    b.plot(t, [math.degrees(v) for v in xs[:, 5]], label="heading psi")
    b.axhline(args.turn_deg, color="k", ls="--", lw=0.8, label="target")
    b.set_ylabel("heading [deg]")
    b.set_xlabel("time [s]")
    b.legend()
    fig.suptitle("FeelHippo: dive to depth, hold, turn (PID 5.28-5.29)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    sys.exit(run(parser.parse_args()))
