"""Vehicle controllers: PID (5.26)-(5.29) with hydrostatic compensation and anti-windup,
4-DOF (FeelHippo: x y z yaw) and 6-DOF variants, thrust allocation with saturation.

Controllers are pure ``(params, obs, state) -> (cmd, state)`` on one vehicle; vmap them over
a swarm. May import hippojax.dynamics only.
"""

from hippojax.control._allocation import allocate as allocate
from hippojax.control._pid import ALL_DOFS as ALL_DOFS
from hippojax.control._pid import FEELHIPPO_DOFS as FEELHIPPO_DOFS
from hippojax.control._pid import ControllerParams as ControllerParams
from hippojax.control._pid import PIDObs as PIDObs
from hippojax.control._pid import PIDParams as PIDParams
from hippojax.control._pid import PIDState as PIDState
from hippojax.control._pid import controller as controller
from hippojax.control._pid import dof_mask as dof_mask
from hippojax.control._pid import pid as pid
from hippojax.control._pid import pid_init as pid_init

__all__ = ["ALL_DOFS", "FEELHIPPO_DOFS", "ControllerParams", "PIDObs", "PIDParams", "PIDState", "allocate",
           "controller", "dof_mask", "pid", "pid_init"]
