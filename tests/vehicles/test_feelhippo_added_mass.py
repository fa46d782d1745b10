"""FeelHippo's added mass (feelhippo.toml [hull] added_mass = "spheroid") and what it does to pitch.

Issue 4: with strip theory (5.23) on a hull of R/L = 0.3 (the thesis uses (5.23) for its slender
arm links, "according with the hypothesis R << L"), Z_wdot - X_udot was 11.2 kg and the Munk moment
(Z_wdot - X_udot) u w pitched FeelHippo to 0.85 rad in §7.1 (tests/swarm/test_scenarios.py)."""

import math
import re

import numpy as np
import pytest

import hippojax as hj
from hippojax.vehicles import _loader
from hippojax.vehicles.remus100 import lamb_k_factors

# Lamb, Hydrodynamics (1932) §373, k1, k2, k' of the prolate spheroid with a/b = 2, printed to 3 decimals
_LAMB_2 = (0.210, 0.704, 0.240)
_TABLE_TOLERANCE = 1e-3
# the speed the planner allows (SwarmParams.v_max, thesis "about 0.1-0.5 m/s")
_V_MAX = 0.5
# Munk ratio bound at v_max: the destabilising Munk stiffness (Z_wdot - X_udot) U^2 at most half the
# metacentric one B BG (strip theory: 0.76, the spheroid: 0.22)
_MUNK_RATIO = 0.5


def test_lamb_k_factors_match_lambs_table_and_limits():
    np.testing.assert_allclose(lamb_k_factors(2.0, 1.0), _LAMB_2, atol=_TABLE_TOLERANCE)
    # a sphere: k1 = k2 = 1/2 (added mass half the displaced mass), k' = 0
    np.testing.assert_allclose(lamb_k_factors(1.0 + 1e-4, 1.0), (0.5, 0.5, 0.0), atol=1e-3)
    # the slender limit is strip theory's: 2-D cross-flow added mass (k2 = k' = 1), none end-on
    np.testing.assert_allclose(lamb_k_factors(1000.0, 1.0), (0.0, 1.0, 1.0), atol=1e-3)


def test_feelhippo_added_mass_is_the_spheroid_of_its_hull():
    p = hj.vehicles.feelhippo()
    cfg = hj.vehicles.vehicle_config("feelhippo")
    assert cfg["hull"]["added_mass"] == "spheroid"
    a, b, rho = 0.175, 0.105, 1025.0  # thesis §1.3.1 L = 350 mm, R = 105 mm; rho of the TOML
    k1, k2, kp = lamb_k_factors(a, b)
    m = 4.0 / 3.0 * math.pi * rho * a * b * b
    Iy = m * (a * a + b * b) / 5.0
    np.testing.assert_allclose(np.diag(np.asarray(p.M_A)), [k1 * m, k2 * m, k2 * m, 0.0, kp * Iy, kp * Iy],
                               rtol=1e-12)


def test_feelhippo_munk_moment_is_small_against_its_metacentric_stiffness():
    p = hj.vehicles.feelhippo()
    M_A = np.diag(np.asarray(p.M_A))
    munk = (M_A[2] - M_A[0]) * _V_MAX**2  # N m/rad: d(Munk moment)/d(pitch) at speed U, small angles
    bg = float(p.r_g[2] - p.r_b[2])
    assert bg > 0  # CB above CG (thesis §2.1)
    restoring = float(p.buoyancy) * bg
    assert munk / restoring < _MUNK_RATIO, (munk, restoring)
    # strip theory on the same hull fails the bound: the defect this test would have caught
    strip = _loader.cylinder_added_mass(0.35, 0.105, 1025.0)
    assert (strip[2] - strip[0]) * _V_MAX**2 / restoring > _MUNK_RATIO


def test_loader_rejects_an_unknown_added_mass_model(tmp_path):
    text = (_loader.resources.files("hippojax.vehicles") / "feelhippo.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(re.sub(r'added_mass = "spheroid"', 'added_mass = "panel"', text))
    with pytest.raises(ValueError, match=r"added_mass.*'panel'"):
        _loader.load_vehicle(bad)
    # strip theory stays available (the thesis's (5.23))
    bad.write_text(re.sub(r'added_mass = "spheroid"', 'added_mass = "strip"', text))
    base = math.pi * 1025.0 * 0.105**2 * 0.35
    np.testing.assert_allclose(np.diag(np.asarray(_loader.load_vehicle(bad).M_A))[:3], [0.1 * base, base, base])
