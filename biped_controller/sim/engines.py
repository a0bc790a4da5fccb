"""The plant's engines by name (``PlantConfig.engine``): one factory for the closed loop, the
plant node and the benchmarks."""
from __future__ import annotations

from biped_planner.model.params import RobotParams

from .config import ENGINES, PlantConfig
from .protocol import PlantEngine

__all__ = ["make_plant", "ENGINES"]


def make_plant(config: PlantConfig | None = None,
               params: RobotParams | None = None) -> PlantEngine:
    """The plant of ``config.engine`` (``exact``: :class:`~.exact_engine.ExactPlant`;
    ``mujoco``: :class:`~.mujoco_engine.MujocoPlant`, importing MuJoCo only then) for robot
    ``params`` (default: ``config.robot``)."""
    config = config if config is not None else PlantConfig()
    if config.engine == "mujoco":
        from .mujoco_engine import MujocoPlant
        return MujocoPlant(config, params)
    from .exact_engine import ExactPlant
    return ExactPlant(config, params)
