"""Plants: the protocol and its implementations."""

from .base import Plant, RestResult, Trial
from .callback import CallbackPlant
from .delay import DelayedPlant
from .noise import NoisyPlant
from .realtime import DeviceError, RealtimeDevice
from .simulated import SimulatedPlant


def __getattr__(name: str):  # noqa: ANN202 - MuJoCo is optional: import it on first use
    if name == "MujocoPlant":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant
    if name in ("paper_arm_mjcf", "planar_arm_mjcf"):
        from . import mjcf

        return getattr(mjcf, name)
    if name == "MujocoStandIn":
        from .standin import MujocoStandIn

        return MujocoStandIn
    if name == "MujocoModel":
        from .mujoco_model import MujocoModel

        return MujocoModel
    raise AttributeError(f"module 'philc.plants' has no attribute {name!r}")


__all__ = [
    "Plant",
    "Trial",
    "RestResult",
    "SimulatedPlant",
    "CallbackPlant",
    "NoisyPlant",
    "DelayedPlant",
    "RealtimeDevice",
    "DeviceError",
    "MujocoStandIn",
    "MujocoPlant",
    "MujocoModel",
    "paper_arm_mjcf",
    "planar_arm_mjcf",
]
