"""Bad input gives a clear error naming the field and the value; non-finite rollouts are located."""

import re
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import hippojax as hj
from hippojax.dynamics import NonFiniteError, VehicleParams, check_finite

GOOD = dict(
    mass=25.0, r_g=[0.0, 0.0, 0.0], inertia=np.diag([0.68, 0.57, 1.14]), M_A=np.diag([1.2, 12, 12, 0, 0.13, 0.13]),
    D_lin=np.eye(6), D_quad=np.eye(6) * 10, buoyancy=247.7, r_b=[0.0, 0.0, -0.015],
)


def _with(**kw):
    return {**GOOD, **kw}


@pytest.mark.parametrize(
    "changes,pattern",
    [
        (dict(mass=-1.0), r"mass must be > 0 kg, got -1\.0"),
        (dict(mass=float("nan")), r"mass must be finite"),
        (dict(r_g=[0.0, 0.0]), r"r_g must have shape \(3,\), got \(2,\)"),
        (dict(inertia=np.ones((3, 4))), r"inertia must have shape \(3, 3\)"),
        (dict(inertia=np.array([[1.0, 0.2, 0], [0, 1, 0], [0, 0, 1]])), r"inertia must be symmetric"),
        (dict(inertia=np.diag([1.0, -0.1, 1.0])), r"inertia must be positive definite; smallest eigenvalue -0\.1"),
        (dict(M_A=np.diag([1.0, 1, 1, 1, 1, -5])), r"M_A must be positive semi-definite"),
        (dict(M_A=np.triu(np.ones((6, 6)))), r"M_A must be symmetric"),
        (dict(D_lin=-np.eye(6)), r"D_lin must have a non-negative diagonal"),
        (dict(D_quad=np.full((6, 6), np.inf)), r"D_quad must be finite"),
        (dict(buoyancy=-3.0), r"buoyancy must be >= 0 N, got -3\.0"),
    ],
)
def test_from_fossen_rejects(changes, pattern):
    with pytest.raises(ValueError, match=pattern):
        VehicleParams.from_fossen(**_with(**changes))


def test_thruster_validation():
    with pytest.raises(ValueError, match="thrust_max must exceed thrust_min"):
        hj.dynamics.ThrusterParams.create([[0, 0, 0.0]], [[1, 0, 0.0]], 5.0, -5.0, 0.1)
    with pytest.raises(ValueError, match="directions must be non-zero"):
        hj.dynamics.ThrusterParams.create([[0, 0, 0.0]], [[0, 0, 0.0]], -5.0, 5.0, 0.1)
    with pytest.raises(ValueError, match=r"time_constant must be > 0 s"):
        hj.dynamics.ThrusterParams.create([[0, 0, 0.0]], [[1, 0, 0.0]], -5.0, 5.0, 0.0)


def test_python_scalar_leaf_rejected():
    from hippojax.types import check_leaves, replace

    p = VehicleParams.from_fossen(**GOOD)
    with pytest.raises(TypeError, match=r"VehicleParams.mass = 3.0 is a Python scalar"):
        check_leaves(replace(p, mass=3.0))


def test_rollout_input_shapes():
    p = VehicleParams.from_fossen(**GOOD)
    with pytest.raises(ValueError, match=r"x0 must have shape \(12,\), got \(6,\)"):
        hj.dynamics.rollout(p, jnp.zeros(6), jnp.zeros((3, 6)), 0.1)
    with pytest.raises(ValueError, match=r"taus must have shape \(T, 6\), got \(3, 4\)"):
        hj.dynamics.rollout(p, jnp.zeros(12), jnp.zeros((3, 4)), 0.1)
    with pytest.raises(ValueError, match="method must be one of"):
        hj.dynamics.rollout(p, jnp.zeros(12), jnp.zeros((3, 6)), 0.1, method="rk45")


def test_rollout_reports_first_non_finite_step():
    p = VehicleParams.from_fossen(**GOOD)
    taus = jnp.zeros((60, 6)).at[37, 0].set(jnp.nan)
    with pytest.raises(NonFiniteError, match="non-finite at step 38") as info:
        hj.dynamics.rollout(p, jnp.zeros(12), taus, 0.1)
    assert info.value.step == 38


def test_check_finite_names_scenario():
    traj = np.zeros((5, 30, 12))
    traj[3, 17:, 2] = np.inf
    traj[1, 25:, 0] = np.nan
    with pytest.raises(NonFiniteError, match="scenario 3 at step 17 \\(2 scenario") as info:
        check_finite(traj, time_axis=1)
    assert (info.value.scenario, info.value.step) == (3, 17)
    check_finite(np.zeros((4, 3)))  # finite: no error


def test_replace_rederives():
    p = VehicleParams.from_fossen(**GOOD)
    q = p.replace(mass=p.mass * 2.0)
    np.testing.assert_allclose(q.M[0, 0], 50.0 + 1.2)
    np.testing.assert_allclose(q.M_inv @ q.M, np.eye(6), atol=1e-12)
    np.testing.assert_allclose(q.weight, 2 * p.weight)  # g kept


def test_feelhippo_values_and_provenance():
    p = hj.vehicles.feelhippo()
    np.testing.assert_allclose(np.diag(p.inertia), [0.6832, 0.5707, 1.1413])
    np.testing.assert_allclose(p.buoyancy / p.weight, 1.01)
    np.testing.assert_allclose(p.mass, 25.0)
    # Lamb's prolate spheroid, a = L/2 = 0.175, b = R = 0.105, rho = 1025 (feelhippo.toml [hull], issue 4)
    from hippojax.vehicles.remus100 import lamb_k_factors
    k1, k2, kp = lamb_k_factors(0.175, 0.105)
    m = 4 / 3 * np.pi * 1025 * 0.175 * 0.105**2
    Iy = m * (0.175**2 + 0.105**2) / 5
    np.testing.assert_allclose(np.diag(p.M_A), [k1 * m, k2 * m, k2 * m, 0, kp * Iy, kp * Iy])
    assert p.controlled_dofs == (0, 1, 2, 5)
    B = np.asarray(p.thrusters.B)
    np.testing.assert_allclose(B[3:5], 0.0, atol=1e-15)  # no roll or pitch authority (4 DOFs)
    assert np.linalg.matrix_rank(B) == 4
    # every number in the TOML says where it comes from
    text = (Path(hj.vehicles.__file__).parent / "feelhippo.toml").read_text()
    for line in text.splitlines():
        code = line.split("#")[0]
        if re.search(r"\d", code) and "=" in code or re.match(r"\s*\[\s*[-\d]", code):
            assert re.search(r"#\s*(thesis|assumed:)", line), f"no source for: {line!r}"


def test_load_vehicle_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown built-in vehicle 'nautilus'"):
        hj.vehicles.load_vehicle("nautilus")
    with pytest.raises(FileNotFoundError, match="vehicle file not found"):
        hj.vehicles.load_vehicle(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    text = (Path(hj.vehicles.__file__).parent / "feelhippo.toml").read_text()
    bad.write_text(text.replace("radius = 0.105", "radius = 0.105\nradios = 1.0"))
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['radios'\] in \[hull\]"):
        hj.vehicles.load_vehicle(bad)
    bad.write_text("name = [")
    with pytest.raises(ValueError, match="invalid TOML"):
        hj.vehicles.load_vehicle(bad)
