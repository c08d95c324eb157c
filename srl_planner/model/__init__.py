"""Physical models: the 2-DOF arm (Pinocchio) and the wearer carrying it (human + arm)."""

from .arm import JOINT_NAMES, Arm, IKSolution, PlanarChain
from .urdf import build_urdf

__all__ = ["Arm", "IKSolution", "PlanarChain", "JOINT_NAMES", "build_urdf"]
