"""Vehicle controllers: PID (5.26)-(5.29) with hydrostatic compensation and anti-windup,
4-DOF (FeelHippo: x y z yaw) and 6-DOF variants, thrust allocation with saturation;
the arm's CLIK (§5.1.3.2) with a quaternion orientation error.

Controllers are pure ``(params, obs, state) -> (cmd, state)`` on one vehicle; vmap them over
a swarm. May import hippojax.dynamics only.
"""

from hippojax.control._allocation import allocate as allocate
from hippojax.control._clik import ClikObs as ClikObs
from hippojax.control._clik import ClikParams as ClikParams
from hippojax.control._clik import ClikState as ClikState
from hippojax.control._clik import clik as clik
from hippojax.control._clik import clik_init as clik_init
from hippojax.control._clik import quat_from_rotation as quat_from_rotation
from hippojax.control._clik import quaternion_error as quaternion_error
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

__all__ = ["ALL_DOFS", "FEELHIPPO_DOFS", "ClikObs", "ClikParams", "ClikState", "ControllerParams", "PIDObs",
           "PIDParams", "PIDState", "allocate", "clik", "clik_init", "controller", "dof_mask", "pid", "pid_init",
           "quat_from_rotation", "quaternion_error"]
