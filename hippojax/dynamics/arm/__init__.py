"""The I-AUV's 7-DOF arm (thesis §5.1.1): DH table 5.1, forward kinematics, Jacobian,
pseudo-inverse, null-space motion with manipulability, damped least squares, limits.
"""

from hippojax.dynamics.arm._kinematics import clamp_to_limits as clamp_to_limits
from hippojax.dynamics.arm._kinematics import dh_transform as dh_transform
from hippojax.dynamics.arm._kinematics import dls_inverse as dls_inverse
from hippojax.dynamics.arm._kinematics import forward_kinematics as forward_kinematics
from hippojax.dynamics.arm._kinematics import forward_kinematics_b as forward_kinematics_b
from hippojax.dynamics.arm._kinematics import jacobian as jacobian
from hippojax.dynamics.arm._kinematics import joint_frames as joint_frames
from hippojax.dynamics.arm._kinematics import limit_rates as limit_rates
from hippojax.dynamics.arm._kinematics import link_tree as link_tree
from hippojax.dynamics.arm._kinematics import manipulability as manipulability
from hippojax.dynamics.arm._kinematics import manipulability_gradient as manipulability_gradient
from hippojax.dynamics.arm._kinematics import null_space_projector as null_space_projector
from hippojax.dynamics.arm._kinematics import null_space_rates as null_space_rates
from hippojax.dynamics.arm._kinematics import pinv_right as pinv_right
from hippojax.dynamics.arm._params import DH_ALPHA as DH_ALPHA
from hippojax.dynamics.arm._params import DH_THETA_OFFSET as DH_THETA_OFFSET
from hippojax.dynamics.arm._params import WATER_DENSITY as WATER_DENSITY
from hippojax.dynamics.arm._params import ArmParams as ArmParams
