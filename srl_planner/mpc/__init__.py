"""Receding-horizon force control on OSQP and the wearer's unplanned motion.

A linear time-varying MPC around the planned trajectory: the arm in contact linearised
with Pinocchio's derivatives at every knot (:mod:`.linearise`), the four cylinder forces
as inputs with the allocation's limits written into the QP (:mod:`.qp`, :mod:`.problem`),
solved by OSQP set up once and updated in place (:mod:`.controller`). The controller
implements the coupled simulation's ``ForceController`` protocol. :mod:`.disturbance`
makes the unplanned pelvis motion it is tested against.
"""

from .controller import MpcController, MpcModel, MpcReport, MpcSolve
from .disturbance import PelvisMotionSamples, RandomPelvisMotion
from .linearise import KnotLinearisation, LinearisedPlan, linearise_knot
from .options import ContactModel, MpcOptions, MpcWeights

__all__ = [
    "ContactModel",
    "KnotLinearisation",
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
