"""Physical models: the 2-DOF arm (Pinocchio), its statics, dynamics and geometry, and the wearer.

* :mod:`.arm`: :class:`~.arm.Arm`, the Pinocchio model with kinematics and statics.
* :mod:`.statics`: the planar chain's closed-form statics (numpy and CasADi from one definition).
* :mod:`.dynamics`: inverse dynamics with the wall force and mount acceleration; the mount wrench.
* :mod:`.geometry`: task -> arm plane, and the mount's sway.
* :mod:`.urdf`, :mod:`.wearer`: the generated URDF and the human carrying the arm.
"""

_LAZY = {
    "Arm": "arm",
    "IKSolution": "arm",
    "JOINT_NAMES": "arm",
    "PlanarChain": "statics",
    "build_urdf": "urdf",
}

__all__ = ["Arm", "IKSolution", "PlanarChain", "JOINT_NAMES", "build_urdf"]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
