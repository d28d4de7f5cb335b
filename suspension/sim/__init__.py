"""The rover simulation: MJCF assets, terrain, scene building and the stepped sim."""

from suspension.sim.mjlog import configure_log
from suspension.sim.physics import PhysicsSettings
from suspension.sim.rover import RoverSim, SimulationError, StepResult
from suspension.sim.scene import build_model, build_spec
from suspension.sim.terrain import Face, StepTerrain

configure_log()  # before any model is built (importing these builds none): no MUJOCO_LOG.TXT in the working directory

__all__ = [
    "Face",
    "PhysicsSettings",
    "RoverSim",
    "SimulationError",
    "StepResult",
    "StepTerrain",
    "build_model",
    "build_spec",
]
