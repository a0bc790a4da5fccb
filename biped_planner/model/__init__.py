"""The five-link biped model, defined once: parameters, dynamics, impact map, URDFs."""
from .params import ACTUATED_JOINTS, CHAIN_JOINTS, ParamsError, RobotParams, load_params
from .dynamics import ABS_FROM_REL, REL_FROM_ABS, RELABEL, BipedModel, ImpactResult, default_model

__all__ = ["ACTUATED_JOINTS", "CHAIN_JOINTS", "ParamsError", "RobotParams", "load_params",
           "ABS_FROM_REL", "REL_FROM_ABS", "RELABEL", "BipedModel", "ImpactResult", "default_model"]
