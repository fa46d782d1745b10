"""Meshes and pose conversions for the viewer (NumPy only, no jax).

The viewer draws everything under one root node whose fixed rotation turns the NED
world n (x north, y east, z down) into viser's z-up world: a half turn about north,
so (x, y, z)_n is drawn at (x, -y, -z) and "down" points down on the screen. Poses
below the root stay in n, exactly as the RunRecord holds them.
"""

from __future__ import annotations

import numpy as np

from hippojax.log._encode import quat_wxyz_from_euler

__all__ = [
    "NED_ROOT_WXYZ",
    "eta_to_wxyz",
    "ned_to_world",
    "hull_mesh",
    "hull_mesh_low",
    "unit_cylinder",
    "unit_box",
    "unit_icosphere",
    "vehicle_colors",
    "sphere_color",
]

# Half turn about x: viser world (z up) <- n (z down). Rotation by pi about x in wxyz.
NED_ROOT_WXYZ = (0.0, 1.0, 0.0, 0.0)

# FeelHippo hull (DESIGN.md physics notes, thesis §1.3): a cylinder L = 0.35 m, R = 0.105 m.
HULL_LENGTH_M = 0.35
HULL_RADIUS_M = 0.105


def eta_to_wxyz(eta: np.ndarray) -> np.ndarray:
    """n_q_b of ZYX Euler angles, vectorised.

    eta: (..., 6) poses [x y z phi theta psi] in n, m and rad (only the angles are used).
    Returns (..., 4) unit quaternions wxyz, n_R_b = Rz(psi) Ry(theta) Rx(phi) (thesis (1.3)).
    """
    return quat_wxyz_from_euler(np.asarray(eta, dtype=np.float64)[..., 3:6])


def ned_to_world(p_n: np.ndarray) -> np.ndarray:
    """Where a point of n is drawn in viser's world: (..., 3) m -> (..., 3) m, (x, -y, -z)."""
    p = np.array(p_n, dtype=np.float64, copy=True)
    p[..., 1:] *= -1.0
    return p


def _ring(n: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.cos(a), np.sin(a)


def unit_cylinder(sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder of radius 1 and length 1 along local z, centred at the origin.

    Returns vertices (V, 3) float32 and faces (F, 3) uint32, counter-clockwise seen from
    outside. Sides and caps have their own vertices so shading normals stay sharp.
    """
    c, s = _ring(sections)
    z0 = np.full(sections, -0.5)
    z1 = np.full(sections, 0.5)
    side = np.concatenate([np.stack([c, s, z0], 1), np.stack([c, s, z1], 1)])
    i = np.arange(sections)
    j = (i + 1) % sections
    side_faces = np.concatenate([np.stack([i, j, j + sections], 1), np.stack([i, j + sections, i + sections], 1)])
    base = len(side)
    bottom = np.concatenate([[[0.0, 0.0, -0.5]], np.stack([c, s, z0], 1)])
    bottom_faces = np.stack([np.zeros(sections, int), 1 + j, 1 + i], 1) + base
    base2 = base + len(bottom)
    top = np.concatenate([[[0.0, 0.0, 0.5]], np.stack([c, s, z1], 1)])
    top_faces = np.stack([np.zeros(sections, int), 1 + i, 1 + j], 1) + base2
    verts = np.concatenate([side, bottom, top]).astype(np.float32)
    faces = np.concatenate([side_faces, bottom_faces, top_faces]).astype(np.uint32)
    return verts, faces


def hull_mesh(length: float = HULL_LENGTH_M, radius: float = HULL_RADIUS_M) -> tuple[np.ndarray, np.ndarray]:
    """FeelHippo-like hull in body frame b (x forward, y starboard, z down).

    A cylinder along x with a cone nose at +x (so heading reads at a glance) and a fin
    on top (-z in b) so roll reads too. Returns vertices (V, 3) float32 m, faces (F, 3).
    """
    cv, cf = unit_cylinder(20)
    # Local z of the unit cylinder -> body x; scale to the hull.
    body = np.stack([cv[:, 2] * length, cv[:, 0] * radius, cv[:, 1] * radius], 1)
    # Rotating (x, y, z) -> (z, x, y) is a proper rotation, so the winding stays outward.
    parts_v = [body]
    parts_f = [cf]
    n = 20
    c, s = _ring(n)
    nose_len = 0.35 * radius
    ring = np.stack([np.full(n, 0.5 * length), c * radius, s * radius], 1)
    tip = np.array([[0.5 * length + nose_len, 0.0, 0.0]])
    i = np.arange(n)
    j = (i + 1) % n
    base = sum(len(v) for v in parts_v)
    parts_v.append(np.concatenate([tip, ring]))
    parts_f.append(np.stack([np.zeros(n, int), 1 + i, 1 + j], 1) + base)
    # Fin: a thin triangle-prism above the rear of the hull, pointing up (-z in b).
    x0, x1 = -0.5 * length, -0.15 * length
    h = -(radius + 0.6 * radius)
    w = 0.08 * radius
    fin = np.array(
        [
            [x0, -w, -radius * 0.8],
            [x1, -w, -radius * 0.8],
            [x0, -w, h],
            [x0, w, -radius * 0.8],
            [x1, w, -radius * 0.8],
            [x0, w, h],
        ]
    )
    base = sum(len(v) for v in parts_v)
    fin_faces = (
        np.array([[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [0, 3, 5], [0, 5, 2]]) + base
    )
    parts_v.append(fin)
    parts_f.append(fin_faces)
    return np.concatenate(parts_v).astype(np.float32), np.concatenate(parts_f).astype(np.uint32)


def hull_mesh_low(length: float = HULL_LENGTH_M, radius: float = HULL_RADIUS_M) -> tuple[np.ndarray, np.ndarray]:
    """The hull in 16 triangles, for big swarms: a four-sided body, a pointed nose and the top fin.

    Same frame, size, nose (+x) and fin (-z) as ``hull_mesh`` (108 triangles). A software renderer
    pays per triangle whatever its size on screen (~2-5 us at 1024x640 with SwiftShader), so 1000
    detailed hulls cost ~0.3 s a frame and 1000 of these ~40 ms.
    Returns vertices (14, 3) float32 m and faces (16, 3) uint32, counter-clockwise seen from outside.
    """
    x0, x1 = -0.5 * length, 0.3 * length
    tip = 0.5 * length + 0.35 * radius
    ring = [(0.0, -radius), (radius, 0.0), (0.0, radius), (-radius, 0.0)]  # (y, z): top, starboard, bottom, port
    v = [[x0, y, z] for y, z in ring] + [[x1, y, z] for y, z in ring] + [[tip, 0.0, 0.0]]
    f = []
    for k in range(4):
        a, b = k, (k + 1) % 4
        f += [[a, b, 4 + b], [a, 4 + b, 4 + a]]  # side
        f.append([4 + a, 4 + b, 8])  # nose
    f += [[0, 2, 1], [0, 3, 2]]  # tail cap
    # Fin: a thin wedge on top of the rear (-z in b), two faces so it shows from both sides.
    w = 0.08 * radius
    v += [[x0, -w, -radius], [-0.15 * length, -w, -0.8 * radius], [x0, -w, -1.6 * radius],
          [x0, w, -radius], [-0.15 * length, w, -0.8 * radius]]  # fmt: skip
    f += [[9, 11, 10], [12, 13, 11]]
    return np.asarray(v, np.float32), np.asarray(f, np.uint32)


def unit_box() -> tuple[np.ndarray, np.ndarray]:
    """Cube of side 1 centred at the origin: vertices (24, 3) float32, faces (12, 3) uint32."""
    verts = []
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            quad = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = 0.5 * sign
                p[u] = 0.5 * du
                p[v] = 0.5 * dv
                quad.append(p)
            b = len(verts)
            verts.extend(quad)
            # Outward winding: (u, v, axis) right-handed for axis 0 and 2, left for 1.
            outward = (sign > 0) == (axis != 1)
            faces.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]] if outward else [[b, b + 2, b + 1], [b, b + 3, b + 2]])
    return np.asarray(verts, np.float32), np.asarray(faces, np.uint32)


def unit_icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Sphere of radius 1: a subdivided icosahedron, vertices float32, faces uint32."""
    t = (1.0 + 5.0**0.5) / 2.0
    verts = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
             [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]  # fmt: skip
    faces = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
             [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11],
             [6, 2, 10], [8, 6, 7], [9, 8, 1]]  # fmt: skip
    v = [np.asarray(p, float) / np.linalg.norm(p) for p in verts]

    def midpoint(a: int, b: int, mid: dict[tuple[int, int], int]) -> int:
        key = (min(a, b), max(a, b))
        if key not in mid:
            m = v[a] + v[b]
            v.append(m / np.linalg.norm(m))
            mid[key] = len(v) - 1
        return mid[key]

    for _ in range(subdivisions):
        mid: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b, mid), midpoint(b, c, mid), midpoint(c, a, mid)
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new
    return np.asarray(v, np.float32), np.asarray(faces, np.uint32)


# A qualitative palette (distinct hues, readable on the light viser background).
_PALETTE = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
     [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]],
    dtype=np.uint8,
)  # fmt: skip


def vehicle_colors(n: int) -> np.ndarray:
    """(n, 3) uint8 colours, one per vehicle, cycling a 10-colour palette."""
    return _PALETTE[np.arange(n) % len(_PALETTE)]


_SPHERE_COLORS = {
    "obstacle": (120, 100, 90),
    "vehicle_influence": (70, 140, 255),
    "object_influence": (255, 160, 40),
    "swarm": (60, 190, 90),
    "workspace": (200, 80, 200),
}


def sphere_color(kind: str) -> tuple[int, int, int]:
    """Colour of a sphere kind; unknown kinds get a neutral violet."""
    return _SPHERE_COLORS.get(kind, (150, 120, 220))
