"""The five-link biped model, defined once: parameters, dynamics, impact map, URDFs."""
from .dynamics import ABS_FROM_REL, REL_FROM_ABS, RELABEL, BipedModel, ImpactResult, default_model
from .joints import ACTUATED_JOINTS, CHAIN_JOINTS
from .params import ParamsError, RobotParams, load_params

__all__ = ["ACTUATED_JOINTS", "CHAIN_JOINTS", "ParamsError", "RobotParams", "load_params",
           "ABS_FROM_REL", "REL_FROM_ABS", "RELABEL", "BipedModel", "ImpactResult", "default_model"]
