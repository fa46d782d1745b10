"""Loads ``iauv.toml``: the thesis's I-AUV (ch. 5), FeelHippo fully actuated + the 7-DOF arm.

``iauv()`` returns an :class:`IAUV` holding the vehicle (``VehicleParams`` from the base
vehicle's TOML, with all six DOFs controlled and an ideal saturated body wrench), the
``ArmParams`` of table 5.1 and the assembled ``MultibodyParams`` (added mass, drag and
buoyancy of every body) that :mod:`hippojax.dynamics.multibody` integrates.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from hippojax.dynamics import VehicleParams, rotation_matrix
from hippojax.dynamics.arm import ArmParams
from hippojax.dynamics.multibody import LinkDrag, MultibodyParams
from hippojax.types import Array, pytree_dataclass, static

__all__ = ["IAUV", "iauv", "load_iauv"]

_KEYS = {
    "": {"name", "base_vehicle", "controlled_dofs", "actuation", "arm"},
    "actuation": {"model", "wrench_max"},
    "arm": {"d1", "d3", "d5", "d7", "link_radius", "link_density", "q_limit_deg", "mount_position",
            "mount_rpy_deg", "drag"},
    "arm.drag": {"C_D", "C_M"},
}


@pytree_dataclass
class IAUV:
    """An intervention AUV: vehicle, arm, their multibody model and the wrench limits.

    Fields: vehicle (VehicleParams), arm (ArmParams), multibody (MultibodyParams),
    wrench_max (6,) symmetric body-wrench saturation, N and N m. Static: name.
    """

    vehicle: VehicleParams
    arm: ArmParams
    multibody: MultibodyParams
    wrench_max: Array
    name: str = static("iauv")

    def saturate(self, tau_b: Array) -> Array:
        """The ideal actuator: clip a (6,) body wrench to +-wrench_max."""
        return jnp.clip(tau_b, -self.wrench_max, self.wrench_max)


def _check(cfg: dict[str, Any], source: str) -> None:
    for section, allowed in _KEYS.items():
        table = cfg
        for part in [p for p in section.split(".") if p]:
            table = table.get(part, None) if isinstance(table, dict) else None
            if table is None:
                raise ValueError(f"{source}: missing section [{section}]")
        if not isinstance(table, dict):
            raise ValueError(f"{source}: [{section}] must be a table")
        present = set(table)
        unknown = present - allowed
        missing = allowed - present
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {sorted(unknown)} in [{section or 'top level'}]")
        if missing:
            raise ValueError(f"{source}: missing key(s) {sorted(missing)} in [{section or 'top level'}]")
    if cfg["actuation"]["model"] != "ideal_wrench":
        raise ValueError(f"{source}: actuation.model must be 'ideal_wrench', got {cfg['actuation']['model']!r}")


def load_iauv(path: str | Path | None = None, dtype: Any = None) -> IAUV:
    """Builds an :class:`IAUV` from a TOML file (default: the built-in ``iauv.toml``)."""
    from hippojax.vehicles._loader import load_vehicle, vehicle_config

    if path is None:
        text, source = (resources.files("hippojax.vehicles") / "iauv.toml").read_text(), "iauv.toml"
    else:
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"I-AUV file not found: {p}")
        text, source = p.read_text(), str(p)
    cfg = tomllib.loads(text)
    _check(cfg, source)
    dtype = dtype or jnp.result_type(float)
    base = load_vehicle(cfg["base_vehicle"], dtype=dtype)
    rho = float(vehicle_config(cfg["base_vehicle"])["environment"]["rho"])
    vehicle = VehicleParams.from_fossen(
        mass=base.mass, r_g=base.r_g, inertia=base.inertia, M_A=base.M_A, D_lin=base.D_lin, D_quad=base.D_quad,
        buoyancy=base.buoyancy, r_b=base.r_b, g=base.g, thrusters=None, name=cfg["name"],
        controlled_dofs=tuple(int(i) for i in cfg["controlled_dofs"]), dtype=dtype,
    )
    a = cfg["arm"]
    R0 = rotation_matrix(jnp.asarray(np.deg2rad(a["mount_rpy_deg"]), dtype))
    arm = ArmParams.thesis(
        a["d1"], a["d3"], a["d5"], a["d7"], b_p_0=a["mount_position"], b_R_0=R0, radius=a["link_radius"],
        link_density=a["link_density"], q_limit=np.deg2rad(a["q_limit_deg"]), dtype=dtype,
    )
    drag = LinkDrag(jnp.asarray(a["drag"]["C_D"], dtype), jnp.asarray(a["drag"]["C_M"], dtype))
    mp = MultibodyParams.from_vehicle_arm(vehicle, arm, rho=rho, link_drag=drag)
    wmax = jnp.asarray(cfg["actuation"]["wrench_max"], dtype)
    if wmax.shape != (6,) or bool(jnp.any(wmax <= 0)):
        got = cfg["actuation"]["wrench_max"]
        raise ValueError(f"{source}: actuation.wrench_max must be 6 positive numbers, got {got!r}")
    return IAUV(vehicle=vehicle, arm=arm, multibody=mp, wrench_max=wmax, name=cfg["name"])


def iauv(dtype: Any = None) -> IAUV:
    """The thesis's I-AUV (``iauv.toml``); float64 if x64 is on."""
    return load_iauv(None, dtype=dtype)
