"""Hydrodynamic coefficients of slender cylinders: strip theory (5.23), drag (5.24)-(5.25).

Used for the FeelHippo hull (the thesis gives only its length and radius) and, in the
multibody model, for the cylindrical arm links. Values are positive (M_A and D as they
enter M = M_RB + M_A and the damping force -D(nu) nu).
"""

from __future__ import annotations

import math

__all__ = ["cylinder_added_mass", "cylinder_quadratic_damping"]


def cylinder_added_mass(length: float, radius: float, rho: float) -> list[float]:
    """Diagonal added mass of a slender cylinder along x, by strip theory (5.23).

    -X_udot = 0.1 pi rho R^2 L, -Y_vdot = -Z_wdot = pi rho R^2 L, K_pdot = 0,
    -M_qdot = -N_rdot = pi rho R^2 L^3 / 12 (valid for R << L).

    Returns:
      [X, Y, Z, K, M, N] added mass, kg and kg m^2 (positive).
    """
    base = math.pi * rho * radius**2 * length
    rot = base * length**2 / 12.0
    return [0.1 * base, base, base, 0.0, rot, rot]


def cylinder_quadratic_damping(
    length: float, radius: float, rho: float, C_Dx: float, C_Dy: float, C_Dz: float,
    C_Mx: float, C_My: float, C_Mz: float,
) -> list[float]:
    """Quadratic damping coefficients from the dimensionless drag coefficients (5.24)-(5.25).

    F_x = 1/2 rho A_f C_Dx u|u|, F_y,z = 1/2 rho D L C_Dy,z v|v|, M_x = 1/2 rho A_f D^3 C_Mx p|p|,
    M_y,z = 1/2 rho D L^4 C_My,z q|q|, with A_f = pi R^2 and D = 2R.

    Returns:
      diagonal of D_quad, [kg/m]*3 and [kg m^2]*3 (positive).
    """
    D = 2.0 * radius
    A_f = math.pi * radius**2
    half = 0.5 * rho
    return [
        half * A_f * C_Dx,
        half * D * length * C_Dy,
        half * D * length * C_Dz,
        half * A_f * D**3 * C_Mx,
        half * D * length**4 * C_My,
        half * D * length**4 * C_Mz,
    ]
