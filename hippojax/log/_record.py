"""RunRecord: one scenario of a run as NumPy arrays, the unit that logs and viewers share.

A study or the runtime fills a RunRecord (host-side NumPy, never jax arrays) and hands it
to the MCAP writer; the MCAP reader gives one back; the viewer draws one. Frames: NED
world n; poses as [x y z phi theta psi] (eta, m and rad) or position + wxyz quaternion.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["RunRecord", "Sphere", "Body"]


@dataclasses.dataclass
class Sphere:
    """A sphere in n: an obstacle, or a potential field's influence region.

    center: (3,) fixed, or (T, 3) moving with the run, m.  radius: m.
    kind: "obstacle", "swarm", "vehicle_influence", "object_influence", ... (free text).
    """

    name: str
    center: np.ndarray
    radius: float
    kind: str = "obstacle"


@dataclasses.dataclass
class Body:
    """A rigid body other than a vehicle hull (arm link, gripper, carried object).

    position: (T, 3) in n, m.  quat_wxyz: (T, 4) n_q_body.  parent_vehicle: index or -1.
    shape: "cylinder" | "box" | "sphere"; size: its dimensions (radius, length) / (x, y, z) / (r,).
    """

    name: str
    position: np.ndarray
    quat_wxyz: np.ndarray
    parent_vehicle: int = -1
    shape: str = "box"
    size: tuple[float, ...] = (0.1, 0.1, 0.1)


@dataclasses.dataclass
class RunRecord:
    """One scenario of a simulated (or real) run.

    t_ns: (T,) int64 times, ns.  vehicle_names: N names.
    eta: (T, N, 6) NED poses [x y z phi theta psi], m and rad.
    nu: (T, N, 6) body twists, or None.
    bodies: extra rigid bodies.  spheres: obstacles and influence spheres.
    series: named (T, k) float arrays for controller and estimator internals
      (e.g. "control/tau" (T, N*6)); column names in ``series_columns``.
    metadata: str -> str run metadata.  config: JSON-able configuration of the run.
    """

    t_ns: np.ndarray
    vehicle_names: list[str]
    eta: np.ndarray
    nu: np.ndarray | None = None
    bodies: list[Body] = dataclasses.field(default_factory=list)
    spheres: list[Sphere] = dataclasses.field(default_factory=list)
    series: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    series_columns: dict[str, list[str]] = dataclasses.field(default_factory=dict)
    metadata: dict[str, str] = dataclasses.field(default_factory=dict)
    config: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        self.eta = np.asarray(self.eta, dtype=np.float64)
        T = self.t_ns.shape[0]
        if self.t_ns.ndim != 1:
            raise ValueError(f"t_ns must be (T,), got {self.t_ns.shape}")
        if self.eta.ndim != 3 or self.eta.shape[0] != T or self.eta.shape[2] != 6:
            raise ValueError(f"eta must be (T={T}, N, 6), got {self.eta.shape}")
        if len(self.vehicle_names) != self.eta.shape[1]:
            raise ValueError(f"{len(self.vehicle_names)} vehicle names for {self.eta.shape[1]} vehicles in eta")
        if self.nu is not None:
            self.nu = np.asarray(self.nu, dtype=np.float64)
            if self.nu.shape != self.eta.shape:
                raise ValueError(f"nu must have eta's shape {self.eta.shape}, got {self.nu.shape}")
        for k, v in self.series.items():
            if np.asarray(v).shape[0] != T:
                raise ValueError(f"series {k!r} must have T={T} rows, got {np.asarray(v).shape}")

    @property
    def n_steps(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def n_vehicles(self) -> int:
        return int(self.eta.shape[1])
