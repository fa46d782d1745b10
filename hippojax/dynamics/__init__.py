"""Single-vehicle Fossen 6-DOF dynamics: pure functions of (params, state, input).

Imports nothing else of hippojax (DESIGN.md: one direction of imports). Write for one
vehicle, then ``jax.vmap`` over vehicles and scenarios.
"""

from hippojax.dynamics import _smallmat as smallmat  # noqa: F401  (public sub-namespace)
from hippojax.dynamics import _thrusters as thrusters  # noqa: F401  (public sub-namespace)
from hippojax.dynamics import arm as arm
from hippojax.dynamics import multibody as multibody
from hippojax.dynamics._integrators import METHODS as METHODS
from hippojax.dynamics._integrators import integrate as integrate
from hippojax.dynamics._kinematics import eta_dot as eta_dot
from hippojax.dynamics._kinematics import euler_from_quat as euler_from_quat
from hippojax.dynamics._kinematics import euler_rate_matrix as euler_rate_matrix
from hippojax.dynamics._kinematics import jacobian as jacobian
from hippojax.dynamics._kinematics import quat_derivative as quat_derivative
from hippojax.dynamics._kinematics import quat_from_euler as quat_from_euler
from hippojax.dynamics._kinematics import quat_multiply as quat_multiply
from hippojax.dynamics._kinematics import quat_normalize as quat_normalize
from hippojax.dynamics._kinematics import rotation_matrix as rotation_matrix
from hippojax.dynamics._kinematics import rotation_matrix_from_quat as rotation_matrix_from_quat
from hippojax.dynamics._kinematics import skew as skew
from hippojax.dynamics._params import ThrusterParams as ThrusterParams
from hippojax.dynamics._params import VehicleParams as VehicleParams
from hippojax.dynamics._params import allocation_matrix as allocation_matrix
from hippojax.dynamics._params import rigid_body_mass_matrix as rigid_body_mass_matrix
from hippojax.dynamics._step import NonFiniteError as NonFiniteError
from hippojax.dynamics._step import check_finite as check_finite
from hippojax.dynamics._step import derivative_quat as derivative_quat
from hippojax.dynamics._step import rollout as rollout
from hippojax.dynamics._step import rollout_quat as rollout_quat
from hippojax.dynamics._step import step as step
from hippojax.dynamics._step import step_quat as step_quat
from hippojax.dynamics._vehicle import accel as accel
from hippojax.dynamics._vehicle import accel_R as accel_R
from hippojax.dynamics._vehicle import coriolis as coriolis
from hippojax.dynamics._vehicle import coriolis_from_mass as coriolis_from_mass
from hippojax.dynamics._vehicle import current_velocity as current_velocity
from hippojax.dynamics._vehicle import damping as damping
from hippojax.dynamics._vehicle import derivative as derivative
from hippojax.dynamics._vehicle import mass_matrix as mass_matrix
from hippojax.dynamics._vehicle import restoring as restoring
from hippojax.dynamics._vehicle import restoring_R as restoring_R
