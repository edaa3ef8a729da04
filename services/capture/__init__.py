"""The manipulator-capture service: the pure algorithm (``controller``) and, beside it, the bus node.

``CaptureController.step`` turns the robot's pose and speeds and the object's forecast into an arm command and a
phase; ``ArmKinematics`` holds the arm's forward and inverse kinematics.
"""

from .arm_kinematics import ArmKinematics
from .controller import PHASES, ArmCommand, CaptureController, CaptureParams

__all__ = ["PHASES", "ArmCommand", "ArmKinematics", "CaptureController", "CaptureParams", "TargetForecast"]
