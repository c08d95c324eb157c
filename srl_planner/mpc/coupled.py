"""The MPC inside the coupled 1.5 kHz simulation (:mod:`srl_planner.simulation`).

:func:`mpc_model_for` builds the MPC's model over the simulated contact segment with the
plant's own wall (stiffness, damping, friction: :meth:`ContactModel.from_wall`);
:func:`simulate_mpc` runs one :class:`~srl_planner.mpc.controller.MpcController` through
:func:`~srl_planner.simulation.run.simulate` (the same measurement, the same allocator every
tick as the other controllers; the clutch commands are the QP's forces,
:mod:`~srl_planner.mpc.controller`). :func:`add_unplanned_motion` puts the wearer's unplanned
pelvis motion (:class:`~srl_planner.mpc.disturbance.RandomPelvisMotion`) on top of the planned
mount motion in the environment rows: the plant's mount moves with it and the controllers
measure it; the plan (and the planner) knows only the planned sway.
"""

from __future__ import annotations

import numpy as np

from ..simulation.run import Run, simulate
from .actuator import LineActuator, LineFidelity
from .controller import MpcController, MpcModel
from .disturbance import PelvisMotionSamples, RandomPelvisMotion
from .options import ContactModel, MpcOptions
from .report import MpcReport

__all__ = ["mpc_model_for", "simulate_mpc", "add_unplanned_motion"]


def mpc_model_for(
    setup, trajectory, options: MpcOptions | None = None, fidelity: LineFidelity = LineFidelity.COMPLIANT
) -> MpcModel:
    """The MPC's model of ``trajectory`` over ``setup``'s contact segment, with ``setup.plant``'s wall and lines.

    ``setup``: a :class:`~srl_planner.wearer.tracking.TrackingSetup` (plant, reference, arm, params).
    The MPC predicts with the actuator the plant has: the Table 1 lines modelled as ``fidelity``
    (clutch lag; the line mode on ``k2`` or its rigid limit: :mod:`~srl_planner.mpc.actuator`),
    or lines that apply the command at once when the plant's are ideal
    (``PlantOptions(ideal_lines=True)``).
    """
    reference = setup.reference
    span = (float(reference.t_s[0]), float(reference.t_s[-1]))
    return MpcModel(
        setup.arm,
        trajectory,
        options,
        params=setup.params,
        contact=ContactModel.from_wall(setup.plant.contact),
        span_s=span,
        lines=LineActuator.from_params(setup.params, LineFidelity.IDEAL if setup.plant.ideal else fidelity),
    )


def simulate_mpc(setup, model: MpcModel, env: np.ndarray) -> tuple[Run, MpcReport]:
    """One run of a fresh :class:`MpcController` on ``setup``'s plant in ``env``; the run and the solver report."""
    controller = MpcController(model)
    run = simulate(setup.plant, controller, setup.reference, env)
    return run, controller.report()


def add_unplanned_motion(
    env: np.ndarray, reference, substeps: int, motion: RandomPelvisMotion
) -> tuple[np.ndarray, PelvisMotionSamples]:
    """``env`` (N, substeps, 9) with ``motion`` added to its mount columns (0-5), from the segment's start.

    The motion is sampled from ``reference.t_s[0]`` (it starts from zero offset there) over the
    segment; returns the new rows and the samples.
    """
    t0 = float(reference.t_s[0])
    h = reference.dt_s / substeps
    duration = float(reference.t_s[-1] - t0) + reference.dt_s
    samples = motion.sample(duration, t0_s=t0)
    t = reference.t_s[:, None] + h * np.arange(substeps)[None, :]
    out = np.array(env, dtype=float, copy=True)
    out[:, :, 0:6] += samples.rows(t)
    return out, samples
