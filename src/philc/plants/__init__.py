"""Plants: the protocol and its implementations."""

from .base import Plant, RestResult, Trial
from .simulated import SimulatedPlant

__all__ = ["Plant", "Trial", "RestResult", "SimulatedPlant"]
