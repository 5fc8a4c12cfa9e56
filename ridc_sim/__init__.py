"""ridc_sim: the simulated manipulator (true dynamics, friction, disturbance, actuator limits).

The modules here import only numpy; the ROS node lives in :mod:`ridc_control.nodes.plant_node`.
"""
from .arm import ArmModel, ModelParameterError, TwoLinkArm, TwoLinkParams
from .friction import Friction, PayloadDisturbance, coulomb_step
from .plant import INTEGRATORS, Plant, PlantDivergedError

__all__ = ["ArmModel", "ModelParameterError", "TwoLinkArm", "TwoLinkParams", "Friction",
           "PayloadDisturbance", "coulomb_step", "INTEGRATORS", "Plant", "PlantDivergedError"]
