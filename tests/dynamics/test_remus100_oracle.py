"""The generic Fossen core against Fossen's own PythonVehicleSimulator (shared/oracle).

Tolerances: the oracle README measured an independent float64 port at ~2e-13 on the
trajectories and ~1e-15 on nu_dot; the issue asks 1e-12 on matrices and accel and 1e-9
on the 6000-step rollouts. float32 tolerances are the oracle README's suggested ones.
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax as hj
from hippojax.vehicles import remus100 as R

# shipped with the tests (a copy of shared/oracle; CI has nothing beside the checkout)
ORACLE = Path(__file__).resolve().parents[1] / "data" / "oracle" / "pvs_remus100.npz"
_MATRIX_TOLERANCE = 1e-12  # issue 2; observed <= 1.4e-14 (absolute, entries of order 1e2)
_TRAJ_TOLERANCE = 1e-9  # issue 2; observed <= 4e-13 over 6000 steps
_F32_POS, _F32_ANGLE, _F32_NU = 5e-2, 1e-3, 5e-5  # oracle README, float32 after 6000 steps


@pytest.fixture(scope="module")
def oracle():
    if not ORACLE.exists():
        pytest.fail(f"oracle data missing at {ORACLE}")
    return dict(np.load(ORACLE))


@pytest.fixture(scope="module")
def rp():
    return R.remus100()


@pytest.fixture(scope="module")
def current():
    return jnp.asarray(R.current_from_speed_direction(0.5, 170.0))


def test_constant_matrices(oracle, rp):
    p = rp.vehicle
    for name, ours in (("MRB", p.M_RB), ("MA", p.M_A), ("M", hj.dynamics.mass_matrix(p)), ("Minv", p.M_inv)):
        tol = _MATRIX_TOLERANCE * np.abs(oracle[name]).max()
        np.testing.assert_allclose(ours, oracle[name], atol=tol, err_msg=name)


@pytest.mark.parametrize("i", [0, 1, 2])
def test_state_terms(oracle, rp, current, i):
    p = rp.vehicle
    eta, nu, ua = (jnp.asarray(oracle["state_" + k][i]) for k in ("eta", "nu", "u_actual"))
    nu_c, dnu_c = hj.dynamics.current_velocity(eta, nu, current, "planar")
    nu_r = nu - nu_c
    U_r = jnp.linalg.norm(nu_r[:3])
    checks = {
        "nu_c": nu_c, "Dnu_c": dnu_c, "nu_r": nu_r, "U_r": U_r, "alpha": jnp.arctan2(nu_r[2], nu_r[0]),
        "CRB": hj.dynamics.coriolis_from_mass(p.M_RB, nu_r),
        "CA_full": hj.dynamics.coriolis_from_mass(p.M_A, nu_r),
        "D": R.damping_matrix(rp, U_r),
        "g": hj.dynamics.restoring(p, eta),
        "R": hj.dynamics.rotation_matrix(eta[3:]),
        "T": hj.dynamics.euler_rate_matrix(eta[3:]),
        "J": hj.dynamics.jacobian(eta),
        "J_times_nu": hj.dynamics.eta_dot(eta, nu),
        "tau_liftdrag": R.lift_drag(rp, nu_r),
        "tau_crossflow": R.cross_flow(nu_r),
        "tau_actuator": R.actuator_forces(rp, nu, nu_r, R.saturate(rp, ua)),
        "nu_dot": R.nu_dot(rp, eta, nu, ua, current),
    }
    for name, ours in checks.items():
        ref = oracle["state_" + name][i]
        np.testing.assert_allclose(ours, ref, atol=_MATRIX_TOLERANCE * max(1.0, np.abs(ref).max()), err_msg=name)
    # the coupled coriolis() of the core is C_RB + C_A with the full (Munk) C_A
    np.testing.assert_allclose(hj.dynamics.coriolis(p, nu_r), oracle["state_CRB"][i] + oracle["state_CA_full"][i],
                               atol=_MATRIX_TOLERANCE * 1e2)


def test_generic_accel_formula(oracle, rp, current):
    """The README's generic formula: nu_dot = Dnu_c + M^-1 (tau_ext - (C + D) nu_r - g), C with PVS's CA."""
    p = rp.vehicle
    for i in range(3):
        eta, nu = jnp.asarray(oracle["state_eta"][i]), jnp.asarray(oracle["state_nu"][i])
        tau_ext = sum(oracle[f"state_tau_{k}"][i] for k in ("actuator", "liftdrag", "crossflow"))
        nu_r = jnp.asarray(oracle["state_nu_r"][i])
        # PVS's C drops the Munk entries, its D is faded: express both as forces on the core
        extra = R.munk_correction(rp, nu_r) + (p.D_lin - jnp.asarray(oracle["state_D"][i])) @ nu_r
        ours = hj.dynamics.accel(p, eta, nu, jnp.asarray(tau_ext) + extra, current, current_model="planar")
        np.testing.assert_allclose(ours, oracle["state_nu_dot"][i], atol=_MATRIX_TOLERANCE)


def test_step_input_schedule(oracle):
    np.testing.assert_array_equal(R.step_input(), oracle["still_u_control"])
    np.testing.assert_array_equal(R.step_input(), oracle["current_u_control"])


@pytest.mark.parametrize("case", ["still", "current"])
def test_rollouts_float64(oracle, rp, current, case):
    cur = None if case == "still" else current
    eta, nu, u = R.rollout_pvs(rp, R.step_input(), 0.02, cur)
    for name, ours in (("eta", eta), ("nu", nu), ("u_actual", u)):
        np.testing.assert_allclose(ours, oracle[f"{case}_{name}"], rtol=0, atol=_TRAJ_TOLERANCE, err_msg=name)


def test_rollout_float32(oracle):
    rp32 = R.remus100(dtype=jnp.float32)
    assert rp32.vehicle.M.dtype == jnp.float32
    cur = jnp.asarray(R.current_from_speed_direction(0.5, 170.0), jnp.float32)
    eta, nu, _ = R.rollout_pvs(rp32, R.step_input().astype(np.float32), 0.02, cur)
    assert eta.dtype == jnp.float32
    ref_eta, ref_nu = oracle["current_eta"], oracle["current_nu"]
    assert np.abs(np.asarray(eta[:, :3], np.float64) - ref_eta[:, :3]).max() < _F32_POS
    assert np.abs(np.asarray(eta[:, 3:], np.float64) - ref_eta[:, 3:]).max() < _F32_ANGLE
    assert np.abs(np.asarray(nu, np.float64) - ref_nu).max() < _F32_NU


def test_current_forms_agree(rp, current):
    """Relative-velocity form == Fossen 2011's exact form for a constant irrotational current.

    Exact: M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D nu_r + g = tau.
    Only the "3d" current model is the true body-frame rate of a constant current; the
    "planar" one (PVS) ignores roll and pitch rates, so the identity holds for 3d only.
    """
    p = rp.vehicle
    key = jax.random.PRNGKey(3)
    for k in jax.random.split(key, 4):
        k1, k2, k3 = jax.random.split(k, 3)
        eta = jax.random.uniform(k1, (6,), minval=-0.8, maxval=0.8)
        nu = jax.random.uniform(k2, (6,), minval=-1.0, maxval=1.0)
        tau = jax.random.normal(k3, (6,)) * 10.0
        nu_dot = hj.dynamics.accel(p, eta, nu, tau, current, current_model="3d")
        nu_c, nu_c_dot = hj.dynamics.current_velocity(eta, nu, current, "3d")
        nu_r = nu - nu_c
        lhs = (p.M_RB @ nu_dot + hj.dynamics.coriolis_from_mass(p.M_RB, nu) @ nu
               + p.M_A @ (nu_dot - nu_c_dot) + hj.dynamics.coriolis_from_mass(p.M_A, nu_r) @ nu_r
               + hj.dynamics.damping(p, nu_r) @ nu_r + hj.dynamics.restoring(p, eta))
        np.testing.assert_allclose(lhs, tau, atol=1e-10)
