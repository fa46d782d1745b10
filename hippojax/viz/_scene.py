"""One RunRecord drawn in a viser scene: the nodes, and how a time index poses them.

Shared by the live viewer and the static export. Every node sits under ``/ned``, the
root that turns n (NED) into viser's z-up world (see ``_geometry``). Vehicles are one
batched mesh, bodies one batched mesh per shape, spheres one batched mesh per kind,
so a frame is a handful of array assignments whatever the vehicle count.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hippojax.log._record import Body, RunRecord, Sphere

from . import _geometry as g

__all__ = [
    "DETAIL_MAX",
    "LOW_POLY_HULLS_ABOVE",
    "SceneRecord",
    "add_world",
    "aim_camera",
    "axes_segments",
    "check_record",
    "path_segments",
    "surface_grid",
    "world_in_lines",
]

ROOT = "/ned"
# Path points kept per vehicle, and segments in all; more would only cost bandwidth.
_PATH_POINTS_PER_VEHICLE = 400
_PATH_SEGMENTS_TOTAL = 20_000
# Screen-space lines are the costliest thing to draw: on a software (SwiftShader) renderer
# 1000 vehicles' paths (10k segments) took the page from ~45 to ~1.3 frames/s. Paths start
# hidden above this many vehicles; the "Paths" box still shows them.
PATHS_SHOWN_MAX_VEHICLES = 50
# Fig. 7.16 draws influence regions as see-through shells; obstacles nearly opaque.
_INFLUENCE_OPACITY = 0.22
_OBSTACLE_OPACITY = 0.9
_BODY_SHAPES = ("cylinder", "box", "sphere")
# A level of detail: the DETAIL_MAX vehicles nearest the camera (every vehicle of a swarm up to that
# size) are drawn in detail, the others as one point each, in their colour. "hulls": the near ones as
# hulls (a batched mesh). "points": every vehicle a point, and the near ones also a smaller, lighter
# point at the nose (+x in b), so heading reads where it can be seen. A software renderer (SwiftShader)
# pays ~5 us per point and ~3 us per triangle whatever its size on screen (1024x640, antialiased): a
# second point on each of 1000 vehicles cost ~10 ms of a ~60 ms frame, 1000 16-triangle hulls ~50 ms.
VEHICLE_STYLES = ("hulls", "points")
DETAIL_MAX = 200
_NOSE_SIZE = 0.6  # nose point diameter / body point diameter
# A vehicle as one point: as wide as the hull.
_POINT_KW = dict(point_size=2.0 * g.HULL_RADIUS_M, point_shape="circle", precision="float32")
# Above this many vehicles the hulls are drawn in 16 triangles each (``hull_mesh_low``), not 108,
# with toon shading. The GUI says so ("Large swarm" note).
LOW_POLY_HULLS_ABOVE = 200
_AXES_LENGTH_M = 0.5


def check_record(rec: RunRecord, where: str = "record") -> None:
    """Reject what the viewer cannot draw, naming the field and the value."""
    if not isinstance(rec, RunRecord):
        raise TypeError(f"{where}: expected a hippojax.log.RunRecord, got {type(rec).__name__}")
    if rec.n_steps < 1:
        raise ValueError(f"{where}: t_ns is empty; nothing to show")
    if not np.all(np.isfinite(rec.eta)):
        bad = np.argwhere(~np.isfinite(rec.eta))[0]
        raise ValueError(f"{where}: eta is not finite at step {bad[0]}, vehicle {rec.vehicle_names[bad[1]]!r}")
    for b in rec.bodies:
        if b.shape not in _BODY_SHAPES:
            raise ValueError(f"{where}: body {b.name!r} has shape {b.shape!r}; expected one of {_BODY_SHAPES}")
        if np.shape(b.position) != (rec.n_steps, 3) or np.shape(b.quat_wxyz) != (rec.n_steps, 4):
            raise ValueError(
                f"{where}: body {b.name!r} needs position (T={rec.n_steps}, 3) and quat_wxyz (T, 4), "
                f"got {np.shape(b.position)} and {np.shape(b.quat_wxyz)}"
            )
    for s in rec.spheres:
        shape = np.shape(s.center)
        if shape not in ((3,), (rec.n_steps, 3)):
            raise ValueError(f"{where}: sphere {s.name!r} center must be (3,) or (T={rec.n_steps}, 3), got {shape}")
        if not s.radius > 0:
            raise ValueError(f"{where}: sphere {s.name!r} radius must be > 0, got {s.radius}")


def path_segments(eta: np.ndarray, colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every vehicle's path as line segments in n, subsampled to a bounded count.

    eta: (T, N, 6) poses in n. colors: (N, 3) uint8.
    Returns points (S, 2, 3) float32 m and colors (S, 2, 3) uint8.
    """
    T, N = eta.shape[:2]
    if T < 2 or N == 0:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8)
    keep = max(2, min(_PATH_POINTS_PER_VEHICLE, _PATH_SEGMENTS_TOTAL // N + 1, T))
    idx = np.unique(np.linspace(0, T - 1, keep).round().astype(int))
    p = eta[idx, :, :3].transpose(1, 0, 2)  # (N, K, 3)
    seg = np.stack([p[:, :-1], p[:, 1:]], axis=2).reshape(-1, 2, 3)
    col = np.broadcast_to(colors[:, None, None, :], (N, len(idx) - 1, 2, 3)).reshape(-1, 2, 3)
    return seg.astype(np.float32), np.ascontiguousarray(col)


@dataclasses.dataclass
class _SphereGroup:
    kind: str
    spheres: list[Sphere]
    handle: object
    moving: bool


@dataclasses.dataclass
class _BodyGroup:
    shape: str
    bodies: list[Body]
    handle: object


class SceneRecord:
    """The viser nodes of one RunRecord, posed by ``show(index)``.

    server: a ``viser.ViserServer``. Nodes live under ``/ned/run``; ``remove()`` drops them.
    """

    def __init__(self, server, rec: RunRecord, *, show_paths: bool | None = None, vehicle_style: str = "hulls") -> None:
        check_record(rec)
        if vehicle_style not in VEHICLE_STYLES:
            raise ValueError(f"vehicle_style must be one of {VEHICLE_STYLES}, got {vehicle_style!r}")
        self.server = server
        self.rec = rec
        self.index = -1
        self.vehicle_style = vehicle_style
        self.colors = g.vehicle_colors(rec.n_vehicles)
        scene = server.scene
        base = f"{ROOT}/run"
        eta0 = rec.eta[0]
        self.low_poly = rec.n_vehicles > LOW_POLY_HULLS_ABOVE
        self.camera_n: np.ndarray | None = None  # where the camera is, in n (m); picks the near vehicles
        n_near = min(rec.n_vehicles, DETAIL_MAX)
        self.near_idx = np.arange(n_near)  # vehicles drawn in detail (sorted indices)
        self.far_idx = np.arange(n_near, rec.n_vehicles)
        hv, hf = g.hull_mesh_low() if self.low_poly else g.hull_mesh()
        self.vehicles = scene.add_batched_meshes_simple(
            f"{base}/vehicles",
            hv,
            hf,
            batched_wxyzs=g.eta_to_wxyz(eta0[self.near_idx]).astype(np.float32),
            batched_positions=eta0[self.near_idx, :3].astype(np.float32),
            batched_colors=self.colors[self.near_idx],
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            visible=vehicle_style == "hulls",
            # Big swarms: toon shading (no environment-map lighting per pixel), ~1.5x faster in software.
            material="toon3" if self.low_poly else "standard",
        )
        self.far_points = None  # hulls style: the vehicles beyond the near ones, one point each
        if len(self.far_idx):
            self.far_points = scene.add_point_cloud(
                f"{base}/vehicle_far_points",
                eta0[self.far_idx, :3].astype(np.float32),
                colors=self.colors[self.far_idx],
                **_POINT_KW,
                visible=vehicle_style == "hulls",
            )
        self.vehicle_points = scene.add_point_cloud(
            f"{base}/vehicle_points",
            eta0[:, :3].astype(np.float32),
            colors=self.colors,
            **_POINT_KW,
            visible=vehicle_style == "points",
        )
        self.nose_points = scene.add_point_cloud(
            f"{base}/vehicle_noses",
            _nose_points(eta0[self.near_idx]),
            colors=_nose_colors(self.colors[self.near_idx]),
            point_size=_NOSE_SIZE * 2.0 * g.HULL_RADIUS_M,
            point_shape="circle",
            precision="float32",
            visible=vehicle_style == "points",
        )
        # The set of near vehicles each node's colours were last sent for.
        self._colors_for = {"vehicles": self.near_idx, "far": self.near_idx, "noses": self.near_idx}
        pts, cols = path_segments(rec.eta, self.colors)
        self.paths = None
        if show_paths is None:
            show_paths = rec.n_vehicles <= PATHS_SHOWN_MAX_VEHICLES
        if len(pts):
            self.paths = scene.add_line_segments(
                f"{base}/paths", pts, cols, thickness=1.5, thickness_units="screen", visible=show_paths
            )
        self.body_groups: list[_BodyGroup] = []
        unit = {"cylinder": g.unit_cylinder(), "box": g.unit_box(), "sphere": g.unit_icosphere(1)}
        for shape in _BODY_SHAPES:
            bodies = [b for b in rec.bodies if b.shape == shape]
            if not bodies:
                continue
            v, f = unit[shape]
            colors = np.array([(235, 190, 40) if b.parent_vehicle < 0 else (110, 110, 120) for b in bodies], np.uint8)
            h = scene.add_batched_meshes_simple(
                f"{base}/bodies_{shape}",
                v,
                f,
                batched_wxyzs=np.array([np.asarray(b.quat_wxyz)[0] for b in bodies], np.float32),
                batched_positions=np.array([np.asarray(b.position)[0] for b in bodies], np.float32),
                batched_scales=np.array([_body_scale(b) for b in bodies], np.float32),
                batched_colors=colors,
                lod="off",
                cast_shadow=False,
                receive_shadow=False,
            )
            self.body_groups.append(_BodyGroup(shape, bodies, h))
        self.sphere_groups: list[_SphereGroup] = []
        sv, sf = g.unit_icosphere(2)
        for kind in dict.fromkeys(s.kind for s in rec.spheres):
            spheres = [s for s in rec.spheres if s.kind == kind]
            obstacle = kind == "obstacle"
            h = scene.add_batched_meshes_simple(
                f"{base}/spheres_{_safe(kind)}",
                sv,
                sf,
                batched_wxyzs=np.tile(np.array([1.0, 0.0, 0.0, 0.0], np.float32), (len(spheres), 1)),
                batched_positions=np.array([_center(s, 0) for s in spheres], np.float32),
                batched_scales=np.array([s.radius for s in spheres], np.float32),
                batched_colors=g.sphere_color(kind),
                opacity=_OBSTACLE_OPACITY if obstacle else _INFLUENCE_OPACITY,
                side="front" if obstacle else "double",
                lod="off",
                cast_shadow=False,
                receive_shadow=False,
            )
            moving = any(np.ndim(s.center) == 2 for s in spheres)
            self.sphere_groups.append(_SphereGroup(kind, spheres, h, moving))
        self.show(0)

    def show(self, index: int) -> None:
        """Pose every node at time step ``index`` (clipped to the record)."""
        rec = self.rec
        i = int(np.clip(index, 0, rec.n_steps - 1))
        eta = rec.eta[i]
        with self.server.atomic():
            # Only the shown style is sent: a hidden batched mesh still costs the client its upload.
            near = self.near_idx = self._near_choice(eta)
            self.far_idx = np.setdiff1d(np.arange(rec.n_vehicles), near, assume_unique=True)
            if self.vehicle_style == "hulls":
                if self._colors_stale("vehicles"):
                    self.vehicles.batched_colors = self.colors[near]
                self.vehicles.batched_positions = eta[near, :3].astype(np.float32)
                self.vehicles.batched_wxyzs = g.eta_to_wxyz(eta[near]).astype(np.float32)
                if self.far_points is not None:
                    if self._colors_stale("far"):
                        self.far_points.colors = self.colors[self.far_idx]
                    self.far_points.points = eta[self.far_idx, :3].astype(np.float32)
            else:
                self.vehicle_points.points = eta[:, :3].astype(np.float32)
                if self._colors_stale("noses"):
                    self.nose_points.colors = _nose_colors(self.colors[near])
                self.nose_points.points = _nose_points(eta[near])
            for grp in self.body_groups:
                grp.handle.batched_positions = np.array([np.asarray(b.position)[i] for b in grp.bodies], np.float32)
                grp.handle.batched_wxyzs = np.array([np.asarray(b.quat_wxyz)[i] for b in grp.bodies], np.float32)
            for sg in self.sphere_groups:
                if sg.moving:
                    sg.handle.batched_positions = np.array([_center(s, i) for s in sg.spheres], np.float32)
        self.index = i

    def set_vehicle_style(self, style: str) -> None:
        if style not in VEHICLE_STYLES:
            raise ValueError(f"vehicle_style must be one of {VEHICLE_STYLES}, got {style!r}")
        self.vehicle_style = style
        with self.server.atomic():
            self.show(self.index)
            self.vehicles.visible = style == "hulls"
            if self.far_points is not None:
                self.far_points.visible = style == "hulls"
            self.vehicle_points.visible = style == "points"
            self.nose_points.visible = style == "points"

    def set_camera(self, camera_n: np.ndarray | None) -> bool:
        """Where the camera is, (3,) in n, m (None: unknown); from the next pose the nearest are drawn in detail.

        Returns whether the set of near vehicles changes (the caller may re-show the frame).
        """
        self.camera_n = None if camera_n is None else np.asarray(camera_n, np.float64).reshape(3)
        return not np.array_equal(self._near_choice(self.rec.eta[max(self.index, 0)]), self.near_idx)

    def _near_choice(self, eta: np.ndarray) -> np.ndarray:
        """Indices (sorted) of the vehicles drawn in detail: all up to DETAIL_MAX, else the nearest the camera."""
        if self.rec.n_vehicles <= DETAIL_MAX or self.camera_n is None:
            return self.near_idx
        d2 = np.sum((eta[:, :3] - self.camera_n) ** 2, axis=1)
        return np.sort(np.argpartition(d2, DETAIL_MAX - 1)[:DETAIL_MAX])

    def _colors_stale(self, node: str) -> bool:
        """Whether ``node``'s colours were sent for another set of near vehicles (and note they are now current)."""
        stale = not np.array_equal(self._colors_for[node], self.near_idx)
        self._colors_for[node] = self.near_idx
        return stale

    def vehicle_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """What was last sent for the vehicles: positions (N, 3) in n, m; n_q_b (N, 4) wxyz.

        Vehicles drawn as a bare point (beyond the DETAIL_MAX nearest the camera) have no attitude:
        NaN. In "points" style the near ones' attitude is recovered from their nose point (yaw and
        pitch; roll is not drawn).
        """
        n = self.rec.n_vehicles
        p = np.full((n, 3), np.nan)
        q = np.full((n, 4), np.nan)
        near = self.near_idx
        if self.vehicle_style == "hulls":
            p[near] = np.asarray(self.vehicles.batched_positions, np.float64)
            q[near] = np.asarray(self.vehicles.batched_wxyzs, np.float64)
            if self.far_points is not None:
                p[self.far_idx] = np.asarray(self.far_points.points, np.float64)
            return p, q
        p[:] = np.asarray(self.vehicle_points.points, np.float64)
        axis = np.asarray(self.nose_points.points, np.float64) - p[near]
        eta = np.zeros((len(near), 6))
        eta[:, 4] = np.arctan2(-axis[:, 2], np.hypot(axis[:, 0], axis[:, 1]))
        eta[:, 5] = np.arctan2(axis[:, 1], axis[:, 0])
        q[near] = g.eta_to_wxyz(eta)
        return p, q

    def set_paths_visible(self, visible: bool) -> None:
        if self.paths is not None:
            self.paths.visible = visible

    def set_kind_visible(self, kind: str, visible: bool) -> None:
        for sg in self.sphere_groups:
            if sg.kind == kind:
                sg.handle.visible = visible

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box in n holding the paths, bodies and spheres: (lo (3,), hi (3,)) m."""
        pts = [self.rec.eta[:, :, :3].reshape(-1, 3)]
        for b in self.rec.bodies:
            pts.append(np.asarray(b.position, float).reshape(-1, 3))
        for s in self.rec.spheres:
            c = np.asarray(s.center, float).reshape(-1, 3)
            pts += [c - s.radius, c + s.radius]
        allp = np.concatenate(pts)
        return allp.min(0), allp.max(0)

    def remove(self) -> None:
        for h in [
            self.vehicles,
            self.far_points,
            self.vehicle_points,
            self.nose_points,
            self.paths,
            *(x.handle for x in self.body_groups),
            *(x.handle for x in self.sphere_groups),
        ]:
            if h is not None:
                h.remove()


def _nose_colors(colors: np.ndarray) -> np.ndarray:
    """(K, 3) uint8: each vehicle's colour blended halfway to white, for its nose point."""
    return (colors.astype(np.float64) * 0.5 + 127.5).round().astype(np.uint8)


def _nose_points(eta: np.ndarray) -> np.ndarray:
    """(K, 3) float32 points in n: each vehicle's nose, half a hull length ahead along its body x axis."""
    q = g.eta_to_wxyz(eta)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    b_x_in_n = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=1)  # n_R_b[:, 0]
    return (eta[:, :3] + 0.5 * g.HULL_LENGTH_M * b_x_in_n).astype(np.float32)


def _body_scale(b: Body) -> tuple[float, float, float]:
    """Per-axis scale of the unit mesh: cylinders (radius, length) along local z, boxes (x, y, z), spheres (r,)."""
    size = tuple(float(x) for x in b.size)
    if b.shape == "cylinder":
        r, length = size[0], size[1] if len(size) > 1 else size[0]
        return (r, r, length)
    if b.shape == "box":
        return (size[0], size[1], size[2]) if len(size) >= 3 else (size[0],) * 3
    return (size[0],) * 3


def _center(s: Sphere, i: int) -> np.ndarray:
    c = np.asarray(s.center, dtype=np.float64)
    return c[i] if c.ndim == 2 else c


def _safe(kind: str) -> str:
    return "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in kind) or "sphere"


def world_in_lines(n_vehicles: int) -> bool:
    """Whether the world is drawn for speed (big swarms): axes as lines, camera near plane beyond 1 m.

    viser's frame is a sphere and three cylinders, ~1150 triangles; a software renderer pays per
    triangle whatever its size on screen, so for a big swarm the axes are three lines drawn with the
    grid, one draw call for both. For the near plane see ``BIG_SWARM_NEAR_M``.
    """
    return n_vehicles > LOW_POLY_HULLS_ABOVE


# viser draws its background-image quad 1 m in front of the camera in every frame, even with no image
# set (its shader then discards every pixel): a full-screen pass that cost SwiftShader ~20 ms of a
# ~50 ms frame at 1024x640 with the vehicles hidden. With the near plane beyond 1 m the quad is clipped
# before it is rasterised. A big swarm spans tens of metres; the price is that nothing closer than
# this to the camera is drawn. Small runs keep viser's default (0.01 m), for close-ups of an arm.
BIG_SWARM_NEAR_M = 1.05


def add_world(server, n_vehicles: int = 0) -> None:
    """The root that makes NED read the right way up, with labelled N/E/D axes at the origin.

    n_vehicles: the run's vehicle count; above LOW_POLY_HULLS_ABOVE the axes are left to
    ``aim_camera``, which draws them as lines with the surface grid (``world_in_lines``).
    """
    scene = server.scene
    # No shadows: nothing here casts one (every mesh is cast_shadow=False), yet the default light's
    # cascaded shadow maps were still rendered and sampled every frame; on a software renderer that
    # more than doubled the cost of a frame with the grid in view.
    scene.configure_default_lights(enabled=True, cast_shadow=False)
    scene.add_frame(ROOT, show_axes=False, wxyz=g.NED_ROOT_WXYZ)
    if world_in_lines(n_vehicles):
        scene.add_frame(f"{ROOT}/axes", show_axes=False)
    else:
        scene.add_frame(f"{ROOT}/axes", axes_length=_AXES_LENGTH_M, axes_radius=0.01)
    for name, p in (("N", (0.6, 0.0, 0.0)), ("E", (0.0, 0.6, 0.0)), ("D", (0.0, 0.0, 0.6))):
        scene.add_label(f"{ROOT}/axes/{name}", name, position=p)


def aim_camera(server, scene: SceneRecord) -> None:
    """Initial camera: from the south-west and above (in n: -x, -y, -z), seeing the whole run.

    Also lays the sea-surface grid (z = 0 in n) under the run's footprint; for a big swarm
    (``world_in_lines``) the N/E/D axes are drawn in the same node and the near plane is
    ``BIG_SWARM_NEAR_M``.
    """
    lo, hi = scene.bounds()
    center = 0.5 * (lo + hi)
    span = float(max(np.max(hi - lo), 1.0))
    c_w = g.ned_to_world(center)
    cam = server.initial_camera
    cam.look_at = tuple(float(x) for x in c_w)
    cam.position = tuple(float(x) for x in c_w + np.array([-0.6, 0.6, 0.55]) * span)
    cam.far = max(1000.0, 20.0 * span)
    if world_in_lines(scene.rec.n_vehicles):
        cam.near = BIG_SWARM_NEAR_M
    size = float(np.ceil(1.2 * span))
    cell = max(0.5, float(10 ** np.floor(np.log10(size / 4))))
    pts, cols = surface_grid(center[:2], size, cell)
    if world_in_lines(scene.rec.n_vehicles):
        ap, ac = axes_segments()
        pts, cols = np.concatenate([pts, ap]), np.concatenate([cols, ac])
    # Thin screen-space lines, not viser's add_grid: its full-plane grid shader cost the software
    # (SwiftShader) renderer ~25 ms a frame at 1024x640, about as much as the whole rest of a frame.
    server.scene.add_line_segments(f"{ROOT}/surface", pts, cols, thickness=1.0, thickness_units="screen")
    scene.set_camera(g.ned_to_world(np.asarray(cam.position, np.float64)))  # world -> n: the same half turn
    scene.show(scene.index)


def axes_segments(length: float = _AXES_LENGTH_M) -> tuple[np.ndarray, np.ndarray]:
    """The N, E, D axes of n from the origin as three segments, coloured like viser's frame (x red, y green, z blue).

    Returns points (3, 2, 3) float32 m in n and colors (3, 2, 3) uint8.
    """
    pts = np.zeros((3, 2, 3), np.float32)
    pts[np.arange(3), 1, np.arange(3)] = length
    cols = np.repeat(np.array([[204, 0, 0], [0, 204, 0], [0, 0, 204]], np.uint8)[:, None, :], 2, axis=1)
    return pts, cols


def surface_grid(center_xy: np.ndarray, size: float, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """The sea surface (z = 0 in n) as a square grid of line segments centred on ``center_xy`` (2,) m.

    Every 5th line is darker (a section line). Returns points (S, 2, 3) float32 m and colors (S, 2, 3) uint8.
    """
    n = max(1, int(np.ceil(size / cell / 2)))
    ticks = np.arange(-n, n + 1)
    half = n * cell
    cx, cy = float(center_xy[0]), float(center_xy[1])
    segs, cols = [], []
    for k in ticks:
        c = (150, 150, 160) if k % 5 == 0 else (205, 205, 212)
        segs.append([[cx + k * cell, cy - half, 0.0], [cx + k * cell, cy + half, 0.0]])
        segs.append([[cx - half, cy + k * cell, 0.0], [cx + half, cy + k * cell, 0.0]])
        cols += [[c, c], [c, c]]
    return np.asarray(segs, np.float32), np.asarray(cols, np.uint8)
