"""Options of the receding-horizon controller and the contact it assumes.

Every number carries its unit and provenance. The horizon and rate follow the
issue's range (0.1-0.3 s, 10-30 knots); the weights are tuning choices (stated
as such), expressed per squared physical unit so they read as "how many N² of
force error one mm² of tangential drift is worth".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.errors import InputError, ParameterError
from ..core.params import SrlParams

__all__ = [
    "MpcOptions", "MpcWeights", "ContactModel", "HORIZON_RANGE_S", "KNOTS_RANGE", "RATE_RANGE_HZ", "CONTROL_TICK_S",
    "most_knots",
]  # fmt: skip

HORIZON_RANGE_S = (0.02, 1.0)  # [s] accepted horizon
KNOTS_RANGE = (2, 60)  # accepted number of knots
RATE_RANGE_HZ = (1.0, 1500.0)  # [Hz] re-solve rate, at most the 1.5 kHz loop
CONTROL_TICK_S = 1.0 / 1500.0  # [s] the paper's 1.5 kHz loop: the knots are never closer than one tick


def most_knots(horizon_s: float) -> int:
    """The most knots ``horizon_s`` [s] takes, its knots at least a control tick apart (:data:`CONTROL_TICK_S`)."""
    return max(KNOTS_RANGE[0], min(KNOTS_RANGE[1], int(math.floor(horizon_s / CONTROL_TICK_S * (1.0 + 1e-12)))))


def _check(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False) -> float:
    value = float(value)
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        allowed = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise InputError(f"mpc.{name} = {value!r} is outside the allowed range {allowed}")
    return value


@dataclass(frozen=True)
class MpcWeights:
    """Quadratic weights of the MPC cost (tuning, not physics).

    Attributes:
        force_per_N2: contact normal force minus its reference [1/N²].
        tangential_position_per_m2: end effector off its contact point along the wall [1/m²].
        tangential_force_per_N2: tangential force minus the plan's [1/N²].
        velocity_per_rad_s2: joint velocity minus the plan's [s²/rad²].
        angle_per_rad2: joint angle minus the plan's [1/rad²] (keeps the free arm near its plan).
        input_change_per_N2: change of each cylinder force from one knot to the next (and from
            the force now) [1/N²]: smooth inputs.
        input_per_N2: cylinder force minus its planned allocation [1/N²].
        cone_slack_per_N: linear weight on leaving the friction cone [1/N] (exact penalty).
        cone_slack_per_N2: quadratic weight on leaving the friction cone [1/N²].
        terminal_factor: multiplier of the state weights at the last knot.
    """

    force_per_N2: float = 10.0
    tangential_position_per_m2: float = 1e2
    tangential_force_per_N2: float = 1e-3
    velocity_per_rad_s2: float = 1e-2
    angle_per_rad2: float = 100.0
    input_change_per_N2: float = 1e-4
    input_per_N2: float = 1e-6
    cone_slack_per_N: float = 10.0
    cone_slack_per_N2: float = 10.0
    terminal_factor: float = 5.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            _check(f"weights.{name}", getattr(self, name), 0.0, 1e12)


@dataclass(frozen=True)
class MpcOptions:
    """Horizon, rate and solver settings of :class:`~srl_planner.mpc.controller.MpcController`.

    Attributes:
        horizon_s: prediction horizon [s], in ``HORIZON_RANGE_S``.
        knots: number of knots (intervals) over the horizon, in ``KNOTS_RANGE``.
        rate_Hz: re-solve rate [Hz] inside the 1.5 kHz loop; between solves the first input
            is held (the model's zero-order hold). At most the loop rate.
        weights: cost weights.
        max_iter: OSQP iteration cap; a solve that reaches it falls back to the previous plan.
        eps_abs, eps_rel: OSQP tolerances.
        force_bias_time_constant_s: time constant [s] of the low-pass estimate of the measured
            minus the modelled contact force (offset-free tracking of a contact the model gets
            slightly wrong); 0 disables it.
        predict_acceleration: extrapolate the measured unplanned mount motion with its
            acceleration over the horizon (``False``: constant velocity).
        acceleration_memory_s: with ``predict_acceleration``, the time constant [s] over which
            the predicted acceleration fades (``dma exp(-t / memory)``; ``inf``: held constant).
            Tuning: 40 ms, of 20, 40, 80 ms and held, gave the narrowest band on the Table 1
            lines (the MPC acts one clutch lag and line mode ahead, where the acceleration of the
            0.1-2 Hz motion has partly changed; held over the 0.2 s horizon it overshoots).
    """

    horizon_s: float = 0.2
    knots: int = 20
    rate_Hz: float = 100.0
    weights: MpcWeights = MpcWeights()
    max_iter: int = 1000
    eps_abs: float = 1e-5
    eps_rel: float = 1e-5
    force_bias_time_constant_s: float = 0.02
    predict_acceleration: bool = True
    acceleration_memory_s: float = 0.04

    def __post_init__(self) -> None:
        _check("horizon_s", self.horizon_s, *HORIZON_RANGE_S)
        if isinstance(self.knots, bool) or not isinstance(self.knots, int):
            raise InputError(f"mpc.knots = {self.knots!r} must be an integer in [{KNOTS_RANGE[0]}, {KNOTS_RANGE[1]}]")
        _check("knots", self.knots, *KNOTS_RANGE)
        if self.knots > most_knots(self.horizon_s):
            raise InputError(
                f"mpc.knots = {self.knots} puts the knots of a {self.horizon_s:g} s horizon"
                f" {1e3 * self.horizon_s / self.knots:.3g} ms apart, closer than the 1.5 kHz control tick"
                f" ({1e3 * CONTROL_TICK_S:.3g} ms): at most {most_knots(self.horizon_s)} knots for this horizon"
            )
        _check("rate_Hz", self.rate_Hz, *RATE_RANGE_HZ)
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise InputError(f"mpc.max_iter = {self.max_iter!r} must be a positive integer")
        _check("eps_abs", self.eps_abs, 0.0, 1.0, lo_open=True)
        _check("eps_rel", self.eps_rel, 0.0, 1.0, lo_open=True)
        _check("force_bias_time_constant_s", self.force_bias_time_constant_s, 0.0, 10.0)
        memory = float(self.acceleration_memory_s)
        if not (memory > 0.0 and (math.isfinite(memory) or memory == math.inf)):
            raise InputError(f"mpc.acceleration_memory_s = {self.acceleration_memory_s!r} must be > 0 [s] (inf: held)")
        if not isinstance(self.weights, MpcWeights):
            raise InputError(f"mpc.weights must be an MpcWeights, got {type(self.weights).__name__}")

    @property
    def dt_s(self) -> float:
        """Knot spacing [s]: ``horizon_s / knots``."""
        return self.horizon_s / self.knots


@dataclass(frozen=True)
class ContactModel:
    """The wall contact the MPC predicts with: spring-damper along the normal and along the wall.

    Normal (forward): ``F_n = k_n * penetration + b_n * penetration rate`` while in contact.
    Tangential (up): the pad sticks; ``F_t = k_t * slip + b_t * slip rate`` from the point where it
    stuck, while ``|F_t| <= friction * F_n``.

    Attributes:
        normal_stiffness_N_m, normal_damping_Ns_m: ``k_n`` [N/m], ``b_n`` [N·s/m].
        tangential_stiffness_N_m, tangential_damping_Ns_m: ``k_t`` [N/m], ``b_t`` [N·s/m].
        friction: Coulomb coefficient of the cone ``|F_t| <= friction F_n``.
    """

    normal_stiffness_N_m: float
    normal_damping_Ns_m: float
    tangential_stiffness_N_m: float
    tangential_damping_Ns_m: float
    friction: float

    def __post_init__(self) -> None:
        for name in ("normal_stiffness_N_m", "tangential_stiffness_N_m"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value <= 0.0:
                raise ParameterError(f"value {value!r} must be finite and > 0", key=f"contact.{name}")
        for name in ("normal_damping_Ns_m", "tangential_damping_Ns_m", "friction"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ParameterError(f"value {value!r} must be finite and >= 0", key=f"contact.{name}")

    @classmethod
    def from_params(cls, params: SrlParams, friction: float) -> ContactModel:
        """The paper's compliant test load ``[test_load]`` along the normal (k3 = 12 kN/m, b3 = 20 N·s/m).

        Assumption: the pad's tangential stiffness and damping equal the normal ones (a rubber
        pad sheared as much as it is pressed); ``friction`` comes from the task.
        """
        load = params.test_load
        return cls(
            normal_stiffness_N_m=load.k3_N_m,
            normal_damping_Ns_m=load.b3_Ns_m,
            tangential_stiffness_N_m=load.k3_N_m,
            tangential_damping_Ns_m=load.b3_Ns_m,
            friction=friction,
        )

    @classmethod
    def from_wall(cls, wall) -> ContactModel:
        """The coupled simulation's wall (:class:`~srl_planner.simulation.contact.WallContact`) as the MPC's contact.

        The same normal and shear stiffness, damping and friction: the MPC predicts with the
        contact the plant has (the wall's position is what it does not know; the force bias
        estimate takes that up).
        """
        return cls(
            normal_stiffness_N_m=wall.k_N_m,
            normal_damping_Ns_m=wall.b_Ns_m,
            tangential_stiffness_N_m=wall.tangential_k_N_m,
            tangential_damping_Ns_m=wall.tangential_b_Ns_m,
            friction=wall.friction,
        )
