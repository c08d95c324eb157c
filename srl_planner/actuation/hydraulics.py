"""Static hydrostatic chain: joint torque <-> cylinder force <-> line pressure <-> clutch torque <-> current.

Each joint is driven by two rolling-diaphragm slave cylinders in antagonism.
Cylinder ``i`` is fed by its own master cylinder, pulled by its own MR clutch
through a cable on the clutch pulley; one geared motor drives all four clutch
inputs. Cylinders are numbered (sign convention of this module)::

    0  shoulder+   pulls the shoulder towards positive q1 (up): drives +tau1
    1  shoulder-   drives -tau1
    2  elbow+      drives +tau2
    3  elbow-      drives -tau2

so the joint torques are ``tau = B @ F`` with
``B = [[r1, -r1, 0, 0], [0, 0, r2, -r2]]`` and ``r`` the joint pulley radii
(slave stroke / joint range, DESIGN.md §4).

Static chain of one cylinder (quasi-static, frictionless diaphragms, rigid fluid)::

    line pressure   p = F / A_slave                       [Pa]
    master force    F_m = p * A_master                    [N]
    clutch torque   T = F_m * r_clutch = kappa * F        [N·m], kappa = A_master r_clutch / A_slave
    clutch current  I = I_max * T / T_max                 [A] (assumed linear map, see below)

Limits of one cylinder force ``F`` [N]:

* lower: the preload ``p_min * A_slave`` (cables only pull and a clutch only
  transmits torque one way, so a cylinder can never push; the minimum line
  pressure keeps the cables taut and the diaphragms rolled);
* upper: ``min(p_rating * A_slave, T_max / kappa)``, the tighter of the
  diaphragm pressure rating (:attr:`Limit.LINE_PRESSURE`) and the clutch
  torque capacity (:attr:`Limit.CLUTCH_TORQUE`);
* shared: ``kappa * sum(F) <= T_motor`` (:attr:`Limit.MOTOR_TORQUE`).

Clutch torque-current map (assumption; the paper gives none): MR clutch torque
grows with the magnetic field, roughly linearly in the current over the range
the test bench ran (1-3.5 A), so the map is taken linear through the origin,
``T = T_max * I / I_max``, with ``I_max`` the top of the bench range. It is
invertible by construction. Currents below 1 A (e.g. at preload) extrapolate
it below the range the bench measured; the clutch's off-state drag torque is
neglected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError, ParameterError
from ..core.limits import Limit
from ..core.params import SrlParams

__all__ = [
    "CYLINDERS",
    "JOINTS",
    "HydraulicChain",
    "joint_torque_capacity",
    "joint_torque_capacity_limits",
    "check_finite",
]

CYLINDERS: tuple[str, str, str, str] = ("shoulder+", "shoulder-", "elbow+", "elbow-")
"""Cylinder names, in the order of every (4,) array of this package."""

JOINTS: tuple[str, str] = ("shoulder", "elbow")
"""Joint names, in the order of every (2,) array of this package."""

_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
_JOINT_OF = np.array([0, 0, 1, 1])


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ParameterError(f"value {value!r} must be finite and > 0; allowed (0, inf]", key=name)
    return value


@dataclass(frozen=True)
class HydraulicChain:
    """The four identical static chains (cylinder, line, master, clutch) and the shared motor.

    Attributes:
        joint_pulley_radius_m: (shoulder, elbow) joint pulley radius [m].
        slave_area_m2: slave cylinder effective area [m²].
        master_area_m2: master cylinder effective area [m²].
        clutch_pulley_radius_m: clutch cable pulley radius [m].
        clutch_torque_max_Nm: clutch torque capacity [N·m].
        clutch_current_max_A: current at which the clutch gives ``clutch_torque_max_Nm`` [A].
        pressure_rating_Pa: diaphragm pressure rating [Pa].
        preload_Pa: minimum line pressure of every cylinder [Pa].
        motor_torque_max_Nm: motor output torque shared by the four clutch inputs [N·m].

    Raises:
        ParameterError: a non-positive or non-finite area, radius or limit, a
            negative preload, or a preload at or above what the rating or the
            clutch capacity allows, or a motor that cannot hold all four
            cylinders at preload.

    """

    joint_pulley_radius_m: tuple[float, float]
    slave_area_m2: float
    master_area_m2: float
    clutch_pulley_radius_m: float
    clutch_torque_max_Nm: float
    clutch_current_max_A: float
    pressure_rating_Pa: float
    preload_Pa: float
    motor_torque_max_Nm: float

    def __post_init__(self) -> None:
        radii = tuple(self.joint_pulley_radius_m)
        if len(radii) != 2:
            raise ParameterError(f"expected 2 joint pulley radii, got {len(radii)}", key="joint_pulley_radius_m")
        object.__setattr__(
            self,
            "joint_pulley_radius_m",
            tuple(_positive(f"joint_pulley_radius_m[{JOINTS[j]}]", r) for j, r in enumerate(radii)),
        )
        for name in (
            "slave_area_m2",
            "master_area_m2",
            "clutch_pulley_radius_m",
            "clutch_torque_max_Nm",
            "clutch_current_max_A",
            "pressure_rating_Pa",
            "motor_torque_max_Nm",
        ):
            object.__setattr__(self, name, _positive(f"hydraulics.{name}", getattr(self, name)))
        preload = float(self.preload_Pa)
        top = min(self.pressure_rating_Pa, self.clutch_torque_max_Nm / self.kappa_m / self.slave_area_m2)
        if not math.isfinite(preload) or preload < 0.0 or preload >= top:
            raise ParameterError(
                f"preload {preload!r} Pa must be finite and in [0, {top:g}) Pa (below the pressure rating"
                f" {self.pressure_rating_Pa:g} Pa and the clutch-limited pressure)",
                key="hydraulics.min_pressure_Pa",
            )
        object.__setattr__(self, "preload_Pa", preload)
        idle = 4.0 * self.kappa_m * self.force_min_N
        if idle > self.motor_torque_max_Nm:
            raise ParameterError(
                f"the motor ({self.motor_torque_max_Nm:g} N·m) cannot hold the four cylinders at preload"
                f" ({idle:g} N·m needed); raise the motor torque or lower the preload",
                key="hydraulics.motor_torque_max_Nm",
            )

    @classmethod
    def from_params(cls, params: SrlParams, preload_Pa: float | None = None) -> HydraulicChain:
        """Build the chain of a parameter set; ``preload_Pa`` overrides ``hydraulics.min_pressure_Pa`` [Pa]."""
        h = params.hydraulics
        return cls(
            joint_pulley_radius_m=params.joint_pulley_radius_m,
            slave_area_m2=h.slave_area_m2,
            master_area_m2=h.master_area_m2,
            clutch_pulley_radius_m=h.clutch_pulley_radius_m,
            clutch_torque_max_Nm=h.clutch_torque_max_Nm,
            clutch_current_max_A=h.clutch_current_max_A,
            pressure_rating_Pa=h.pressure_rating_Pa,
            preload_Pa=h.min_pressure_Pa if preload_Pa is None else preload_Pa,
            motor_torque_max_Nm=h.motor_torque_max_Nm,
        )

    # -- constants of the chain ---------------------------------------------------
    @property
    def kappa_m(self) -> float:
        """Clutch torque per slave cylinder force [N·m/N = m]: A_master r_clutch / A_slave."""
        return self.master_area_m2 * self.clutch_pulley_radius_m / self.slave_area_m2

    @property
    def B(self) -> np.ndarray:
        """(2, 4) map from cylinder forces [N] to joint torques [N·m] (module sign convention)."""
        r1, r2 = self.joint_pulley_radius_m
        return np.array([[r1, -r1, 0.0, 0.0], [0.0, 0.0, r2, -r2]])

    @property
    def force_min_N(self) -> float:
        """Least force of any cylinder [N]: preload pressure x slave area."""
        return self.preload_Pa * self.slave_area_m2

    @property
    def force_max_pressure_N(self) -> float:
        """Cylinder force at the diaphragm pressure rating [N]."""
        return self.pressure_rating_Pa * self.slave_area_m2

    @property
    def force_max_clutch_N(self) -> float:
        """Cylinder force at the clutch torque capacity [N]: T_max / kappa."""
        return self.clutch_torque_max_Nm / self.kappa_m

    @property
    def force_max_N(self) -> float:
        """Largest force of any cylinder [N]: the tighter of rating and clutch capacity."""
        return min(self.force_max_pressure_N, self.force_max_clutch_N)

    @property
    def force_limit(self) -> Limit:
        """Which limit sets :attr:`force_max_N` (``LINE_PRESSURE`` on a tie)."""
        return Limit.LINE_PRESSURE if self.force_max_pressure_N <= self.force_max_clutch_N else Limit.CLUTCH_TORQUE

    @property
    def motor_force_budget_N(self) -> float:
        """Largest sum of the four cylinder forces the motor can drive [N]: T_motor / kappa."""
        return self.motor_torque_max_Nm / self.kappa_m

    # -- the chain, vectorised over any leading shape ---------------------------
    def pressure_Pa(self, force_N: np.ndarray) -> np.ndarray:
        """Line pressure [Pa] of cylinder forces [N]."""
        return np.asarray(force_N, dtype=float) / self.slave_area_m2

    def master_force_N(self, force_N: np.ndarray) -> np.ndarray:
        """Master cylinder force [N] of slave cylinder forces [N] (same pressure, master area)."""
        return self.pressure_Pa(force_N) * self.master_area_m2

    def clutch_torque_Nm(self, force_N: np.ndarray) -> np.ndarray:
        """Clutch torque [N·m] of slave cylinder forces [N]."""
        return self.master_force_N(force_N) * self.clutch_pulley_radius_m

    def current_A(self, clutch_torque_Nm: np.ndarray) -> np.ndarray:
        """Steady-state clutch current [A] for a clutch torque [N·m] (linear map, module docstring)."""
        return np.asarray(clutch_torque_Nm, dtype=float) * (self.clutch_current_max_A / self.clutch_torque_max_Nm)

    def clutch_torque_from_current_Nm(self, current_A: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`current_A`: clutch torque [N·m] at a steady current [A]."""
        return np.asarray(current_A, dtype=float) * (self.clutch_torque_max_Nm / self.clutch_current_max_A)

    def joint_torque_Nm(self, force_N: np.ndarray) -> np.ndarray:
        """Joint torques [N·m], shape (..., 2), of cylinder forces [N], shape (..., 4)."""
        return np.asarray(force_N, dtype=float) @ self.B.T

    def capacity_Nm(self) -> np.ndarray:
        """(2,) largest net torque [N·m] of each joint alone (other joint at preload), either sign.

        Driving cylinder at its upper force, antagonist at preload:
        ``r_j * (F_up - F_min)``, with ``F_up`` the tighter of the rating, the
        clutch capacity and what the motor has left with the other three
        cylinders at preload.
        """
        up = min(self.force_max_N, self.motor_force_budget_N - 3.0 * self.force_min_N)
        return np.asarray(self.joint_pulley_radius_m) * (up - self.force_min_N)

    def capacity_limits(self) -> tuple[Limit, Limit]:
        """(shoulder, elbow) limit that sets :meth:`capacity_Nm`."""
        motor_up = self.motor_force_budget_N - 3.0 * self.force_min_N
        limit = Limit.MOTOR_TORQUE if motor_up < self.force_max_N else self.force_limit
        return (limit, limit)


def joint_torque_capacity(params: SrlParams, preload_Pa: float | None = None) -> np.ndarray:
    """(2,) largest net joint torque [N·m] the actuation chain can deliver per joint, both signs.

    ``r_j * (min(p_rating A_slave, T_clutch / (r_clutch A_master) A_slave, motor share) - p_min A_slave)``:
    the driving cylinder at its tighter upper limit, the antagonist at preload,
    times the joint pulley radius. With the default parameters the clutch
    binds: 40.8 N·m shoulder, 26.1 N·m elbow (above the nominal 39/25 N·m).

    Args:
        params: the design.
        preload_Pa: minimum line pressure [Pa]; ``None`` uses ``hydraulics.min_pressure_Pa``.

    Raises:
        ParameterError: preload outside [0, rating) or a non-physical chain.

    """
    return HydraulicChain.from_params(params, preload_Pa).capacity_Nm()


def joint_torque_capacity_limits(params: SrlParams, preload_Pa: float | None = None) -> tuple[Limit, Limit]:
    """(shoulder, elbow) limit that binds :func:`joint_torque_capacity`.

    ``Limit.LINE_PRESSURE`` or ``Limit.CLUTCH_TORQUE`` (or ``Limit.MOTOR_TORQUE``
    for a motor too weak to drive one cylinder to its limit with the other three at preload).
    """
    return HydraulicChain.from_params(params, preload_Pa).capacity_limits()


def check_finite(name: str, value: np.ndarray, shape_tail: tuple[int, ...]) -> np.ndarray:
    """Copy ``value`` to floats, check its trailing shape is ``shape_tail`` and every entry is finite."""
    array = np.array(value, dtype=float)
    if array.shape[array.ndim - len(shape_tail) :] != shape_tail or array.ndim < len(shape_tail):
        raise InputError(f"{name}: expected shape (..., {', '.join(map(str, shape_tail))}), got {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}{list(index)} = {array[index]!r} is not finite; torques must be finite numbers")
    return array
