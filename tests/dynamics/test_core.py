"""Fossen core: integrator order, energy, physics sanity, gradients, batching, recompiles.

All float64 (tests/conftest.py). Closed-form references are derived in each test.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import hippojax as hj
from hippojax.dynamics import VehicleParams

_ORDER_TOLERANCE = 0.3  # issue 2: fitted slope within +-0.3 of the method's order
_ENERGY_TOLERANCE = 1e-9  # issue 2: relative drift of 1/2 nu^T M nu over 1e4 rk4 steps
_STEADY_TOLERANCE = 1e-6
_RK4_COORD_TOLERANCE = 1e-7  # terminal speeds after many time constants (exp(-t/T) ~ 1e-12)


@pytest.fixture(scope="module")
def fh():
    return hj.vehicles.feelhippo()


def _general_vehicle(damping=True, restoring=True):
    """A vehicle with every general term on: CG offset, full inertia, full SPD M_A."""
    rng = np.random.default_rng(7)
    A = rng.normal(size=(6, 6))
    M_A = A @ A.T * 0.5 + np.diag([2.0, 10.0, 12.0, 0.1, 0.5, 0.5])
    inertia = np.array([[0.7, 0.02, -0.01], [0.02, 0.6, 0.03], [-0.01, 0.03, 1.1]])
    r_g = np.array([0.01, -0.005, 0.02])
    return VehicleParams.from_fossen(
        mass=25.0, r_g=r_g, inertia=inertia, M_A=M_A,
        D_lin=np.diag([1.0, 2, 2, 0.1, 0.1, 0.1]) if damping else np.zeros((6, 6)),
        D_quad=np.diag([16.0, 38, 38, 0.01, 0.3, 0.3]) if damping else np.zeros((6, 6)),
        buoyancy=25.0 * 9.81 * (1.01 if restoring else 1.0), r_b=np.array([0.0, 0.0, -0.015]) if restoring else r_g,
    )


# ---------------------------------------------------------------- integrator order
def _surge_error(p, method, dt, t_end=2.0):
    # Pure surge with linear damping only: u' = -k u, x' = u, closed form.
    k = float(p.D_lin[0, 0] / p.M[0, 0])
    u0 = 1.0
    n = round(t_end / dt)
    x0 = jnp.zeros(12).at[6].set(u0)
    xs = hj.dynamics.rollout(p, x0, jnp.zeros((n, 6)), dt, method)
    u_ref = u0 * np.exp(-k * t_end)
    x_ref = u0 / k * (1 - np.exp(-k * t_end))
    return max(abs(float(xs[-1, 6]) - u_ref), abs(float(xs[-1, 0]) - x_ref))


@pytest.mark.parametrize(
    "method,order,dts",
    [
        ("euler", 1, [0.1, 0.05, 0.025, 0.0125]),
        ("semi_implicit_euler", 1, [0.1, 0.05, 0.025, 0.0125]),
        ("rk4", 4, [0.4, 0.2, 0.1, 0.05]),
        ("dopri5", 5, [0.2, 0.1, 0.05, 0.025]),
    ],
)
def test_integrator_order(method, order, dts):
    p = VehicleParams.from_fossen(
        mass=25.0, r_g=[0, 0, 0], inertia=np.eye(3), M_A=np.diag([5.0, 5, 5, 0.1, 0.1, 0.1]),
        D_lin=np.diag([30.0, 30, 30, 1, 1, 1]), D_quad=np.zeros((6, 6)), buoyancy=25.0 * 9.81, r_b=[0, 0, 0],
    )
    errs = [_surge_error(p, method, dt) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - order) < _ORDER_TOLERANCE, (method, slope, errs)


# ---------------------------------------------------------------- conservation
def test_kinetic_energy_conserved():
    p = _general_vehicle(damping=False, restoring=False)
    nu0 = jnp.array([0.3, -0.1, 0.2, 0.4, -0.3, 0.5])
    x0 = jnp.concatenate([jnp.zeros(6), nu0])
    xs = hj.dynamics.rollout(p, x0, jnp.zeros((10_000, 6)), 0.005, "rk4")
    E = 0.5 * jnp.einsum("ti,ij,tj->t", xs[:, 6:], p.M, xs[:, 6:])
    drift = float(jnp.max(jnp.abs(E - E[0])) / E[0])
    assert drift < _ENERGY_TOLERANCE, drift
    # and the motion is not trivial: the twist changed direction a lot
    assert float(jnp.linalg.norm(xs[-1, 6:] - nu0)) > 0.1


def test_coriolis_skew_symmetric():
    p = _general_vehicle()
    nu = jnp.array([0.3, -0.1, 0.2, 0.4, -0.3, 0.5])
    C = hj.dynamics.coriolis(p, nu)
    np.testing.assert_allclose(C, -C.T, atol=1e-14)


# ---------------------------------------------------------------- FeelHippo sanity
def _steady_root(lin, quad, force):
    # lin w + quad w |w| = force, the root with the sign of force
    w = (-lin + np.sqrt(lin**2 + 4 * quad * abs(force))) / (2 * quad)
    return np.sign(force) * w


@pytest.fixture(scope="module")
def fh_rollout():
    return jax.jit(lambda p, x0, taus: hj.dynamics.rollout(p, x0, taus, 0.05, "rk4", check=False))


def test_rises_at_terminal_speed(fh, fh_rollout):
    x0 = jnp.zeros(12).at[2].set(10.0)
    xs = fh_rollout(fh, x0, jnp.zeros((1200, 6)))
    net = float(fh.buoyancy - fh.weight)  # upwards, i.e. towards -z
    w_ref = _steady_root(float(fh.D_lin[2, 2]), float(fh.D_quad[2, 2]), -net)
    assert w_ref < 0  # it rises
    np.testing.assert_allclose(float(xs[-1, 8]), w_ref, rtol=_STEADY_TOLERANCE)
    np.testing.assert_allclose(xs[-1, 3:6], 0.0, atol=1e-9)  # stays level: CB above CG


def test_surge_terminal_speed(fh, fh_rollout):
    thrust = 4.0
    tau = jnp.array([thrust, 0.0, float(fh.buoyancy - fh.weight) * -1.0 * -1.0, 0, 0, 0])
    # g_3 = B - W at level attitude; tau_3 = g_3 cancels the net buoyancy exactly
    tau = tau.at[2].set(float(hj.dynamics.restoring(fh, jnp.zeros(6))[2]))
    xs = fh_rollout(fh, jnp.zeros(12), jnp.tile(tau, (1200, 1)))
    u_ref = _steady_root(float(fh.D_lin[0, 0]), float(fh.D_quad[0, 0]), thrust)
    np.testing.assert_allclose(float(xs[-1, 6]), u_ref, rtol=_STEADY_TOLERANCE)
    np.testing.assert_allclose(xs[-1, 7:], 0.0, atol=1e-9)


@pytest.mark.parametrize("axis", [3, 4])
def test_roll_pitch_perturbation_decays(fh, fh_rollout, axis):
    x0 = jnp.zeros(12).at[axis].set(0.3)
    tau = jnp.zeros(6).at[2].set(float(hj.dynamics.restoring(fh, jnp.zeros(6))[2]))
    xs = fh_rollout(fh, x0, jnp.tile(tau, (1200, 1)))
    angle = np.abs(np.asarray(xs[:, axis]))
    # Linearised, the angle is a damped oscillator whose envelope decays at least as
    # fast as exp(-sigma t), sigma = D_lin / (2 M) (quadratic damping only adds to it).
    sigma = float(fh.D_lin[axis, axis] / (2 * fh.M[axis, axis]))
    t = np.arange(angle.shape[0]) * 0.05
    windows = angle[:1200].reshape(-1, 100).max(axis=1)  # 5 s windows
    bound = 0.3 * np.exp(-sigma * t[:1200:100]) * 1.05
    assert np.all(windows <= bound), (windows, bound)
    assert np.all(np.diff(windows) < 0), windows
    assert angle[-1] < 0.05 * 0.3


# ---------------------------------------------------------------- quaternion form
def test_quaternion_matches_euler_and_passes_pitch_90():
    p = _general_vehicle()
    nu0 = jnp.array([0.2, 0.05, -0.1, 0.1, -0.05, 0.2])
    eta0 = jnp.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    taus = jnp.tile(jnp.array([2.0, 0.5, -1.0, 0.0, 0.1, 0.05]), (400, 1))
    xs = hj.dynamics.rollout(p, jnp.concatenate([eta0, nu0]), taus, 0.02, "rk4")
    xq0 = jnp.concatenate([eta0[:3], hj.dynamics.quat_from_euler(eta0[3:]), nu0])
    xq = hj.dynamics.rollout_quat(p, xq0, taus, 0.02, "rk4")
    # rk4 in two coordinate systems: they differ by the O(dt^4) truncation error
    # (observed 1.4e-8 at dt = 0.02 over 8 s), not by round-off
    np.testing.assert_allclose(xq[:, :3], xs[:, :3], atol=_RK4_COORD_TOLERANCE)
    np.testing.assert_allclose(xq[:, 7:], xs[:, 6:], atol=_RK4_COORD_TOLERANCE)
    R_e = jax.vmap(hj.dynamics.rotation_matrix)(xs[:, 3:6])
    R_q = jax.vmap(hj.dynamics.rotation_matrix_from_quat)(xq[:, 3:7])
    np.testing.assert_allclose(R_q, R_e, atol=_RK4_COORD_TOLERANCE)
    # a pure pitch rate through +90 deg: Euler's T is singular there, the quaternion is not
    pitch = jnp.concatenate([jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.array([0, 0, 0, 0, 0.5, 0])])
    pz = _general_vehicle(damping=False, restoring=False)
    xq = hj.dynamics.rollout_quat(pz, pitch, jnp.zeros((500, 6)), 0.01, "rk4")
    assert bool(jnp.all(jnp.isfinite(xq)))
    np.testing.assert_allclose(jnp.linalg.norm(xq[:, 3:7], axis=1), 1.0, atol=1e-12)


# ---------------------------------------------------------------- gradients
def test_check_grads_accel():
    p = _general_vehicle()
    eta = jnp.array([1.0, -2.0, 3.0, 0.2, -0.1, 0.7])
    nu = jnp.array([0.3, -0.2, 0.1, 0.05, -0.04, 0.2])  # away from |nu| = 0 kinks
    tau = jnp.array([1.0, 2.0, -1.0, 0.1, 0.2, -0.3])
    cur = jnp.array([0.2, -0.1, 0.0])
    f = lambda eta, nu, tau, cur: hj.dynamics.accel(p, eta, nu, tau, cur)  # noqa: E731
    check_grads(f, (eta, nu, tau, cur), order=1, modes=("fwd", "rev"))
    g = lambda Dq, MA: hj.dynamics.accel(p.replace(D_quad=Dq, M_A=MA), eta, nu, tau, cur)  # noqa: E731
    check_grads(g, (p.D_quad, p.M_A), order=1, modes=("fwd", "rev"))


def test_check_grads_rollout_200_steps(fh):
    x0 = jnp.array([0, 0, 2.0, 0.05, -0.03, 0.1, 0.3, 0.1, -0.1, 0.02, 0.03, 0.1])
    taus = jnp.tile(jnp.array([3.0, 0.5, 0.0, 0.0, 0.0, 0.2]), (200, 1))

    def final(x0, dquad_scale):
        p = fh.replace(D_quad=fh.D_quad * dquad_scale)
        return hj.dynamics.rollout(p, x0, taus, 0.05, "rk4")[-1]

    check_grads(final, (x0, jnp.asarray(1.0)), order=1, modes=("fwd", "rev"))


def test_vmap_grad_equals_grad_vmap(fh):
    taus = jnp.tile(jnp.array([3.0, 0.5, 0.0, 0.0, 0.0, 0.2]), (50, 1))
    loss = lambda x0: jnp.sum(hj.dynamics.rollout(fh, x0, taus, 0.05)[-1, :6] ** 2)  # noqa: E731
    X0 = jnp.stack([jnp.zeros(12).at[6].set(v) for v in (0.1, 0.2, 0.3)]).at[:, 2].set(1.0)
    a = jax.vmap(jax.grad(loss))(X0)
    b = jax.grad(lambda X: jnp.sum(jax.vmap(loss)(X)))(X0)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    assert float(jnp.abs(a).max()) > 0


# ---------------------------------------------------------------- no recompilation
def test_no_recompile_when_values_change(fh):
    from hippojax.dynamics._step import _rollout

    taus = jnp.zeros((10, 6))
    x0 = jnp.zeros(12)
    hj.dynamics.rollout(fh, x0, taus, 0.05)
    before = _rollout._cache_size()
    for scale in (1.1, 0.7):
        p = fh.replace(mass=fh.mass * scale, D_quad=fh.D_quad * scale, buoyancy=fh.buoyancy * scale)
        hj.dynamics.rollout(p, x0 + scale, taus + scale, 0.05 * scale)
    assert _rollout._cache_size() == before
    step = jax.jit(hj.dynamics.step)
    step(fh, x0, taus[0], 0.05)
    n = step._cache_size()
    step(fh.replace(mass=fh.mass * 2.0), x0, taus[0] + 1.0, 0.01)
    assert step._cache_size() == n


# ---------------------------------------------------------------- batching
def test_vmap_over_vehicles_and_params(fh):
    xs0 = jnp.zeros((4, 12)).at[:, 6].set(jnp.linspace(0.1, 0.4, 4))
    taus = jnp.zeros((20, 6))
    batched = jax.vmap(lambda x0: hj.dynamics.rollout(fh, x0, taus, 0.05))(xs0)
    for i in range(4):
        np.testing.assert_allclose(batched[i], hj.dynamics.rollout(fh, xs0[i], taus, 0.05), rtol=1e-13)
    scales = jnp.array([0.5, 1.0, 2.0])
    per_param = jax.vmap(lambda s: hj.dynamics.rollout(fh.replace(D_quad=fh.D_quad * s), xs0[3], taus, 0.05))(scales)
    # more drag, less speed
    assert float(per_param[0, -1, 6]) > float(per_param[1, -1, 6]) > float(per_param[2, -1, 6])
