"""Vehicle + arm multibody dynamics with per-body hydrodynamics (thesis §5.1.2), and
closed chains of several I-AUVs holding one object (§7.3, DAE (5.15)).
"""

from hippojax.dynamics.multibody import _closed as closed  # noqa: F401  (the closed-chain namespace)
from hippojax.dynamics.multibody._clik import ClikGains as ClikGains
from hippojax.dynamics.multibody._clik import clik_rates as clik_rates
from hippojax.dynamics.multibody._clik import clik_step as clik_step
from hippojax.dynamics.multibody._clik import floating_joint_torques as floating_joint_torques
from hippojax.dynamics.multibody._clik import orientation_error as orientation_error
from hippojax.dynamics.multibody._closed import ClosedChain as ClosedChain
from hippojax.dynamics.multibody._dynamics import bias_forces as bias_forces
from hippojax.dynamics.multibody._dynamics import body_poses as body_poses
from hippojax.dynamics.multibody._dynamics import body_transforms as body_transforms
from hippojax.dynamics.multibody._dynamics import derivative as derivative
from hippojax.dynamics.multibody._dynamics import end_effector_jacobian as end_effector_jacobian
from hippojax.dynamics.multibody._dynamics import end_effector_pose as end_effector_pose
from hippojax.dynamics.multibody._dynamics import end_effector_twist as end_effector_twist
from hippojax.dynamics.multibody._dynamics import forward_dynamics as forward_dynamics
from hippojax.dynamics.multibody._dynamics import inverse_dynamics as inverse_dynamics
from hippojax.dynamics.multibody._dynamics import kinetic_energy as kinetic_energy
from hippojax.dynamics.multibody._dynamics import mass_matrix as mass_matrix
from hippojax.dynamics.multibody._dynamics import qdot as qdot
from hippojax.dynamics.multibody._dynamics import rollout as rollout
from hippojax.dynamics.multibody._dynamics import step as step
from hippojax.dynamics.multibody._pallas import rollout_pallas as rollout_pallas
from hippojax.dynamics.multibody._params import LinkDrag as LinkDrag
from hippojax.dynamics.multibody._params import MultibodyParams as MultibodyParams
from hippojax.dynamics.multibody._params import cylinder_drag as cylinder_drag
from hippojax.dynamics.multibody._params import strip_added_mass as strip_added_mass
from hippojax.dynamics.multibody._soa import MultibodySoA as MultibodySoA
from hippojax.dynamics.multibody._soa import derivative_soa as derivative_soa
from hippojax.dynamics.multibody._soa import from_soa as from_soa
from hippojax.dynamics.multibody._soa import rk4_soa as rk4_soa
from hippojax.dynamics.multibody._soa import rollout_soa as rollout_soa
from hippojax.dynamics.multibody._soa import to_soa as to_soa
