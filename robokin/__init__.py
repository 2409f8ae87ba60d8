"""robokin: describe a serial arm once in DH parameters, then solve and move it.

The kinematics here is pure SI (m, rad); it never sees servo ticks or ports (those live in ``drivers``).
"""

from robokin.arm import Arm, BatchIKResult, load_arm
from robokin.config import load_arm_spec, parse_arm_text
from robokin.errors import ConfigError, JointValueError, RobokinError, TargetError
from robokin.ik.result import IKOptions, IKResult, Solver
from robokin.spec import ArmSpec, BusSpec, Convention, JointSpec, JointType, ServoSpec
from robokin.transforms import pose_from_xyz_rpy, rpy_from_rotation

__version__ = "0.1.0"

__all__ = [
    "Arm", "ArmSpec", "BatchIKResult", "BusSpec", "ConfigError", "Convention", "IKOptions", "IKResult",
    "JointSpec", "JointType", "JointValueError", "RobokinError", "ServoSpec", "Solver", "TargetError",
    "load_arm", "load_arm_spec", "parse_arm_text", "pose_from_xyz_rpy",
    "rpy_from_rotation",
]
