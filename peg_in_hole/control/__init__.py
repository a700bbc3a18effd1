"""Interaction control layer: PI force law, action interpolation, F/T sensing, IK, safety."""

from peg_in_hole.control.controller import ComplianceController, ControlConfig, StepLog
from peg_in_hole.control.force import ForceControlConfig, PIForceController
from peg_in_hole.control.ik import ArmKinematics, IKResult, ResolvedRateIK
from peg_in_hole.control.sensing import ForceTorqueSensor, SensorConfig, latch_schedule

__all__ = [
    "ArmKinematics",
    "ComplianceController",
    "ControlConfig",
    "ForceControlConfig",
    "ForceTorqueSensor",
    "IKResult",
    "PIForceController",
    "ResolvedRateIK",
    "SensorConfig",
    "StepLog",
    "latch_schedule",
]
