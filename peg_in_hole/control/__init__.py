"""Interaction control layer: PI force law, action interpolation, F/T sensing, IK, safety."""

from peg_in_hole.control.backend import ArmBackend, MujocoArm
from peg_in_hole.control.controller import ComplianceController, ControlConfig
from peg_in_hole.control.force import ForceControlConfig, PIForceController
from peg_in_hole.control.ik import ArmKinematics, IKResult, ResolvedRateIK
from peg_in_hole.control.safety import GuardConfig, LimitsConfig, SafetyMonitor
from peg_in_hole.control.sensing import ForceTorqueSensor, SensorConfig, latch_schedule
from peg_in_hole.control.steplog import StepLog

__all__ = [
    "ArmBackend",
    "ArmKinematics",
    "ComplianceController",
    "ControlConfig",
    "ForceControlConfig",
    "ForceTorqueSensor",
    "GuardConfig",
    "IKResult",
    "LimitsConfig",
    "MujocoArm",
    "PIForceController",
    "ResolvedRateIK",
    "SafetyMonitor",
    "SensorConfig",
    "StepLog",
    "latch_schedule",
]
