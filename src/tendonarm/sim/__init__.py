"""The compiled fixed-step simulator and its result object."""

from tendonarm.sim.online_estimate import OnlineEstimate
from tendonarm.sim.result import SimulationResult
from tendonarm.sim.simulator import initial_state, simulate, state_names

__all__ = ["OnlineEstimate", "SimulationResult", "initial_state", "simulate", "state_names"]
