"""PID (5.26)-(5.29): closed loops on a FeelHippo-like 4-DOF and a fully actuated 6-DOF vehicle."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax import control as ctl
from hippojax import dynamics as dyn
from hippojax.swarm import scenarios as sc

DT = 0.05
STEPS = 1200  # 60 s: six time constants of the slowest mode (the integral zero at ki/kp = 0.1 /s)
# Final set-point error: after 60 s the slow integral mode (~10 s) has decayed to e^-6 of a
# ~1 m step, i.e. ~3 mm; 1 cm / 0.01 rad leaves margin for the saturated start.
_SETPOINT_TOLERANCE = 1e-2


def _fully_actuated():
    a = 0.2
    pos, dirs = [], []
    for axis in range(3):
        for other in range(3):
            if other == axis:
                continue
            for s in (1.0, -1.0):
                p = [0.0, 0.0, 0.0]
                p[other] = s * a
                d = [0.0, 0.0, 0.0]
                d[axis] = 1.0
                pos.append(p)
                dirs.append(d)
    thr = dyn.ThrusterParams.create(pos, dirs, -20.0, 20.0, 0.1)
    base = sc.feelhippo_like()
    return dyn.VehicleParams.from_fossen(mass=base.mass, r_g=base.r_g, inertia=base.inertia, M_A=base.M_A,
                                         D_lin=base.D_lin, D_quad=base.D_quad, buoyancy=base.buoyancy, r_b=base.r_b,
                                         thrusters=thr)


@partial(jax.jit, static_argnames=("steps",))
def _closed_loop(vehicle, cp, eta0, eta_d, steps):
    def body(carry, _):
        x, thrust, st = carry
        obs = ctl.PIDObs(eta=x[:6], nu=x[6:], eta_d=eta_d, eta_d_dot=jnp.zeros(6))
        u, st = ctl.controller(cp, obs, st)
        thrust = dyn.thrusters.lag_step(vehicle.thrusters, thrust, u, DT)
        x = dyn.step(vehicle, x, dyn.thrusters.wrench(vehicle.thrusters, thrust), DT)
        return (x, thrust, st), (x, st.integral, u)

    x0 = jnp.concatenate([eta0, jnp.zeros(6)])
    carry0 = (x0, jnp.zeros(vehicle.thrusters.count), ctl.pid_init())
    return jax.lax.scan(body, carry0, None, length=steps)[1]


@pytest.fixture(scope="module")
def hippo():
    v = sc.feelhippo_like()
    return v, sc.feelhippo_controller(v, DT)


def test_4dof_setpoint(hippo):
    v, cp = hippo
    eta_d = jnp.asarray([1.0, -0.8, 0.5, 0.0, 0.0, 0.7])
    xs, _, u = _closed_loop(v, cp, jnp.zeros(6), eta_d, STEPS)
    err = np.asarray(xs[-1, :6] - eta_d)[[0, 1, 2, 5]]
    assert np.max(np.abs(err)) < _SETPOINT_TOLERANCE, err
    tp = v.thrusters
    assert np.all(np.asarray(u) <= np.asarray(tp.thrust_max) + 1e-12)
    assert np.all(np.asarray(u) >= np.asarray(tp.thrust_min) - 1e-12)


def test_6dof_attitude_setpoint():
    v = _fully_actuated()
    m = np.diag(np.asarray(v.M))
    kp = m * 1.44
    cp = ctl.ControllerParams(pid=ctl.PIDParams.create(kp=kp, kd=2 * 1.2 * m, ki=kp / 10, i_max=2.0, dt=DT, vehicle=v),
                              thrusters=v.thrusters)
    eta_d = jnp.asarray([0.5, 0.3, -0.2, 0.2, -0.15, 0.4])
    xs, _, _ = _closed_loop(v, cp, jnp.zeros(6), eta_d, STEPS)
    np.testing.assert_allclose(np.asarray(xs[-1, :6]), np.asarray(eta_d), atol=_SETPOINT_TOLERANCE)


def test_hydrostatic_compensation_removes_depth_offset(hippo):
    # With ki = 0, a plain PD settles where kp e balances W - B (1 % positive buoyancy): e = (B-W)/kp.
    v, cp = hippo
    eta_d = jnp.asarray([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    offsets = {}
    for comp in (0.0, 1.0):
        pid = ctl.PIDParams.create(kp=cp.pid.kp, ki=0.0, kd=cp.pid.kd, i_max=1.0, dt=DT, vehicle=v, comp=comp,
                                   dofs=ctl.FEELHIPPO_DOFS)
        xs, _, _ = _closed_loop(v, ctl.ControllerParams(pid=pid, thrusters=v.thrusters), jnp.zeros(6), eta_d, STEPS)
        offsets[comp] = float(xs[-1, 2] - eta_d[2])
    expected = float((v.weight - v.buoyancy) / cp.pid.kp[2])  # negative: it floats above the set point
    np.testing.assert_allclose(offsets[0.0], expected, rtol=0.05)  # 5 %: the loop has settled to 1e-3 of it
    assert abs(offsets[1.0]) < 1e-3 * abs(expected) + 1e-9


def test_anti_windup_clamps_integral(hippo):
    v, cp = hippo
    eta_d = jnp.asarray([50.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # far: thrusters saturate for the whole run
    _, integral, u = _closed_loop(v, cp, jnp.zeros(6), eta_d, 200)
    assert float(jnp.max(jnp.abs(integral[:, 0]))) <= float(cp.pid.i_max[0]) + 1e-12
    assert float(jnp.max(u[:, 0])) == pytest.approx(float(v.thrusters.thrust_max[0]))


def test_uncontrolled_dofs_get_no_command(hippo):
    _, cp = hippo
    obs = ctl.PIDObs(eta=jnp.asarray([0, 0, 0, 0.3, -0.2, 0.0]), nu=jnp.zeros(6), eta_d=jnp.zeros(6),
                     eta_d_dot=jnp.zeros(6))
    tau, _ = ctl.pid(cp.pid, obs, ctl.pid_init())
    assert float(tau[3]) == 0.0 and float(tau[4]) == 0.0


def test_yaw_error_wraps():
    # eta_d = pi - 0.1, eta = -pi + 0.1: the short way is -0.2 rad, not 2 pi - 0.2.
    pid = ctl.PIDParams.create(kp=[0, 0, 0, 0, 0, 1.0], ki=0.0, kd=0.0, i_max=1.0, dt=DT, dofs=(5,), comp=0.0)
    obs = ctl.PIDObs(eta=jnp.asarray([0, 0, 0, 0, 0, -np.pi + 0.1]), nu=jnp.zeros(6),
                     eta_d=jnp.asarray([0, 0, 0, 0, 0, np.pi - 0.1]), eta_d_dot=jnp.zeros(6))
    tau, _ = ctl.pid(pid, obs, ctl.pid_init())
    np.testing.assert_allclose(float(tau[5]), -0.2, atol=1e-12)


def test_pid_params_validation():
    with pytest.raises(ValueError, match="kp"):
        ctl.PIDParams.create(kp=-1.0, ki=0.0, kd=0.0, i_max=1.0, dt=DT)
    with pytest.raises(ValueError, match="dofs"):
        ctl.PIDParams.create(kp=1.0, ki=0.0, kd=0.0, i_max=1.0, dt=DT, dofs=(7,))
