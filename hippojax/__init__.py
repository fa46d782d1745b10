"""hippojax: differentiable, batched simulation of underwater vehicles and swarms in JAX.

Public surface (DESIGN.md, "Public contract")::

    import hippojax as hj
    p = hj.vehicles.feelhippo()
    x1 = hj.dynamics.step(p, x0, tau, dt)
"""

from hippojax import control as control
from hippojax import dynamics as dynamics
from hippojax import sim as sim
from hippojax import swarm as swarm
from hippojax import types as types
from hippojax import vehicles as vehicles

__version__ = "0.1.0"
