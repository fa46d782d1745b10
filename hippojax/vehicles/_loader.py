"""Loads a vehicle TOML (hull, rigid body, drag, thrusters) into ``VehicleParams``.

The file format is the one of ``feelhippo.toml``: rigid-body values, hull geometry from
which the added mass follows by strip theory (5.23), drag coefficients (5.24)-(5.25)
and the thrusters of (1.32). Unknown keys are errors, so a typo is never ignored.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from hippojax.dynamics import ThrusterParams, VehicleParams
from hippojax.dynamics._hydro_coeffs import cylinder_added_mass, cylinder_quadratic_damping

__all__ = ["load_vehicle", "feelhippo", "vehicle_config"]

_SECTIONS = {
    "": {"name", "controlled_dofs", "environment", "rigid_body", "hull", "drag", "thrusters"},
    "environment": {"rho", "g"},
    "rigid_body": {"mass", "inertia_diag", "r_g", "buoyancy_ratio", "r_b"},
    "hull": {"length", "radius"},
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
    M_A = np.diag(cylinder_added_mass(hull["length"], hull["radius"], rho))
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
