"""Loads a vehicle TOML (hull, rigid body, drag, thrusters) into ``VehicleParams``.

The file format is the one of ``feelhippo.toml``: rigid-body values, hull geometry from
which the added mass follows (``[hull] added_mass``: "strip", the strip theory (5.23) the
thesis uses for its slender arm links, or "spheroid", Lamb's k-factors of the prolate
spheroid with the hull's length and diameter, for a hull too short for strip theory),
drag coefficients (5.24)-(5.25) and the thrusters of (1.32). Unknown keys are errors, so
a typo is never ignored.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from hippojax.dynamics import ThrusterParams, VehicleParams
from hippojax.dynamics._hydro_coeffs import cylinder_added_mass, cylinder_quadratic_damping

__all__ = ["load_vehicle", "feelhippo", "vehicle_config", "spheroid_added_mass", "ADDED_MASS_MODELS"]

ADDED_MASS_MODELS = ("strip", "spheroid")

_SECTIONS = {
    "": {"name", "controlled_dofs", "environment", "rigid_body", "hull", "drag", "thrusters"},
    "environment": {"rho", "g"},
    "rigid_body": {"mass", "inertia_diag", "r_g", "buoyancy_ratio", "r_b"},
    "hull": {"length", "radius", "added_mass"},
    "drag": {"C_Dx", "C_Dy", "C_Dz", "C_Mx", "C_My", "C_Mz", "linear"},
    "thrusters": {"positions", "directions", "thrust_max", "thrust_min", "time_constant"},
}


def _check_keys(cfg: dict[str, Any], source: str) -> None:
    for section, allowed in _SECTIONS.items():
        table = cfg if section == "" else cfg.get(section)
        if table is None:
            raise ValueError(f"{source}: missing section [{section}]")
        unknown = set(table) - allowed
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {sorted(unknown)} in [{section or 'top level'}]")
        missing = (allowed - set(table)) if section else set()
        if missing:
            raise ValueError(f"{source}: missing key(s) {sorted(missing)} in [{section}]")


def spheroid_added_mass(length: float, radius: float, rho: float) -> list[float]:
    """Diagonal added mass of the prolate spheroid with semi-axes a = L/2 > b = R (Lamb's
    k-factors; Fossen 2021, §8.4.2, approximates a cylinder-shaped AUV by it):
    [k1 m, k2 m, k2 m, 0, k' I_y, k' I_y] with m = 4/3 pi rho a b^2 the displaced mass of the
    spheroid and I_y = m (a^2 + b^2) / 5 its moment of inertia; roll 0 (a body of revolution
    turning about its axis moves no fluid in potential flow, as in strip theory).

    Returns:
      [X, Y, Z, K, M, N] added mass, kg and kg m^2 (positive).
    """
    from hippojax.vehicles.remus100 import lamb_k_factors

    a, b = 0.5 * float(length), float(radius)
    if not a > b > 0:
        raise ValueError(f"spheroid added mass needs length/2 > radius > 0, got length={length!r}, radius={radius!r}")
    k1, k2, kp = lamb_k_factors(a, b)
    m = 4.0 / 3.0 * math.pi * rho * a * b * b
    Iy = m * (a * a + b * b) / 5.0
    return [k1 * m, k2 * m, k2 * m, 0.0, kp * Iy, kp * Iy]


def vehicle_config(name_or_path: str | Path) -> dict[str, Any]:
    """The parsed TOML of a built-in vehicle name ("feelhippo") or a file path."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not path.is_file():
            raise FileNotFoundError(f"vehicle file not found: {path}")
        text, source = path.read_text(), str(path)
    else:
        res = resources.files("hippojax.vehicles") / f"{name_or_path}.toml"
        if not res.is_file():
            raise ValueError(f"unknown built-in vehicle {name_or_path!r}")
        text, source = res.read_text(), f"{name_or_path}.toml"
    try:
        cfg = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{source}: invalid TOML: {e}") from None
    _check_keys(cfg, source)
    return cfg


def load_vehicle(name_or_path: str | Path, dtype: Any = None) -> VehicleParams:
    """Builds ``VehicleParams`` from a vehicle TOML (see module docstring)."""
    cfg = vehicle_config(name_or_path)
    env, rb, hull, drag, thr = (cfg[k] for k in ("environment", "rigid_body", "hull", "drag", "thrusters"))
    rho, g = float(env["rho"]), float(env["g"])
    mass = float(rb["mass"])
    model = hull["added_mass"]
    if model not in ADDED_MASS_MODELS:
        raise ValueError(f"[hull] added_mass must be one of {ADDED_MASS_MODELS}, got {model!r}")
    added = cylinder_added_mass if model == "strip" else spheroid_added_mass
    M_A = np.diag(added(hull["length"], hull["radius"], rho))
    D_quad = np.diag(cylinder_quadratic_damping(
        hull["length"], hull["radius"], rho,
        drag["C_Dx"], drag["C_Dy"], drag["C_Dz"], drag["C_Mx"], drag["C_My"], drag["C_Mz"],
    ))
    thrusters = ThrusterParams.create(
        positions=thr["positions"], directions=thr["directions"], thrust_min=thr["thrust_min"],
        thrust_max=thr["thrust_max"], time_constant=thr["time_constant"], dtype=dtype,
    )
    return VehicleParams.from_fossen(
        mass=mass, r_g=rb["r_g"], inertia=np.diag(rb["inertia_diag"]), M_A=M_A,
        D_lin=np.diag(drag["linear"]), D_quad=D_quad, buoyancy=float(rb["buoyancy_ratio"]) * mass * g,
        r_b=rb["r_b"], g=g, thrusters=thrusters, name=cfg["name"],
        controlled_dofs=tuple(int(i) for i in cfg["controlled_dofs"]), dtype=dtype,
    )


def feelhippo(dtype: Any = None) -> VehicleParams:
    """FeelHippo with the thesis's values (``feelhippo.toml``); float64 if x64 is on."""
    return load_vehicle("feelhippo", dtype=dtype)
