"""Joint-module actuator: PMSM under FOC current control, harmonic drive, friction."""

from cobot_uk.actuators.foc import FOCCurrentController
from cobot_uk.actuators.friction import (
    CoulombViscousFriction,
    FrictionModel,
    StribeckFriction,
    make_friction,
)
from cobot_uk.actuators.joint_module import ActuatorOutput, JointModuleActuator
from cobot_uk.actuators.params import (
    CurrentLoopParams,
    FrictionParams,
    JointModuleParams,
    MotorParams,
    ReducerParams,
    load_module,
    load_modules,
)
from cobot_uk.actuators.pmsm import PMSM

__all__ = [
    "PMSM",
    "ActuatorOutput",
    "CoulombViscousFriction",
    "CurrentLoopParams",
    "FOCCurrentController",
    "FrictionModel",
    "FrictionParams",
    "JointModuleActuator",
    "JointModuleParams",
    "MotorParams",
    "ReducerParams",
    "StribeckFriction",
    "load_module",
    "load_modules",
    "make_friction",
]
