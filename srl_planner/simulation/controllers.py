"""Force controllers of the coupled arm, and the interface every controller implements.

The simulation (:func:`~srl_planner.simulation.run.simulate`) calls, once a 1.5 kHz tick,
``joint_torque_demand(measurement)`` and gives the demand to the four-clutch allocation
(:class:`~srl_planner.actuation.allocation.Allocator`, the planner verdict's allocation). Its
cylinder forces are the line references (pressure reference = force / slave area). A
controller with an inner line loop also implements the optional
``clutch_force_command_N(measurement, reference_force_N) -> (4,)``: the clutch commands [N]
(reflected to the output) from the allocation's forces; without it the clutch command is the
allocated force itself (the static chain: current = force / current gain).

A controller gets the plan on the controller grid from a
:class:`~srl_planner.simulation.reference.ContactReference` (``t_s``, ``tau_Nm``, ``force_N``, ...)
at construction and finds its sample from ``measurement.t_s``.

Controllers (the paper's Fig. 8, on the arm):

* :class:`OpenLoop`: the planned joint torques, allocated.
* :class:`LoadCellPI`: the planned torques plus ``J^T n (kp e + ki integral(e))`` with
  ``e = F_ref - F_load_cell`` [N] along the wall normal ``n``: a PI on the contact force whose
  output, a normal force correction [N], is mapped to joint torques through the Jacobian.
* :class:`PressurePI`: the planned torques allocated into pressure references, then a PI per
  line on the master-side pressure (in newton-equivalent ``A_slave (P_ref - P)``, the bench's
  units), integrator preset at the first tick so the start is bumpless.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from ..actuation.force_control import PIGains
from ..core.errors import InputError
from ..model.arm import Arm
from .reference import ContactReference

__all__ = ["Measurement", "ForceController", "LineLoopController", "OpenLoop", "LoadCellPI", "PressurePI"]


class Measurement(NamedTuple):
    """What the controller reads at one tick (the arrays are views into the run's logs: do not modify, copy to keep).

    A named tuple (immutable): built 1.5 k times a simulated second, at a quarter of a frozen dataclass's cost.

    Attributes:
        t_s: time [s] (task clock).
        q: (2,) joint angles (shoulder, elbow) [rad].
        v: (2,) joint velocities [rad/s].
        force_N: load-cell normal force the end-effector exerts on the wall [N] (>= 0).
        pressure_Pa: (4,) line pressures near the master cylinders, order shoulder+, shoulder-,
            elbow+, elbow- [Pa].
        mount_offset_m: (2,) measured mount (pelvis) displacement (forward, up) from nominal [m].
        mount_velocity_m_s: (2,) its velocity [m/s].
        mount_acceleration_m_s2: (2,) its acceleration [m/s²].

    """

    t_s: float
    q: np.ndarray
    v: np.ndarray
    force_N: float
    pressure_Pa: np.ndarray
    mount_offset_m: np.ndarray
    mount_velocity_m_s: np.ndarray
    mount_acceleration_m_s2: np.ndarray


@runtime_checkable
class ForceController(Protocol):
    """One instance per simulated run."""

    name: str

    def reset(self) -> None:
        """Forget every internal state (integrators)."""

    def joint_torque_demand(self, measurement: Measurement) -> np.ndarray:
        """(2,) joint torque demand [N·m] for this tick."""


@runtime_checkable
class LineLoopController(ForceController, Protocol):
    """A controller with an inner loop per line (optional variant of :class:`ForceController`)."""

    def clutch_force_command_N(self, measurement: Measurement, reference_force_N: np.ndarray) -> np.ndarray:
        """(4,) clutch force commands [N] from the allocation's cylinder forces ``reference_force_N`` (4,) [N]."""


class _Planned:
    """The plan's torques and force at the tick of a measurement."""

    def __init__(self, reference: ContactReference):
        self.reference = reference
        self._t0 = float(reference.t_s[0])
        self._rate = 1.0 / reference.dt_s
        self._tau = reference.tau_Nm
        self._force = reference.force_N
        self._last = reference.t_s.size - 1

    def index(self, t_s: float) -> int:
        k = int(round((t_s - self._t0) * self._rate))
        return 0 if k < 0 else (self._last if k > self._last else k)


class OpenLoop(_Planned):
    """The planned joint torques through the allocation."""

    name = "open_loop"

    def reset(self) -> None:
        """Nothing to reset."""

    def joint_torque_demand(self, measurement: Measurement) -> np.ndarray:
        """The plan's torques at this tick [N·m]."""
        return self._tau[self.index(measurement.t_s)]


def _check_gains(gains: PIGains) -> PIGains:
    if not isinstance(gains, PIGains):
        raise InputError(f"gains must be PIGains, got {gains!r}")
    return gains


class LoadCellPI(_Planned):
    """PI on the load-cell normal force, mapped to joint torques by ``J(q)^T n`` (module docstring).

    Args:
        reference: the plan on the 1.5 kHz grid.
        arm: the arm (Jacobian at the measured ``q``).
        gains: ``kp`` [N/N], ``ki_per_s`` [1/s] (normal force correction per newton of error).

    """

    name = "force_pi"

    def __init__(self, reference: ContactReference, arm: Arm, gains: PIGains):
        super().__init__(reference)
        self.gains = _check_gains(gains)
        self._model = arm.model
        self._data = arm.model.createData()
        self._ee = arm.ee_frame_id
        self._dt = reference.dt_s
        self._integral = 0.0

    def reset(self) -> None:
        """Zero the integrator."""
        self._integral = 0.0

    def joint_torque_demand(self, measurement: Measurement) -> np.ndarray:
        """Planned torques + ``J^T n`` (kp e + ki sum(e) dt) [N·m]."""
        k = self.index(measurement.t_s)
        e = self._force[k] - measurement.force_N
        self._integral += e * self._dt
        u = self.gains.kp * e + self.gains.ki_per_s * self._integral
        J6 = pin.computeFrameJacobian(self._model, self._data, measurement.q, self._ee, pin.LOCAL_WORLD_ALIGNED)
        tau = self._tau[k]
        return np.array([tau[0] + J6[0, 0] * u, tau[1] + J6[0, 1] * u])


class PressurePI(_Planned):
    """Planned torques allocated into pressure references, a PI per line on the master pressure.

    Args:
        reference: the plan on the 1.5 kHz grid.
        gains: ``kp`` [N/N], ``ki_per_s`` [1/s] (clutch force per newton-equivalent pressure error).
        slave_area_m2: slave cylinder area [m²] (newton-equivalent of a pressure).
        command_max_N: largest clutch force command [N] (rated current); the clutch only pulls (>= 0).

    While the command is limited the integrator holds (conditional integration, as on the bench).
    """

    name = "pressure_pi"

    def __init__(self, reference: ContactReference, gains: PIGains, slave_area_m2: float, command_max_N: float):
        super().__init__(reference)
        self.gains = _check_gains(gains)
        if not (math.isfinite(slave_area_m2) and slave_area_m2 > 0.0):
            raise InputError(f"slave_area_m2 = {slave_area_m2!r} must be > 0 [m²]")
        self._area = float(slave_area_m2)
        self._max = float(command_max_N)
        self._dt = reference.dt_s
        self._integral: list[float] | None = None

    def reset(self) -> None:
        """Forget the integrators (preset again at the next tick)."""
        self._integral = None

    def joint_torque_demand(self, measurement: Measurement) -> np.ndarray:
        """The plan's torques [N·m] (allocated by the simulation into the line references)."""
        return self._tau[self.index(measurement.t_s)]

    def clutch_force_command_N(self, measurement: Measurement, reference_force_N: np.ndarray) -> np.ndarray:
        """PI per line on ``A_slave (P_ref - P)`` [N]."""
        kp, ki, dt, area, top = self.gains.kp, self.gains.ki_per_s, self._dt, self._area, self._max
        reference = [float(f) for f in reference_force_N]
        if self._integral is None:  # bumpless start: the integrators hold the first references
            self._integral = [f / ki if ki > 0.0 else 0.0 for f in reference]
        integral = self._integral
        out = [0.0, 0.0, 0.0, 0.0]
        pressures = np.asarray(measurement.pressure_Pa).tolist()
        for i, (f_ref, pressure) in enumerate(zip(reference, pressures, strict=True)):
            e = f_ref - area * pressure
            s = integral[i] + e * dt
            u = kp * e + ki * s
            if (u > top and e > 0.0) or (u < 0.0 and e < 0.0):
                u = kp * e + ki * integral[i]
            else:
                integral[i] = s
            out[i] = min(max(u, 0.0), top)
        return np.array(out)
