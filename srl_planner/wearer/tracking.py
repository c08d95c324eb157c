"""Force tracking under the wearer's motion: the contact force the coupled arm delivers.

The contact segment of a planned trajectory is simulated at 1.5 kHz on the coupled arm
(:mod:`srl_planner.simulation`: both joints free, Pinocchio dynamics with the mount's
acceleration, four Table-1 lines with their clutch lags, the four-clutch allocation every tick,
a unilateral wall) under each controller, with the task's sway and, optionally, drilling.

**Gains.** Tuned on the arm, not scaled from the bench: the bench gains
(:func:`~srl_planner.actuation.pi_tuning.tune_pi` on the paper's one-DOF line with its
compliant load) are only the starting point (scaled by one factor into the 6 dB set when they
are outside it); ``kp`` and ``ki`` are then both free and minimise the arm's own objective on
the coupled linearisation of the arm in contact
(:func:`~srl_planner.simulation.linear.tune_arm_pi`: contact-force error after a step of the
normal-force demand, plus for the load-cell loop its sensitivity at the task's sway
frequency) subject to a gain margin of at least ``GAIN_MARGIN_DB`` (6 dB; closed-loop
eigenvalues, reported with python-control's ``stability_margins``). The bench's zero does not
transfer: on the arm the load-cell loop's plant (normal-force correction to load-cell force)
has a lightly damped peak near 25 Hz (gain 3.4 at 24.7 Hz on the panel task, the arm in
contact on its lines) with the clutch lag's phase on top, which bounds ``kp`` hard and leaves
room for ``ki`` (the tuned loop is nearly a pure integrator). The linearisation is taken at the first sample
of the measured window, its posture rounded to :data:`OPERATING_POINT_RAD` (:func:`operating_point`; the
torques enter only by their signs, which pick each joint's driving line). With the disk cache on (the default),
the bench and the arm gains (with their margins) are kept on disk (:mod:`.gain_cache`, keyed by the loops'
matrices at that point): a second plan of the same design and posture reads them instead of tuning again,
with the same numbers to the last digit, also where the plan itself moved by the solver's tolerance (another
horizon, a warm start: 1e-16 rad on the panel task with its hold 0.1 s shorter, which before the rounding
meant a new key and 3 s of tuning).

**Numbers** (:meth:`TrackingReport.to_json`), per controller, over the measured window (the
holds after ``SETTLE_S``, :mod:`~srl_planner.simulation.reference`): ``band_N`` = [below,
above] = min and max of force minus reference, ``rms_N``, ``min_force_N``; over the whole
contact: ``contact_lost_s`` (first time the force drops to zero after it first reached
``CONTACT_MADE_N`` while the plan pushes; ``null`` if never) and ``transient_band_N``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ..actuation.force_control import Controller, PIGains
from ..actuation.hydraulics import HydraulicChain
from ..actuation.line_model import LineModel
from ..core.controllers import ExtraController
from ..core.errors import InputError
from ..core.forked import fork_map
from ..core.params import SrlParams
from ..model.arm import Arm
from ..model.geometry import MountMotion
from ..simulation.contact import DrillingVibration, WallContact
from ..simulation.controllers import ForceController, LoadCellPI, OpenLoop, PressurePI
from ..simulation.linear import ArmLoops, LoopMargins, tune_arm_pi
from ..simulation.plant import CoupledArm, PlantOptions
from ..simulation.reference import SETTLE_S, ContactReference, environment
from ..simulation.run import CONTACT_MADE_N, Run, simulate
from . import gain_cache
from .bench_gains import bench_gains, gains_json, gains_of

__all__ = [
    "GAIN_MARGIN_DB",
    "CONTACT_MADE_N",
    "ControllerResult",
    "TrackingReport",
    "TrackingSetup",
    "arm_gains",
    "operating_point",
    "tracking_report",
    "DrillingVibration",
]

GAIN_MARGIN_DB = 6.0  # [dB] least gain margin of a loop on the arm (as on the bench)
# The loops' posture on a grid far coarser than the solver's tolerance (a re-solve moves the plan by ~1e-7
# relative at most) and far finer than the posture moves during a hold (the sway: ~1e-2 rad).
OPERATING_POINT_RAD = 1e-6  # [rad]
_RUN_ARRAYS = tuple(f.name for f in fields(Run) if f.name not in ("controller", "reference", "diverged"))


def arm_gains(
    loops: ArmLoops, params: SrlParams, *, sway_Hz: float | None = None
) -> dict[Controller, tuple[PIGains, PIGains, LoopMargins, str]]:
    """PI gains tuned on the arm, from the bench gains (module docstring, **Gains**).

    Returns per PI controller ``(bench gains, arm gains, arm margins, how)``. Kept on disk by
    :mod:`.gain_cache` (keyed by the bench line and the arm loops' matrices) unless the disk cache is off.
    """
    bench = LineModel.from_params(params)
    parts = ("arm", GAIN_MARGIN_DB, None if sway_Hz is None else float(sway_Hz), repr(bench), loops.digest())
    return gain_cache.cached(parts, lambda: _tuned_json(loops, bench, sway_Hz), _tuned_of)


def operating_point(q: np.ndarray) -> np.ndarray:
    """The arm loops' posture: ``q`` [rad] on the grid of :data:`OPERATING_POINT_RAD` (module docstring).

    ``+ 0.0`` turns a rounded negative zero into zero, so the loops' matrices (the gains' key) do not depend
    on its sign.
    """
    return np.round(np.asarray(q, dtype=float) / OPERATING_POINT_RAD) * OPERATING_POINT_RAD + 0.0


def _tuned_json(loops: ArmLoops, bench: LineModel, sway_Hz: float | None) -> dict:
    """:func:`arm_gains` computed, as JSON-ready values; the two loops tuned side by side (:func:`fork_map`)."""
    target = 10.0 ** (GAIN_MARGIN_DB / 20.0)
    for controller in (Controller.FORCE_PI, Controller.PRESSURE_PI):
        bench_gains(bench, controller)  # tuned here (or read) once, inherited by the forked tuning

    def one(spec) -> tuple[str, dict]:
        controller, loop, margins_of = spec
        base = bench_gains(bench, controller)
        factor = loops.max_gain_factor(loop, base)  # the bench gains' margins: only their gain limit is used
        start = base if factor >= target else base.scaled(0.999 * factor / target)
        tuned = tune_arm_pi(loops, loop, start, gain_margin_factor=target, sway_Hz=sway_Hz if loop == "force" else None)
        margins = margins_of(tuned.gains)
        how = (
            f"kp, ki tuned on the arm's linearisation from the bench gains (x {start.kp / base.kp:.3f} to start): "
            f"step{' + sway sensitivity' if loop == 'force' and sway_Hz else ''} objective "
            f"{tuned.start_cost:.4g} -> {tuned.cost:.4g}, gain margin >= {GAIN_MARGIN_DB:g} dB"
        )
        return controller.value, {
            "bench": gains_json(base),
            "gains": gains_json(tuned.gains),
            "margins": [
                margins.gain_margin_dB,
                margins.phase_margin_deg,
                margins.crossover_Hz,
                margins.max_gain_factor,
            ],
            "how": how,
        }

    specs = (
        (Controller.FORCE_PI, "force", loops.force_margins),
        (Controller.PRESSURE_PI, "pressure", loops.pressure_margins),
    )
    return dict(fork_map(one, specs))


def _tuned_of(value: dict) -> dict[Controller, tuple[PIGains, PIGains, LoopMargins, str]]:
    out = {}
    for controller in (Controller.FORCE_PI, Controller.PRESSURE_PI):
        v = value[controller.value]
        margins = LoopMargins(*(float(x) for x in v["margins"]))
        out[controller] = (gains_of(v["bench"]), gains_of(v["gains"]), margins, str(v["how"]))
    return out


@dataclass(frozen=True)
class ControllerResult:
    """One controller's run and its figures."""

    name: str
    run: Run
    gains: PIGains | None
    bench_gains: PIGains | None
    margins: LoopMargins | None
    tuning: str
    extra: dict | None = None  # further figures of this controller (the MPC's solver report)

    def to_json(self) -> dict:
        """Figures of the measured window (module docstring)."""
        r = self.run
        lo, hi = r.band_N()
        every = np.isfinite(r.force_N)
        tlo, thi = r.band_N(every)
        rms = r.rms_N()

        def gains(g: PIGains | None) -> dict | None:
            return None if g is None else {"kp": g.kp, "ki_per_s": g.ki_per_s}

        def finite(x: float | None) -> float | None:  # a diverged run's figures: null, never NaN in the JSON
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "band_N": [finite(lo), finite(hi)],
            "rms_N": finite(rms),
            "min_force_N": finite(r.min_force_N()),
            "contact_lost_s": r.contact_lost_s,
            "transient_band_N": [finite(tlo), finite(thi)],
            "stable": bool(r.stable),
            "diverged": bool(r.diverged),
            "gains": gains(self.gains),
            "bench_gains": gains(self.bench_gains),
            "tuning": self.tuning,
            "margins": None if self.margins is None else self.margins.to_json(),
            **(self.extra or {}),
        }


@dataclass(frozen=True)
class TrackingReport:
    """Tracking under each controller, with the disturbances and the contact that were applied."""

    results: tuple[ControllerResult, ...]
    drilling: DrillingVibration | None
    contact: WallContact
    selected: Controller | ExtraController | None = None
    unplanned_motion: dict | None = None  # the wearer's unplanned motion applied, if any

    def result(self, controller: Controller | ExtraController | str) -> ControllerResult:
        """The result of one controller."""
        name = _controller(controller).value
        for r in self.results:
            if r.name == name:
                return r
        raise InputError(f"controller {name} was not simulated; have {[r.name for r in self.results]}")

    def to_json(self) -> dict:
        """JSON-ready dict for ``"tracking": {...}``."""
        ref = self.results[0].run.reference
        if np.any(ref.window):  # the figures' samples (Run._mask): the window, else the holds, else the whole run
            window, rule = ref.t_s[ref.window], f"hold phases from {SETTLE_S:g} s after each hold begins"
        elif np.any(ref.hold):
            window, rule = ref.t_s[ref.hold], f"the hold phases, whole (each shorter than {SETTLE_S:g} s)"
        else:
            window, rule = ref.t_s, "the whole run (no hold phase)"
        return {
            "model": "coupled",
            "selected": None if self.selected is None else self.selected.value,
            "drilling": None if self.drilling is None else self.drilling.to_json(),
            "contact": self.contact.to_json(),
            "unplanned_motion": self.unplanned_motion,
            "window": {
                "rule": rule,
                "start_s": float(window[0]),
                "end_s": float(window[-1]),
            },
            "controllers": {r.name: r.to_json() for r in self.results},
        }


def _controller(name: Controller | ExtraController | str) -> Controller | ExtraController:
    return ExtraController.MPC if str(name) == ExtraController.MPC.value else Controller(name)


@dataclass
class TrackingSetup:
    """What the runs of one trajectory share: plant (with its cached step matrices), reference, loops, gains."""

    arm: Arm
    params: SrlParams
    plant: CoupledArm
    reference: ContactReference
    loops: ArmLoops
    gains: dict

    @classmethod
    def build(
        cls,
        arm: Arm,
        trajectory,
        *,
        params: SrlParams | None = None,
        contact: WallContact | None = None,
        mount_motion: MountMotion | None = None,
        options: PlantOptions | None = None,
    ) -> TrackingSetup:
        """Plant and reference for ``trajectory`` (the wall where the plan touches it)."""
        params = params or arm.params
        dt = 1.0 / params.line.controller_rate_Hz
        reference = ContactReference.from_trajectory(trajectory, dt)
        t0 = float(reference.t_s[0])
        # the wall: where the planned pad is at the start, in the world (mount offset added back)
        pos = arm.forward_kinematics(reference.q[0])
        offset = (
            mount_motion.position(t0)[0]
            if mount_motion is not None
            else float(np.interp(t0, trajectory.t, np.asarray(trajectory.mount_offset)[:, 0]))
        )
        plant = CoupledArm(arm, params=params, contact=contact, wall_forward_m=float(pos[0] + offset), options=options)
        k = int(np.flatnonzero(reference.window)[0]) if np.any(reference.window) else len(reference) - 1
        loops = ArmLoops(plant, operating_point(reference.q[k]), reference.tau_Nm[k])
        sway_Hz = mount_motion.frequency_Hz if mount_motion is not None else None
        return cls(arm, params, plant, reference, loops, arm_gains(loops, params, sway_Hz=sway_Hz))

    def controller(self, controller: Controller | str) -> ForceController:
        """A fresh controller with the arm's gains."""
        c = Controller(controller)
        if c is Controller.OPEN_LOOP:
            return OpenLoop(self.reference)
        gains = self.gains[c][1]
        if c is Controller.FORCE_PI:
            return LoadCellPI(self.reference, self.arm, gains)
        chain = HydraulicChain.from_params(self.params)
        return PressurePI(self.reference, gains, chain.slave_area_m2, chain.force_max_clutch_N)

    def run(self, controller, env: np.ndarray) -> Run:
        """Simulate one controller (instance or name) in the environment ``env``."""
        c = controller if hasattr(controller, "joint_torque_demand") else self.controller(controller)
        return simulate(self.plant, c, self.reference, env)

    def runs(self, controllers, env: np.ndarray) -> list[Run]:
        """:meth:`run` of each controller, side by side in forked processes (:func:`~srl_planner.core.forked.fork_map`).

        The same runs to the last bit as one after the other; a child sends its run back
        without the reference (this setup's, put back here).
        """

        def detached(controller) -> Run:
            return replace(self.run(controller, env), reference=None)

        out = []
        for run in fork_map(detached, controllers):
            for name in _RUN_ARRAYS:
                getattr(run, name).setflags(write=False)
            out.append(replace(run, reference=self.reference))
        return out

    def environment(self, *, mount_motion=None, trajectory=None, drilling=None, sway: bool = True) -> np.ndarray:
        """Environment rows for this plant's sub-steps."""
        return environment(
            self.reference,
            self.plant.options.substeps,
            mount_motion=mount_motion,
            trajectory=trajectory,
            drilling=drilling,
            sway=sway,
        )


def tracking_report(
    arm: Arm,
    trajectory,
    *,
    params: SrlParams | None = None,
    drilling: DrillingVibration | None = None,
    controllers: tuple[Controller, ...] = tuple(Controller),
    selected: Controller | str | None = None,
    mount_motion: MountMotion | None = None,
    contact: WallContact | None = None,
    friction: float = 0.5,
    sway: bool = True,
    mpc=None,
    unplanned_motion=None,
) -> TrackingReport:
    """Simulate the contact of ``trajectory`` under each controller on the coupled arm (module docstring).

    Args:
        arm: the arm.
        params: the design (default ``arm.params``).
        trajectory: a planned trajectory with a contact phase.
        drilling: the drilling vibration during holds, or ``None``.
        controllers: which controllers to run.
        selected: the task's controller (reported).
        mount_motion: the task's sway; ``None``: the trajectory's mount samples.
        contact: the wall (default: the paper's compliant load as the panel, with ``friction``).
        friction: the pad's Coulomb coefficient on the panel (the task's ``contact.friction``).
        sway: apply the mount motion.
        mpc: :class:`~srl_planner.mpc.MpcOptions`: also simulate the receding-horizon MPC
            (``controllers.mpc``, with its solver report), or ``None``.
        unplanned_motion: :class:`~srl_planner.mpc.RandomPelvisMotion` added to the mount's
            motion for every controller (the plan knows only the sway), or ``None``.

    Raises:
        InputError: no contact phase in ``trajectory``.

    """
    params = params or arm.params
    if contact is None:
        if not (math.isfinite(friction) and friction >= 0.0):
            raise InputError(f"friction = {friction!r} must be finite and >= 0")
        contact = WallContact.from_params(params, friction=friction)
    setup = TrackingSetup.build(arm, trajectory, params=params, contact=contact, mount_motion=mount_motion)
    env = setup.environment(mount_motion=mount_motion, trajectory=trajectory, drilling=drilling, sway=sway)
    unplanned = None
    if unplanned_motion is not None:
        from ..mpc.coupled import add_unplanned_motion

        env, _ = add_unplanned_motion(env, setup.reference, setup.plant.options.substeps, unplanned_motion)
        unplanned = {
            "rms_m": list(unplanned_motion.rms_m),
            "band_Hz": list(unplanned_motion.band_Hz),
            "seed": unplanned_motion.seed,
            "source": "assumption: band-limited random pelvis motion on top of the planned sway (srl_planner.mpc)",
        }
    controllers = tuple(Controller(c) for c in controllers)
    results = []
    for c, run in zip(controllers, setup.runs(controllers, env), strict=True):
        tuned = setup.gains.get(c)
        results.append(
            ControllerResult(
                name=c.value,
                run=run,
                gains=None if tuned is None else tuned[1],
                bench_gains=None if tuned is None else tuned[0],
                margins=None if tuned is None else tuned[2],
                tuning="planned torques through the allocation" if tuned is None else tuned[3],
            )
        )
    if mpc is not None:
        from ..mpc.coupled import mpc_model_for, simulate_mpc

        run, solver = simulate_mpc(setup, mpc_model_for(setup, trajectory, mpc), env)
        o = mpc
        tuning = f"receding horizon {o.horizon_s:g} s, {o.knots} knots, re-solved at {o.rate_Hz:g} Hz (OSQP)"
        results.append(ControllerResult("mpc", run, None, None, None, tuning, extra=solver.to_json()))
    return TrackingReport(
        results=tuple(results),
        drilling=drilling,
        contact=contact,
        selected=None if selected is None else _controller(selected),
        unplanned_motion=unplanned,
    )
