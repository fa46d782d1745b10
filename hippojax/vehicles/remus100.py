"""REMUS 100 exactly as Fossen's PythonVehicleSimulator 1.0.1 implements it.

The public reference users compare a Fossen simulator with. The generic core carries
the rigid body, the added mass, linear damping and restoring forces; this module adds
the vehicle-specific forces as an external wrench:

* the propeller (Wageningen-like KT/KQ line), rudder and stern plane,
* hull lift and drag (lifting-line coefficients of a slender body),
* cross-flow drag by strip integration over 21 stations,
* two corrections that make the generic terms PVS's: it drops the Munk moment from
  C_A (eight entries zeroed) and fades the surge and sway linear damping by
  exp(-3 U_r); both are applied as forces, so the core keeps its textbook forms.

``rollout_pvs`` reproduces PVS's own update order (semi-implicit Euler with the old
angles, first-order fin and propeller lags, the planar current model), matching the
oracle ``shared/oracle/pvs_remus100.npz`` to round-off. Parameter values and formulas
come from ``pvs_remus100_params.json`` (derived_notes); no PVS code is copied.

Differentiability: sqrt at U_r = 0, atan2(0, 0), |x| and the propeller's n > 0 branch
have kinks; the exact forms are kept for the oracle comparison, so take gradients
away from rest and from n = 0.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.dynamics import VehicleParams, accel, jacobian
from hippojax.dynamics._vehicle import coriolis_from_mass, current_velocity
from hippojax.types import Array, pytree_dataclass

__all__ = [
    "Remus100",
    "remus100",
    "lamb_k_factors",
    "damping_matrix",
    "lift_drag",
    "cross_flow",
    "actuator_forces",
    "munk_correction",
    "external_forces",
    "nu_dot",
    "step_pvs",
    "rollout_pvs",
    "step_input",
    "saturate",
    "current_from_speed_direction",
]

RHO = 1026.0
GRAVITY = 9.81
_L, _DIAM = 1.6, 0.19
_R_BG = (0.0, 0.0, 0.02)
_T_SURGE = _T_SWAY = _T_HEAVE = 20.0
_ZETA_ROLL, _ZETA_PITCH, _T_YAW = 0.3, 0.8, 1.0
_CD_2D = 1.1977288343558283  # Hoerner's 2-D cross-flow coefficient for B = T = diam (oracle JSON)
# (row, column) pairs of C_A that PVS sets to zero (no Munk moment), 0-based
_MUNK_ZEROED = ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5))


def lamb_k_factors(a: float, b: float) -> tuple[float, float, float]:
    """Lamb's added-mass k-factors (k1, k2, k') of a prolate spheroid, semi-axes a > b."""
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * log - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * log
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    kp = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    return k1, k2, kp


@pytree_dataclass
class Remus100:
    """REMUS 100: the generic vehicle plus PVS's fin, propeller and hull-force constants."""

    vehicle: VehicleParams
    D_diag: Array  # (6,) PVS's linear damping diagonal before the exp(-3 U_r) fade
    S: Array  # () hull lift/drag reference area 0.7 L diam, m^2
    CD_0: Array  # () zero-lift drag coefficient
    fin_area: Array  # (2,) rudder, stern-plane areas, m^2
    fin_CL: Array  # (2,) lift slopes CL_delta
    fin_x: Array  # (2,) fin x positions in b, m
    fin_max: Array  # (2,) fin saturation, rad
    n_max: Array  # () propeller saturation, rpm
    time_constants: Array  # (3,) lags of rudder, stern plane, propeller, s


def remus100(dtype: Any = None) -> Remus100:
    """The REMUS 100 of PythonVehicleSimulator 1.0.1 (values of the oracle JSON)."""
    dtype = dtype or jnp.result_type(float)
    a, b = _L / 2, _DIAM / 2
    m = 4.0 / 3.0 * math.pi * RHO * a * b**2
    Ix, Iy = 2.0 / 5.0 * m * b**2, 1.0 / 5.0 * m * (a**2 + b**2)
    k1, k2, kp = lamb_k_factors(a, b)
    M_A = np.diag([m * k1, m * k2, m * k2, 0.3 * Ix, kp * Iy, kp * Iy])
    W = m * GRAVITY
    # The linear damping needs M = M_RB + M_A: build once without it, then with it.
    base = VehicleParams.from_fossen(
        mass=m, r_g=_R_BG, inertia=np.diag([Ix, Iy, Iy]), M_A=M_A, D_lin=np.zeros((6, 6)),
        D_quad=np.zeros((6, 6)), buoyancy=W, r_b=(0.0, 0.0, 0.0), g=GRAVITY, name="remus100", dtype=dtype,
    )
    M = np.asarray(base.M)
    z_gb = _R_BG[2]
    w_roll = math.sqrt(W * z_gb / M[3, 3])
    w_pitch = math.sqrt(W * z_gb / M[4, 4])
    D_diag = np.array([
        M[0, 0] / _T_SURGE, M[1, 1] / _T_SWAY, M[2, 2] / _T_HEAVE,
        2 * _ZETA_ROLL * w_roll * M[3, 3], 2 * _ZETA_PITCH * w_pitch * M[4, 4], M[5, 5] / _T_YAW,
    ])
    vehicle = base.replace(D_lin=jnp.asarray(np.diag(D_diag), dtype))
    S = 0.7 * _L * _DIAM
    f = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    return Remus100(
        vehicle=vehicle, D_diag=f(D_diag), S=f(S), CD_0=f(0.42 * math.pi * b**2 / S),
        fin_area=f([0.0133, 0.0133]), fin_CL=f([0.5, 0.7]), fin_x=f([-0.8, -0.8]),
        fin_max=f([math.radians(15.0), math.radians(15.0)]), n_max=f(1525.0), time_constants=f([0.1, 0.1, 1.0]),
    )


def damping_matrix(rp: Remus100, U_r: Array) -> Array:
    """PVS's D: the linear diagonal with D11, D22 faded by exp(-3 U_r). -> (6, 6)."""
    fade = jnp.exp(-3.0 * U_r)
    scale = jnp.stack([fade, fade, *([jnp.ones_like(fade)] * 4)])
    return jnp.diag(rp.D_diag * scale)


def lift_drag(rp: Remus100, nu_r: Array) -> Array:
    """Hull lift and drag in b from the angle of attack atan2(w_r, u_r). -> (6,)."""
    U_r = jnp.linalg.norm(nu_r[:3])
    alpha = jnp.arctan2(nu_r[2], nu_r[0])
    AR = _DIAM**2 / rp.S  # span = diam
    CL = math.pi * AR / (1.0 + jnp.sqrt(1.0 + (AR / 2.0) ** 2)) * alpha
    CD = rp.CD_0 + CL**2 / (math.pi * 0.7 * AR)
    q = 0.5 * RHO * U_r**2 * rp.S
    F_drag, F_lift = q * CD, q * CL
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    zero = jnp.zeros_like(U_r)
    return jnp.stack([ca * (-F_drag) - sa * (-F_lift), zero, sa * (-F_drag) + ca * (-F_lift), zero, zero, zero])


def cross_flow(nu_r: Array) -> Array:
    """Cross-flow drag in sway and yaw, strip-integrated over 21 stations. -> (6,)."""
    dx = _L / 20.0
    x = -_L / 2.0 + dx * np.arange(21.0)  # stations, m
    v_local = nu_r[1] + jnp.asarray(x, nu_r.dtype) * nu_r[5]
    f = 0.5 * RHO * _DIAM * _CD_2D * jnp.abs(v_local) * v_local * dx
    Y = -jnp.sum(f)
    N = -jnp.sum(jnp.asarray(x, nu_r.dtype) * f)
    zero = jnp.zeros_like(Y)
    return jnp.stack([zero, Y, zero, zero, zero, N])


def actuator_forces(rp: Remus100, nu: Array, nu_r: Array, u: Array) -> Array:
    """Propeller, rudder and stern-plane wrench of saturated inputs u = [dr rad, ds rad, n rpm]. -> (6,)."""
    D_prop, t_prop = 0.14, 0.1
    KT_0, KQ_0, KT_max, KQ_max, Ja_max = 0.4566, 0.0700, 0.1798, 0.0312, 0.6632
    delta_r, delta_s, n = u[0], u[1], u[2]
    Va = 0.944 * jnp.linalg.norm(nu[:3])  # advance speed uses the absolute velocity (as PVS)
    n_rps = n / 60.0
    lin = (Va / D_prop) * jnp.abs(n_rps) / Ja_max
    X_prop = RHO * D_prop**4 * (KT_0 * jnp.abs(n_rps) * n_rps + jnp.where(n_rps > 0, (KT_max - KT_0) * lin, 0.0))
    K_prop = RHO * D_prop**5 * (KQ_0 * jnp.abs(n_rps) * n_rps + jnp.where(n_rps > 0, (KQ_max - KQ_0) * lin, 0.0))
    U_rh2 = nu_r[0] ** 2 + nu_r[1] ** 2
    U_rv2 = nu_r[0] ** 2 + nu_r[2] ** 2
    Y_r = -0.5 * RHO * U_rh2 * rp.fin_area[0] * rp.fin_CL[0] * delta_r
    Z_s = -0.5 * RHO * U_rv2 * rp.fin_area[1] * rp.fin_CL[1] * delta_s
    X_r, X_s = Y_r * delta_r, Z_s * delta_s
    return jnp.stack([
        (1.0 - t_prop) * X_prop + X_r + X_s, Y_r, Z_s, K_prop / 10.0, -rp.fin_x[1] * Z_s, rp.fin_x[0] * Y_r,
    ])


def munk_correction(rp: Remus100, nu_r: Array) -> Array:
    """+(C_A,full - C_A,PVS) nu_r: adds back the Munk-moment entries PVS drops. -> (6,)."""
    CA = coriolis_from_mass(rp.vehicle.M_A, nu_r)
    mask = np.zeros((6, 6))
    for i, j in _MUNK_ZEROED:
        mask[i, j] = 1.0
    return (CA * jnp.asarray(mask, nu_r.dtype)) @ nu_r


def saturate(rp: Remus100, u: Array) -> Array:
    """PVS's amplitude saturation |x| >= max -> sign(x) max of [dr, ds, n]."""
    lim = jnp.concatenate([rp.fin_max, rp.n_max[None]])
    return jnp.clip(u, -lim, lim)


def external_forces(rp: Remus100, eta: Array, nu: Array, u_sat: Array, current: Array | None) -> Array:
    """Everything REMUS adds to the generic core, as one body wrench. -> (6,)."""
    nu_r = nu if current is None else nu - current_velocity(eta, nu, current, "planar")[0]
    U_r = jnp.linalg.norm(nu_r[:3])
    fade = (rp.vehicle.D_lin - damping_matrix(rp, U_r)) @ nu_r  # core D_lin minus PVS's faded D
    return (
        actuator_forces(rp, nu, nu_r, u_sat) + lift_drag(rp, nu_r) + cross_flow(nu_r)
        + munk_correction(rp, nu_r) + fade
    )


def nu_dot(rp: Remus100, eta: Array, nu: Array, u_actual: Array, current: Array | None = None) -> Array:
    """PVS's nu_dot at a state, through the generic core's ``accel`` (planar current)."""
    u_sat = saturate(rp, u_actual)
    tau = external_forces(rp, eta, nu, u_sat, current)
    return accel(rp.vehicle, eta, nu, tau, current, current_model="planar")


def step_pvs(rp: Remus100, eta, nu, u_actual, u_control, h, current=None):
    """One step in PVS's order: returns (eta, nu, u_actual) after h.

    nu' = nu + h nu_dot(sat(u_actual)); eta' = eta + h J(eta) nu' (new velocity, old
    angles, never wrapped); u_actual' = sat(u_actual) + h (u_control - sat(u_actual)) / T.
    """
    u_sat = saturate(rp, u_actual)
    nu1 = nu + h * nu_dot(rp, eta, nu, u_actual, current)
    eta1 = eta + h * jacobian(eta) @ nu1
    u1 = u_sat + h * (u_control - u_sat) / rp.time_constants
    return eta1, nu1, u1


@jax.jit
def _rollout_pvs(rp, eta0, nu0, u0, u_controls, h, current):
    def body(carry, u_c):
        eta, nu, u = carry
        new = step_pvs(rp, eta, nu, u, u_c, h, current)
        return new, new

    _, (etas, nus, us) = jax.lax.scan(body, (eta0, nu0, u0), u_controls[:-1])
    cat = lambda a0, a: jnp.concatenate([a0[None], a], axis=0)  # noqa: E731
    return cat(eta0, etas), cat(nu0, nus), cat(u0, us)


def rollout_pvs(rp: Remus100, u_controls: Array, h: float = 0.02, current: Array | None = None,
                eta0: Array | None = None, nu0: Array | None = None, u0: Array | None = None):
    """PVS's simulation loop: u_controls (T+1, 3), row i used in step i -> (eta, nu, u_actual), each (T+1, k)."""
    dt = rp.vehicle.mass.dtype
    u_controls = jnp.asarray(u_controls, dt)
    z6, z3 = jnp.zeros(6, dt), jnp.zeros(3, dt)
    eta0 = z6 if eta0 is None else jnp.asarray(eta0, dt)
    nu0 = z6 if nu0 is None else jnp.asarray(nu0, dt)
    u0 = z3 if u0 is None else jnp.asarray(u0, dt)
    cur = None if current is None else jnp.asarray(current, dt)
    return _rollout_pvs(rp, eta0, nu0, u0, u_controls, jnp.asarray(h, dt), cur)


def step_input(n_rows: int = 6001, h: float = 0.02) -> np.ndarray:
    """PVS's ``stepInput`` schedule at t_i = i h: rudder +5 deg while t <= 100 s, stern plane
    -5 deg while t <= 50 s, 1525 rpm. -> (n_rows, 3) [dr rad, ds rad, n rpm]."""
    t = np.arange(n_rows) * h
    dr = np.where(t <= 100.0, math.radians(5.0), 0.0)
    ds = np.where(t <= 50.0, math.radians(-5.0), 0.0)
    return np.stack([dr, ds, np.full(n_rows, 1525.0)], axis=1)


def current_from_speed_direction(V_c: float, beta_c_deg: float) -> np.ndarray:
    """A horizontal current of speed V_c (m/s) towards beta_c (deg from north) in n: (3,)."""
    b = math.radians(beta_c_deg)
    return np.array([V_c * math.cos(b), V_c * math.sin(b), 0.0])

