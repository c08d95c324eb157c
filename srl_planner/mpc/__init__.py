"""Receding-horizon force control on OSQP and the wearer's unplanned motion.

A linear time-varying MPC around the planned trajectory: the arm in contact, with the lines'
rigid inertia and damping, linearised with Pinocchio's derivatives at every knot
(:mod:`.linearise`, :mod:`.actuator`), the four clutch lags as states and the clutch force
commands as inputs with the allocation's limits written into the QP (:mod:`.qp`, :mod:`.problem`),
solved by OSQP set up once and updated in place (:mod:`.controller`). The controller
implements the coupled simulation's line-loop controller protocol (the QP's forces are the
clutch commands); :mod:`.coupled` runs it in :func:`srl_planner.simulation.run.simulate`.
:mod:`.disturbance` makes the unplanned pelvis motion it is tested against.
"""

import importlib

_LAZY = {
    "ArmWithLines": "actuator",
    "ContactModel": "options",
    "KnotLinearisation": "linearise",
    "ActuatorObserver": "actuator",
    "LineActuator": "actuator",
    "LineFidelity": "actuator",
    "LinearisedPlan": "linearise",
    "MpcController": "controller",
    "MpcModel": "controller",
    "MpcOptions": "options",
    "MpcReport": "report",
    "MpcSolve": "report",
    "MpcWeights": "options",
    "PelvisMotionSamples": "disturbance",
    "RandomPelvisMotion": "disturbance",
    "linearise_knot": "linearise",
}

__all__ = [
    "ActuatorObserver",
    "ArmWithLines",
    "ContactModel",
    "KnotLinearisation",
    "LineActuator",
    "LineFidelity",
    "LinearisedPlan",
    "MpcController",
    "MpcModel",
    "MpcOptions",
    "MpcReport",
    "MpcSolve",
    "MpcWeights",
    "PelvisMotionSamples",
    "RandomPelvisMotion",
    "linearise_knot",
]


def __getattr__(name: str):
    """The package's names, imported on first use (loading a task file imports only :mod:`.options`)."""
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
