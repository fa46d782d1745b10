"""One-vehicle NumPy loops, written in PythonVehicleSimulator's style, as the baseline.

The oracle README gives PVS's own REMUS 100 loop at about 1.0e4 vehicle-steps/s on a
2-vCPU machine like CI's. PVS itself is not a dependency, so these faithful NumPy loops
stand in: the REMUS 100 semi-implicit Euler loop (to check that our NumPy baseline is
as fast as PVS) and the FeelHippo rk4 loop (the same model our batched rk4 runs), both
building the Fossen matrices each step with NumPy as PVS does.
"""

from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["feelhippo_rk4_loop", "remus100_pvs_loop"]


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _m2c(M, nu):
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -_skew(a)
    C[3:, :3] = -_skew(a)
    C[3:, 3:] = -_skew(b)
    return C


def _rzyx(phi, theta, psi):
    cphi, sphi, cth, sth, cpsi, spsi = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                        math.cos(psi), math.sin(psi))
    return np.array([
        [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
        [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
        [-sth, cth * sphi, cth * cphi],
    ])


def _tzyx(phi, theta):
    sphi, cphi, cth, sth = math.sin(phi), math.cos(phi), math.cos(theta), math.sin(theta)
    return np.array([[1, sphi * sth / cth, cphi * sth / cth], [0, cphi, -sphi], [0, sphi / cth, cphi / cth]])


def feelhippo_rk4_loop(M_RB, M_A, D_lin, D_quad, W, B, r_g, r_b, tau, dt, steps):
    """rk4 of the general Fossen model, one vehicle, NumPy. -> (final state (12,), seconds)."""
    M = M_RB + M_A
    Minv = np.linalg.inv(M)
    r_g, r_b = np.asarray(r_g), np.asarray(r_b)

    def f(x):
        eta, nu = x[:6], x[6:]
        R = _rzyx(*eta[3:])
        T = _tzyx(eta[3], eta[4])
        C = _m2c(M_RB, nu) + _m2c(M_A, nu)
        D = D_lin + D_quad * np.abs(nu)[None, :]
        fg = R.T @ np.array([0.0, 0.0, W])
        fb = -R.T @ np.array([0.0, 0.0, B])
        g = -np.concatenate([fg + fb, np.cross(r_g, fg) + np.cross(r_b, fb)])
        nu_dot = Minv @ (tau - C @ nu - D @ nu - g)
        return np.concatenate([R @ nu[:3], T @ nu[3:], nu_dot])

    x = np.zeros(12)
    x[6] = 0.1
    t0 = time.perf_counter()
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x, time.perf_counter() - t0


def remus100_pvs_loop(rp, steps, h=0.02):
    """PVS's REMUS 100 loop (semi-implicit Euler, fin/propeller lags), NumPy, still water.

    ``rp`` is ``hippojax.vehicles.remus100.remus100()``; its constants are read once.
    -> (final eta (6,), seconds).
    """
    rho, L, diam = 1026.0, 1.6, 0.19
    M_RB, M_A = np.asarray(rp.vehicle.M_RB), np.asarray(rp.vehicle.M_A)
    Minv = np.linalg.inv(M_RB + M_A)
    D_diag = np.asarray(rp.D_diag)
    W = float(rp.vehicle.weight)
    S, CD_0 = float(rp.S), float(rp.CD_0)
    r_g = np.asarray(rp.vehicle.r_g)
    x_st = -L / 2 + L / 20 * np.arange(21)
    munk = [(4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)]
    eta, nu, u_act = np.zeros(6), np.zeros(6), np.zeros(3)
    lim = np.array([math.radians(15), math.radians(15), 1525.0])
    T_lag = np.array([0.1, 0.1, 1.0])
    t0 = time.perf_counter()
    for i in range(steps):
        t = i * h
        u_ctrl = np.array([math.radians(5) if t <= 100 else 0.0, math.radians(-5) if t <= 50 else 0.0, 1525.0])
        u = np.where(np.abs(u_act) >= lim, np.sign(u_act) * lim, u_act)
        nu_r = nu
        U_r = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        alpha = math.atan2(nu_r[2], nu_r[0])
        CA = _m2c(M_A, nu_r)
        for a, b in munk:
            CA[a, b] = 0.0
        C = _m2c(M_RB, nu_r) + CA
        D = np.diag(D_diag * np.array([math.exp(-3 * U_r)] * 2 + [1.0] * 4))
        fg = _rzyx(*eta[3:]).T @ np.array([0, 0, W])
        g = -np.concatenate([fg - fg, np.cross(r_g, fg)])
        AR = diam**2 / S
        CL = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2)) * alpha
        CD = CD_0 + CL**2 / (math.pi * 0.7 * AR)
        q = 0.5 * rho * U_r**2 * S
        ld = np.array([math.cos(alpha) * -q * CD + math.sin(alpha) * q * CL, 0,
                       math.sin(alpha) * -q * CD - math.cos(alpha) * q * CL, 0, 0, 0])
        vl = nu_r[1] + x_st * nu_r[5]
        fcf = 0.5 * rho * diam * 1.1977288343558283 * np.abs(vl) * vl * L / 20
        cf = np.array([0, -fcf.sum(), 0, 0, 0, -(x_st * fcf).sum()])
        n_rps = u[2] / 60
        Va = 0.944 * math.sqrt(nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2)
        X_p = rho * 0.14**4 * (0.4566 * abs(n_rps) * n_rps + (0.1798 - 0.4566) / 0.6632 * Va / 0.14 * abs(n_rps))
        K_p = rho * 0.14**5 * (0.07 * abs(n_rps) * n_rps + (0.0312 - 0.07) / 0.6632 * Va / 0.14 * abs(n_rps))
        Y_r = -0.5 * rho * (nu_r[0] ** 2 + nu_r[1] ** 2) * 0.0133 * 0.5 * u[0]
        Z_s = -0.5 * rho * (nu_r[0] ** 2 + nu_r[2] ** 2) * 0.0133 * 0.7 * u[1]
        tau = np.array([0.9 * X_p + Y_r * u[0] + Z_s * u[1], Y_r, Z_s, K_p / 10, 0.8 * Z_s, -0.8 * Y_r])
        nu_dot = Minv @ (tau + ld + cf - (C + D) @ nu_r - g)
        u_act = u + h * (u_ctrl - u) / T_lag
        nu = nu + h * nu_dot
        J = np.zeros((6, 6))
        J[:3, :3] = _rzyx(*eta[3:])
        J[3:, 3:] = _tzyx(eta[3], eta[4])
        eta = eta + h * J @ nu
    return eta, time.perf_counter() - t0
