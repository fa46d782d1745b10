"""Potential-field swarm control of chapters 6-7: potentials, planner, comms, scenarios, metrics.

May import hippojax.dynamics and hippojax.control only (scenarios build a sim.World lazily).
"""

from hippojax.swarm import comms as comms
from hippojax.swarm import metrics as metrics
from hippojax.swarm import planner as planner
from hippojax.swarm import potentials as potentials
from hippojax.swarm import scenarios as scenarios
from hippojax.swarm.comms import CommsParams as CommsParams
from hippojax.swarm.planner import Mission as Mission
from hippojax.swarm.potentials import SwarmParams as SwarmParams

__all__ = ["CommsParams", "Mission", "SwarmParams", "comms", "metrics", "planner", "potentials", "scenarios"]
