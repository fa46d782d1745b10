"""I-AUV multibody fast path: the physics of ``_dynamics.derivative``, scalar-wise over lanes.

``_dynamics`` is written for one vehicle on small (6,)/(6, 6) arrays and vmapped. For
large batches this module writes the same model -- CRBA mass matrix with the added mass
inside each body's spatial inertia, RNEA bias forces with exactly the force model of
``_dynamics._body_forces`` (rigid and added-mass Coriolis in the relative twist, current,
quadratic and linear drag in each body's hydrodynamic frame, weight and buoyancy),
an unrolled Cholesky solve of the (6+n)x(6+n) system, quaternion kinematics -- as a
Python-unrolled sequence of elementwise operations on a structure-of-arrays state: a
tuple of 13+2n arrays of one common shape (B,), or (BLOCK,) inside a kernel. There is
no matmul, stack, concatenate or indexing in the vector field, so the very same
function body runs in XLA (:func:`rollout_soa`) and inside the Pallas Triton kernel of
``_pallas.py``.

Structure it exploits (checked by :meth:`MultibodySoA.from_params`):

* every joint is a hinge about its body's z axis (``MultibodyParams``' definition), so a
  joint transform is a fixed rotation ``R_tree``, a translation ``p_tree`` and a turn
  Rz(q): motion and force transforms are applied as rotation + cross product, never as
  6x6 matrices, and the composite inertia is carried to the parent as
  rotate-then-shift of its three 3x3 blocks;
* spatial inertias and added masses are symmetric (21 entries each are stored and used);
* ``X_hydro`` is a rigid motion transform (rotation + translation);
* weight and buoyancy only enter as W - B and W r_g - B r_b.

A ``MultibodyParams`` without the symmetric inertias or the rigid hydrodynamic frames
raises ``ValueError`` naming the field and body. Drag matrices may be full 6x6.

Coefficients: :meth:`MultibodySoA.columns` is a flat tuple of scalars, each shared
(``()``) or per vehicle (``(B,)``: a sweep; build with :meth:`MultibodySoA.stack`).
Because the vector field multiplies through small helpers that skip Python ``0.0``
and ``1.0``, passing Python floats instead of arrays (``bake=True``; the Pallas kernel
does it for shared values) folds the model's structural zeros (diagonal drag,
axis-aligned links, signed-permutation joint rotations) into the compiled code. With
arrays (the default in XLA) only the columns that are zero in the model's sparsity
pattern (``MultibodySoA.nonzero``, static) are skipped, and values change without
recompiling. On the CPU, :func:`rollout_soa` compiles with XLA's fusion pass off
(:func:`_cpu_options` says why).

Cost (``hippojax._bench.multibody.step_cost``: XLA's cost analysis of the unoptimised
float32 rk4 step of the thesis I-AUV, 13 DOF, current on, per vehicle): 19.8 kFLOP with
the coefficients as arrays (281 of 1292 columns non-zero: the sparsity pattern below),
18.0 kFLOP baked, and 109 transcendentals (7 sin, 7 cos, 13 rsqrt per stage, one rsqrt
to renormalise). At 67 TFLOP/s (H100 FP32) the compute roofline is 3.4e9 (arrays) and
3.7e9 (baked) I-AUV-steps/s; the issue's 1e8 is 3 % of it. The state is 108 bytes: a
scan that reads and writes it once per step from 3.35 TB/s of HBM would allow 1.6e10,
but XLA splits the vector field into many fusions (each re-reading its inputs), which is
why the Pallas kernel keeps ``steps`` steps in registers.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array, pytree_dataclass, static

from .._structured import from_soa, to_soa
from ._dynamics import _RK4_A, _RK4_B
from ._params import MultibodyParams

__all__ = ["MultibodySoA", "derivative_soa", "rk4_soa", "rollout_soa", "to_soa", "from_soa"]

# Asymmetry / non-rigidity below this fraction of a matrix's largest entry counts as
# round-off (float64 assembly of the TOML values gives ~1e-16).
_STRUCTURE_RTOL = 1e-9
# Rotation entries (bounded by 1) below this many machine epsilons are snapped to exact
# zero, so that cos(pi/2) ~ 6e-17 (4e-8 in float32) folds away when baked.
_SNAP_EPS = 8.0

# upper triangle of a symmetric 6x6, row-major: the order of the 21 stored entries
_SYM6 = tuple((i, j) for i in range(6) for j in range(i, 6))


# ---------------------------------------------------------------------------------------
# scalar algebra that folds Python zeros and ones (baked coefficients, structural zeros)

def _num(x) -> bool:
    return isinstance(x, (int, float))


def _mul(a, b):
    for c, x in ((a, b), (b, a)):  # fold a Python 0, 1 or -1 on either side
        if _num(c):
            if c == 0:
                return 0.0
            if c == 1:
                return x
            if c == -1:
                return _neg(x)
    return a * b


def _neg(a):
    return -a if not _num(a) else (0.0 if a == 0 else -a)


def _add(*xs):
    out = None
    for x in xs:
        if _num(x) and x == 0:
            continue
        out = x if out is None else out + x
    return 0.0 if out is None else out


def _sub(a, b):
    if _num(b) and b == 0:
        return a
    if _num(a) and a == 0:
        return _neg(b)
    return a - b


def _dot(cs, xs):
    return _add(*(_mul(c, x) for c, x in zip(cs, xs)))


def _cross(a, b):
    return (_sub(_mul(a[1], b[2]), _mul(a[2], b[1])),
            _sub(_mul(a[2], b[0]), _mul(a[0], b[2])),
            _sub(_mul(a[0], b[1]), _mul(a[1], b[0])))


def _add3(a, b):
    return tuple(_add(x, y) for x, y in zip(a, b))


def _sub3(a, b):
    return tuple(_sub(x, y) for x, y in zip(a, b))


def _mv3(M, x):  # M x, M nested 3x3
    return tuple(_dot(M[i], x) for i in range(3))


def _mtv3(M, x):  # M^T x
    return tuple(_dot((M[0][i], M[1][i], M[2][i]), x) for i in range(3))


def _rz(c, s, x):  # Rz(q) x
    return (_sub(_mul(c, x[0]), _mul(s, x[1])), _add(_mul(s, x[0]), _mul(c, x[1])), x[2])


def _rzt(c, s, x):  # Rz(q)^T x
    return (_add(_mul(c, x[0]), _mul(s, x[1])), _sub(_mul(c, x[1]), _mul(s, x[0])), x[2])


def _sym6(e):
    """21 upper-triangle entries -> nested 6x6 (M[i][j] is M[j][i]: one value, no copy)."""
    M = [[None] * 6 for _ in range(6)]
    for (i, j), v in zip(_SYM6, e):
        M[i][j] = M[j][i] = v
    return M


def _symv(M, x):
    return tuple(_dot(M[i], x) for i in range(6))


def _crf(v, f):
    """v x* f = [w x n + u x f, w x f] (angular first)."""
    w, u = v[:3], v[3:]
    return (*_add3(_cross(w, f[:3]), _cross(u, f[3:])), *_cross(w, f[3:]))


# ---------------------------------------------------------------------------------------
# joint transforms: ^iX_lambda = motion_transform(R_tree Rz(q), p_tree), applied in parts

def _x_motion(J, m):
    """^iX_lambda m: [E w, E (u - p x w)] with E = Rz(q)^T R^T."""
    R, p, c, s = J
    w, u = m[:3], m[3:]
    return (*_rzt(c, s, _mtv3(R, w)), *_rzt(c, s, _mtv3(R, _sub3(u, _cross(p, w)))))


def _xt_force(J, f):
    """^iX_lambda^T f: [E^T n + p x (E^T f), E^T f], from the child to the parent."""
    R, p, c, s = J
    n1 = _mv3(R, _rz(c, s, f[:3]))
    f1 = _mv3(R, _rz(c, s, f[3:]))
    return (*_add3(n1, _cross(p, f1)), *f1)


def _rot_vec(J, x):
    """E x: a free 3-vector from the parent's coordinates into the child's."""
    R, _, c, s = J
    return _rzt(c, s, _mtv3(R, x))


def _congruence(J, M):
    """X^T M X for a symmetric 6x6 M of the child: the parent's view of the inertia.

    X = blockdiag(E, E) T with T = [[1, 0], [-S(p), 1]]: rotate the blocks A, B, C of M
    by E^T = R Rz, then A'' = A' - (B'S + (B'S)^T) - S C' S, B'' = B' + S C', C'' = C'.
    """
    R, p, c, s = J

    def rot(X, sym):  # Q X Q^T with Q = R Rz: Rz first (cheap), then R
        Y = [[None] * 3 for _ in range(3)]
        Z = [_rz(c, s, (X[0][j], X[1][j], X[2][j])) for j in range(3)]  # columns of Rz X
        for i in range(3):  # (Rz X) Rz^T: rows of (Rz X) turned
            row = _rz(c, s, (Z[0][i], Z[1][i], Z[2][i]))
            for j in range(3):
                Y[i][j] = row[j]
        Zc = [_mv3(R, (Y[0][j], Y[1][j], Y[2][j])) for j in range(3)]  # columns of R Y
        out = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(3):
                if sym and j < i:
                    out[i][j] = out[j][i]
                    continue
                out[i][j] = _dot((R[j][0], R[j][1], R[j][2]), (Zc[0][i], Zc[1][i], Zc[2][i]))
        return out

    A = rot([[M[i][j] for j in range(3)] for i in range(3)], True)
    B = rot([[M[i][3 + j] for j in range(3)] for i in range(3)], False)
    C = rot([[M[3 + i][3 + j] for j in range(3)] for i in range(3)], True)
    # K = B' S: row_i(B') S = row_i(B') x p ; Y = C' S likewise; S Y column-wise p x Y[:, j]
    K = [_cross(B[i], p) for i in range(3)]
    Yc = [_cross(C[i], p) for i in range(3)]
    SCS = [_cross(p, (Yc[0][j], Yc[1][j], Yc[2][j])) for j in range(3)]  # SCS[j] = column j
    SC = [_cross(p, (C[0][j], C[1][j], C[2][j])) for j in range(3)]  # column j of S C'
    out = [[None] * 6 for _ in range(6)]
    for i in range(3):
        for j in range(i, 3):
            out[i][j] = out[j][i] = _sub(_sub(A[i][j], _add(K[i][j], K[j][i])), SCS[j][i])
            out[3 + i][3 + j] = out[3 + j][3 + i] = C[i][j]
        for j in range(3):
            out[i][3 + j] = out[3 + j][i] = _add(B[i][j], SC[j][i])
    return out


def _add_sym(M, N):
    out = [[None] * 6 for _ in range(6)]
    for i, j in _SYM6:
        out[i][j] = out[j][i] = _add(M[i][j], N[i][j])
    return out


# ---------------------------------------------------------------------------------------
# coefficients

_PER_BODY = (("inertia", 21), ("inertia_rb", 21), ("added_mass", 21), ("R_hydro", 9), ("p_hydro", 3),
             ("D_lin", 36), ("D_quad", 36), ("net_weight", 1), ("moment_arm", 3))
_PER_JOINT = (("R_tree", 9), ("p_tree", 3))
_BODY_COLS = sum(k for _, k in _PER_BODY)
_JOINT_COLS = sum(k for _, k in _PER_JOINT)


@pytree_dataclass
class MultibodySoA:
    """The I-AUV's coefficients for the structure-of-arrays path (angular first, body frames).

    Per body b (nb = n + 1, the vehicle first), an optional trailing (B,) axis for
    per-vehicle values:
      inertia, inertia_rb, added_mass: (nb, 21[, B]) upper triangles (row-major) of
        I_RB + M_A, I_RB and M_A about the body origin, kg, kg m, kg m^2.
      R_hydro: (nb, 9[, B]) E_h, body-to-hydrodynamic-frame rotation of X_hydro, row-major.
      p_hydro: (nb, 3[, B]) hydrodynamic frame origin in the body, m.
      D_lin, D_quad: (nb, 36[, B]) damping in the hydrodynamic frame, row-major.
      net_weight: (nb[, B]) W - B, N.  moment_arm: (nb, 3[, B]) W r_g - B r_b, N m.
    Per joint i: R_tree (n, 9[, B]) parent_R_child at q = 0, row-major; p_tree (n, 3[, B]) m.
    Static: ``nonzero``, one flag per column (:meth:`columns` order): the sparsity pattern.
    A column off in it is the Python 0.0 in :meth:`columns`, so the vector field skips its
    terms even unbaked; values of the others change without recompiling. A changed pattern
    recompiles, and a column off gets no gradient: ``from_params(..., dense=True)`` keeps all.
    """

    inertia: Array
    inertia_rb: Array
    added_mass: Array
    R_hydro: Array
    p_hydro: Array
    D_lin: Array
    D_quad: Array
    net_weight: Array
    moment_arm: Array
    R_tree: Array
    p_tree: Array
    nonzero: tuple[bool, ...] | None = static(None)

    @property
    def n_joints(self) -> int:
        return self.R_tree.shape[0]

    @classmethod
    def from_params(cls, mp: MultibodyParams, dense: bool = False) -> MultibodySoA:
        """Extracts the coefficients; ``ValueError`` if ``mp`` lacks the structure (module doc).

        ``dense``: keep every column (no sparsity pattern), e.g. to sweep or differentiate
        a coefficient that is zero in ``mp``.
        """
        A = {k: np.asarray(getattr(mp, k)) for k in mp.__dataclass_fields__}
        for k, a in A.items():
            if not np.all(np.isfinite(a)):
                raise ValueError(f"MultibodyParams.{k} has non-finite entries")
        nb = mp.n_joints + 1
        for name in ("inertia_rb", "added_mass"):
            for b in range(nb):
                M = A[name][b]
                asym = np.abs(M - M.T).max()
                if asym > _STRUCTURE_RTOL * max(np.abs(M).max(), 1e-300):
                    raise ValueError(f"SoA path needs a symmetric MultibodyParams.{name}[{b}]; "
                                     f"max |M - M^T| = {asym:.3g}")
        Rh, ph = [], []
        for b in range(nb):
            X = A["X_hydro"][b]
            E, L = X[:3, :3], X[3:, :3]
            scale = max(np.abs(X).max(), 1e-300)
            bad = (np.abs(X[:3, 3:]).max() > _STRUCTURE_RTOL * scale
                   or np.abs(X[3:, 3:] - E).max() > _STRUCTURE_RTOL * scale
                   or np.abs(E @ E.T - np.eye(3)).max() > _STRUCTURE_RTOL)
            S = -E.T @ L
            if bad or np.abs(S + S.T).max() > _STRUCTURE_RTOL * scale:
                raise ValueError(f"SoA path needs MultibodyParams.X_hydro[{b}] to be a rigid motion transform "
                                 f"[[E, 0], [-E S(p), E]] with E a rotation; got\n{X!r}")
            Rh.append(E)
            ph.append(np.array([S[2, 1], S[0, 2], S[1, 0]]))
        dtype = mp.inertia_rb.dtype
        snap = _SNAP_EPS * np.finfo(np.dtype(dtype)).eps

        def rot(a):  # (k, 3, 3) -> (k, 9), exact zeros for round-off
            a = np.asarray(a, np.float64).reshape(a.shape[0], 9)
            return np.where(np.abs(a) <= snap, 0.0, a)

        def sym(M):
            return np.stack([M[:, i, j] for i, j in _SYM6], axis=1)

        W, B = A["weight"], A["buoyancy"]
        out = dict(
            inertia=sym(A["inertia_rb"] + A["added_mass"]), inertia_rb=sym(A["inertia_rb"]),
            added_mass=sym(A["added_mass"]), R_hydro=rot(np.stack(Rh)), p_hydro=np.stack(ph),
            D_lin=A["D_lin"].reshape(nb, 36), D_quad=A["D_quad"].reshape(nb, 36), net_weight=W - B,
            moment_arm=W[:, None] * A["r_g"] - B[:, None] * A["r_b"],
            R_tree=rot(A["R_tree"]), p_tree=A["p_tree"].reshape(-1, 3),
        )
        model = cls(**{k: jnp.asarray(v, dtype) for k, v in out.items()})
        if dense:
            return model
        pattern = tuple(bool(c != 0) for c in _columns(model, out.__getitem__))
        return model.replace(nonzero=pattern)

    def replace(self, **changes: Any) -> MultibodySoA:
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__}
        fields.update(changes)
        return type(self)(**fields)

    @staticmethod
    def stack(models: list[MultibodySoA]) -> MultibodySoA:
        """Per-vehicle coefficients: every field gets a trailing (B,) axis, one model per lane.

        The sparsity pattern is the union of the models' patterns.
        """
        pats = [m.nonzero for m in models]
        pattern = None if any(p is None for p in pats) else tuple(any(z) for z in zip(*pats))
        arrays = jax.tree.map(lambda *a: jnp.stack(a, axis=-1), *[m.replace(nonzero=None) for m in models])
        return arrays.replace(nonzero=pattern)

    def astype(self, dtype: Any) -> MultibodySoA:
        return jax.tree.map(lambda x: jnp.asarray(x, dtype), self)

    def columns(self) -> tuple[Array, ...]:
        """Every coefficient as one scalar (or (B,) lane array), in the order the vector field reads."""
        return _columns(self, lambda name: getattr(self, name))

    def baked(self) -> tuple[Any, ...]:
        """:meth:`columns` with every shared value as a Python float (compile-time constant).

        Per-vehicle (B,) columns stay arrays. Needs concrete values: call it on a model
        closed over by the traced function (or outside jit), not on a jit argument.
        """
        fields = {}
        for name in self.__dataclass_fields__:
            if name == "nonzero":
                continue
            a = getattr(self, name)
            if isinstance(a, jax.core.Tracer):
                raise ValueError("baking needs concrete coefficients: close over the model (do not "
                                 f"pass it through jit) or use bake=False; MultibodySoA.{name} is traced")
            fields[name] = np.asarray(a)
        cols = _columns(self, fields.__getitem__)
        arrays = self.columns() if any(np.ndim(c) for c in cols) else cols
        return tuple(float(c) if np.ndim(c) == 0 else a for c, a in zip(cols, arrays))


def _columns(model: MultibodySoA, get) -> tuple[Any, ...]:
    cols: list[Any] = []
    for b in range(model.n_joints + 1):
        for name, k in _PER_BODY:
            a = get(name)[b]
            cols.extend([a] if k == 1 else [a[j] for j in range(k)])
    for i in range(model.n_joints):
        for name, k in _PER_JOINT:
            a = get(name)[i]
            cols.extend(a[j] for j in range(k))
    if model.nonzero is not None:
        cols = [c if on else 0.0 for c, on in zip(cols, model.nonzero)]
    return tuple(cols)


def n_columns(n_joints: int) -> int:
    """len(MultibodySoA.columns()) for n joints."""
    return (n_joints + 1) * _BODY_COLS + n_joints * _JOINT_COLS


def _unpack(cols, n):
    if len(cols) != n_columns(n):
        raise ValueError(f"expected {n_columns(n)} coefficient columns for {n} joints, got {len(cols)}")
    it = iter(cols)
    take = lambda k: tuple(next(it) for _ in range(k))  # noqa: E731
    bodies = []
    for _ in range(n + 1):
        I, Irb, MA = _sym6(take(21)), _sym6(take(21)), _sym6(take(21))
        Rh = take(9)
        body = dict(I=I, Irb=Irb, MA=MA, Rh=(Rh[0:3], Rh[3:6], Rh[6:9]), ph=take(3),
                    Dl=take(36), Dq=take(36), net=take(1)[0], mr=take(3))
        bodies.append(body)
    joints = []
    for _ in range(n):
        R = take(9)
        joints.append(((R[0:3], R[3:6], R[6:9]), take(3)))
    return bodies, joints


# ---------------------------------------------------------------------------------------
# the vector field

def _body_force(bd, v, a, e, cl):
    """Force on one body (angular first, its frame): the model of ``_dynamics._body_forces``.

    v, a: twist and bias acceleration; e: world down (NED z) in the body; cl: current in
    the body (None: still water).
    """
    w = v[:3]
    f = _add6(_symv(bd["I"], a), _crf(v, _symv(bd["Irb"], v)))
    MA = bd["MA"]
    if cl is None:
        vr = v
        f = _add6(f, _crf(vr, _symv(MA, vr)))
    else:
        vr = (*w, *_sub3(v[3:], cl))
        cdot_lin = tuple(_neg(x) for x in _cross(w, cl))
        mvr = _symv(MA, vr)
        mcd = tuple(_dot((MA[i][3], MA[i][4], MA[i][5]), cdot_lin) for i in range(6))
        f = _add6(f, _sub6(_crf(vr, mvr), mcd))
    # drag in the hydrodynamic frame: v_h = X_h v_r, f += X_h^T (D_l v_h + D_q |v_h| v_h)
    Eh, ph = bd["Rh"], bd["ph"]
    wr, ur = vr[:3], vr[3:]
    vh = (*_mv3(Eh, wr), *_mv3(Eh, _sub3(ur, _cross(ph, wr))))
    avh = tuple(_mul(jnp.abs(x), x) if not _num(x) else 0.0 for x in vh)
    Dl, Dq = bd["Dl"], bd["Dq"]
    fh = tuple(_add(_dot(Dl[6 * i:6 * i + 6], vh), _dot(Dq[6 * i:6 * i + 6], avh)) for i in range(6))
    fl = _mtv3(Eh, fh[3:])
    f = _add6(f, (*_add3(_mtv3(Eh, fh[:3]), _cross(ph, fl)), *fl))
    # restoring: f_rest = [(W r_g - B r_b) x e, (W - B) e]
    net, mr = bd["net"], bd["mr"]
    return _sub6(f, (*_cross(mr, e), *(_mul(net, x) for x in e)))


def _add6(a, b):
    return tuple(_add(x, y) for x, y in zip(a, b))


def _sub6(a, b):
    return tuple(_sub(x, y) for x, y in zip(a, b))


def _cholesky_solve(H, b):
    """H x = b for symmetric positive definite H (nested lists, lower triangle read)."""
    m = len(b)
    L = [[None] * m for _ in range(m)]
    inv = [None] * m
    for j in range(m):
        d = _sub(H[j][j], _add(*(_mul(L[j][k], L[j][k]) for k in range(j))))
        inv[j] = jax.lax.rsqrt(d)
        for i in range(j + 1, m):
            L[i][j] = _mul(_sub(H[i][j], _add(*(_mul(L[i][k], L[j][k]) for k in range(j)))), inv[j])
        col = [L[i][j] for i in range(j + 1, m)]
        for i in range(j + 1, m):
            L[i][j] = col[i - j - 1]
    y = [None] * m
    for i in range(m):
        y[i] = _mul(_sub(b[i], _add(*(_mul(L[i][k], y[k]) for k in range(i)))), inv[i])
    x = [None] * m
    for i in range(m - 1, -1, -1):
        x[i] = _mul(_sub(y[i], _add(*(_mul(L[k][i], x[k]) for k in range(i + 1, m)))), inv[i])
    return x


def derivative_soa(cols: tuple[Any, ...], X: tuple[Any, ...], tau: tuple[Any, ...],
                   current: tuple[Any, ...] | None = None) -> tuple[Any, ...]:
    """x_dot of x = [q (7+n), v (6+n)], component-wise: ``_dynamics.derivative``'s physics.

    Args:
      cols: :meth:`MultibodySoA.columns` (arrays, or Python floats where baked).
      X: 13+2n arrays of one shape: [n_p_b (3, m), n_q_b wxyz (4), joint angles (n, rad),
        nu (6, Fossen order [u v w p q r], body frame), joint rates (n, rad/s)].
      tau: 6+n components, each broadcastable to X's shape: body wrench (Fossen order,
        N, N m) and joint torques (N m).
      current: 3 components of the ocean current in n, m/s, or None.

    Returns:
      13+2n arrays: the state derivative (nu_dot is the body-frame derivative).
    """
    n = (len(X) - 13) // 2
    bodies, joints = _unpack(cols, n)
    quat, qj = X[3:7], X[7:7 + n]
    nu, qd = X[7 + n:13 + n], X[13 + n:13 + 2 * n]
    qw, qx, qy, qz = quat
    with jax.named_scope("multibody_soa_kinematics"):
        # n_R_b of the (not necessarily unit) quaternion, the core's formula
        R0 = ((1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
              (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
              (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)))
        J = [(R, p, *(jnp.cos(t), jnp.sin(t))) for (R, p), t in zip(joints, qj)]
        v = [(nu[3], nu[4], nu[5], nu[0], nu[1], nu[2])]
        a = [(0.0,) * 6]
        e = [R0[2]]  # world down in body 0: third row of n_R_b
        cl = [None if current is None else _mtv3(R0, current)]
        for i in range(n):
            vi = _x_motion(J[i], v[-1])
            vi = (vi[0], vi[1], _add(vi[2], qd[i]), *vi[3:])
            ci = (_mul(vi[1], qd[i]), _neg(_mul(vi[0], qd[i])), 0.0,
                  _mul(vi[4], qd[i]), _neg(_mul(vi[3], qd[i])), 0.0)
            nxt = (vi, _add6(_x_motion(J[i], a[-1]), ci), _rot_vec(J[i], e[-1]),
                   None if current is None else _rot_vec(J[i], cl[-1]))
            vi, ai, ei, cli = nxt
            v.append(vi)
            a.append(ai)
            e.append(ei)
            cl.append(cli)
    with jax.named_scope("multibody_soa_rnea"):
        f = [_body_force(bodies[b], v[b], a[b], e[b], cl[b]) for b in range(n + 1)]
        tq = [None] * n
        for i in range(n, 0, -1):
            tq[i - 1] = f[i][2]
            f[i - 1] = _add6(f[i - 1], _xt_force(J[i - 1], f[i]))
        bias = (*f[0], *tq)  # angular first at the base
    with jax.named_scope("multibody_soa_crba"):
        Ic = [bodies[b]["I"] for b in range(n + 1)]
        for i in range(n, 0, -1):
            Ic[i - 1] = _add_sym(Ic[i - 1], _congruence(J[i - 1], Ic[i]))
        m = 6 + n
        H = [[None] * m for _ in range(m)]
        for r in range(6):
            for c in range(6):
                H[r][c] = Ic[0][r][c]
        for i in range(1, n + 1):
            F = tuple(Ic[i][k][2] for k in range(6))
            H[5 + i][5 + i] = F[2]
            for j in range(i - 1, 0, -1):
                F = _xt_force(J[j], F)
                H[5 + i][5 + j] = H[5 + j][5 + i] = F[2]
            F = _xt_force(J[0], F)
            for r in range(6):
                H[5 + i][r] = H[r][5 + i] = F[r]
    with jax.named_scope("multibody_soa_solve"):
        tau_i = (tau[3], tau[4], tau[5], tau[0], tau[1], tau[2], *tau[6:])
        acc = _cholesky_solve(H, [_sub(t, c) for t, c in zip(tau_i, bias)])
        u, vv, w = nu[0], nu[1], nu[2]
        p, q, r = nu[3], nu[4], nu[5]
        pos_d = _mv3(R0, (u, vv, w))
        quat_d = (-0.5 * (qx * p + qy * q + qz * r), 0.5 * (qw * p + qy * r - qz * q),
                  0.5 * (qw * q - qx * r + qz * p), 0.5 * (qw * r + qx * q - qy * p))
        out = (*pos_d, *quat_d, *qd, acc[3], acc[4], acc[5], acc[0], acc[1], acc[2], *acc[6:])
    like = X[0]
    return tuple(o if not _num(o) else jnp.zeros_like(like) + o for o in out)




def rk4_soa(cols, X, tau, dt, current=None, rolled: bool = True):
    """One rk4 step (input held), the quaternion renormalised: ``_dynamics.step(..., "rk4")``.

    ``rolled``: the four stages in a ``fori_loop`` (one copy of the vector field in the
    program: smaller kernels, faster compiles) or unrolled (four copies).
    """
    f = lambda s: derivative_soa(cols, s, tau, current)  # noqa: E731
    if rolled:
        def stage(i, carry):
            acc, k = carry
            fi = jnp.asarray(i).astype(X[0].dtype)
            lo, hi = jnp.minimum(fi, 1.0), jnp.maximum(fi - 2.0, 0.0)
            a_i = 0.5 * lo + 0.5 * hi  # 0, 1/2, 1/2, 1
            b_i = (1 / 6) + (1 / 6) * (lo - hi)  # 1/6, 1/3, 1/3, 1/6
            k = f(tuple(x + (a_i * dt) * kk for x, kk in zip(X, k)))
            return tuple(s + (b_i * dt) * kk for s, kk in zip(acc, k)), k

        x1, _ = jax.lax.fori_loop(0, 4, stage, (tuple(X), tuple(jnp.zeros_like(x) for x in X)))
    else:
        acc, k = tuple(X), None
        for a_i, b_i in zip(_RK4_A, _RK4_B):
            k = f(X if k is None else tuple(x + (a_i * dt) * kk for x, kk in zip(X, k)))
            acc = tuple(s + (b_i * dt) * kk for s, kk in zip(acc, k))
        x1 = acc
    qw, qx, qy, qz = x1[3:7]
    inv = jax.lax.rsqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return (*x1[:3], qw * inv, qx * inv, qy * inv, qz * inv, *x1[7:])


def split_columns(cols: tuple[Any, ...]) -> tuple[tuple[float | None, ...], list[Any]]:
    """(constants with None where a column is an array, the array columns in order)."""
    static = tuple(float(c) if _num(c) else None for c in cols)
    return static, [c for c in cols if not _num(c)]


def merge_columns(static: tuple[float | None, ...], arrays) -> tuple[Any, ...]:
    """Inverse of :func:`split_columns`."""
    it = iter(arrays)
    return tuple(next(it) if c is None else c for c in static)


def _cpu_options() -> dict[str, Any] | None:
    # On the CPU, XLA's elementwise fusion copies every shared producer into each consumer
    # fusion: the I-AUV's vector field went from 2.3k to 16.6k multiplies (sin/cos 7 ->
    # 555). With the "fusion" pass off the CPU compiles 5x faster and, at B = 1024, runs
    # 2.4x faster (each op one vectorised loop); at B >= 16384 it is ~2x slower (memory).
    # GPUs keep XLA's fusion (a kernel per op would be launch-bound).
    return {"xla_disable_hlo_passes": "fusion"} if jax.default_backend() == "cpu" else None


def _rollout_impl(model, static, arrays, x0, tau, dt, current, steps, rolled, remat):
    cols = model.columns() if static is None else merge_columns(static, arrays)
    T = to_soa(tau)
    Cur = None if current is None else to_soa(current)

    def body(X, _):
        return rk4_soa(cols, X, T, dt, Cur, rolled), None

    if remat:
        body = jax.checkpoint(body)
    X, _ = jax.lax.scan(body, to_soa(x0), None, length=steps)
    return from_soa(X)


_JITS: dict[Any, Any] = {}


def _rollout_jit(traced: bool = False):
    # compiler options are only allowed on a top-level jit: under an outer trace
    # (jit, grad of a jitted loss) the outer computation's options apply
    opts = None if traced else _cpu_options()
    key = tuple(sorted(opts.items())) if opts else None
    if key not in _JITS:
        _JITS[key] = jax.jit(_rollout_impl, static_argnames=("static", "steps", "rolled", "remat"),
                             compiler_options=opts)
    return _JITS[key]


def rollout_soa(model: MultibodySoA, x0: Array, tau: Array, dt: Array | float, steps: int,
                current: Array | None = None, *, rolled: bool = True, bake: bool = False,
                remat: bool = False) -> Array:
    """``steps`` rk4 steps of B I-AUVs, a generalised force held per vehicle; final states only.

    Jitted (on the CPU with XLA's fusion pass off: :func:`_cpu_options`); differentiable.

    Args:
      model: coefficients, shared or per vehicle (trailing (B,) axis on its fields).
      x0: (B, 13+2n) states [q, v] as ``_dynamics.derivative`` takes them.
      tau: (B, 6+n) body wrench (Fossen order) and joint torques, held.  dt: () s.
      current: (3,) or (B, 3) ocean current in n, m/s, or None.
      rolled: rk4 stages in a loop (see :func:`rk4_soa`).
      bake: shared coefficients become compile-time constants (structural zeros fold;
        a new model value recompiles). Needs a concrete model (close over it).
      remat: recompute each step in the backward pass (memory: one state per step).

    Returns:
      (B, 13+2n) states after ``steps`` steps; ``mb.rollout(...)[-1]`` of each vehicle.
    """
    n = model.n_joints
    x0 = jnp.asarray(x0)
    if x0.shape[-1] != 13 + 2 * n or jnp.shape(tau)[-1] != 6 + n:
        raise ValueError(f"x0 (..., {13 + 2 * n}) and tau (..., {6 + n}) expected, got {x0.shape}, {jnp.shape(tau)}")
    tau = jnp.asarray(tau, x0.dtype)
    current = None if current is None else jnp.asarray(current, x0.dtype)
    dt = jnp.asarray(dt, x0.dtype)
    if bake:
        static, arrays = split_columns(model.baked())
        model = None
    else:
        static, arrays = None, []
    traced = any(isinstance(v, jax.core.Tracer) for v in jax.tree.leaves((model, arrays, x0, tau, dt, current)))
    return _rollout_jit(traced)(model, static, arrays, x0, tau, dt, current, steps, rolled, remat)
