"""Thrust allocation with saturation for a controller's wrench (1.31)-(1.32)."""

from __future__ import annotations

from hippojax.dynamics import ThrusterParams
from hippojax.dynamics import thrusters as _thr
from hippojax.types import Array

from ._pid import dof_mask

__all__ = ["allocate"]


def allocate(tp: ThrusterParams, tau: Array, dofs: tuple[int, ...] = (0, 1, 2, 3, 4, 5)) -> Array:
    """Thrusts (n,) N within limits that best produce tau (6,) on the DOFs ``dofs``.

    Uses :func:`hippojax.dynamics.thrusters.allocate` (least squares, saturated thrusters
    frozen and the rest re-solved) with the uncontrolled DOFs weighted out.
    """
    return _thr.allocate(tp, tau, weights=dof_mask(dofs, tau.dtype))
