"""The four actuation lines as the MPC models them, behind the clutch lag.

The coupled plant (:mod:`srl_planner.simulation.plant`) has each cylinder's full Table 1 line
(``m1``, ``m2``, ``b1``, ``b2``, ``k1``, ``k2``) on the joint pulley, the output at
``x3 = (B^T q)_i`` with ``B`` the chain's (2, 4) map from cylinder forces to joint torques
(:attr:`~srl_planner.actuation.hydraulics.HydraulicChain.B`, the pulley radii with their signs),
and the clutch force reaches the line through the magnetic lag ``tau_c F_c' = F_cmd - F_c``
(10 ms, Table 1). Three models of it (:class:`LineFidelity`), ``G = B B^T`` (diagonal: each
cylinder drives one joint), ``M_l = m1 + m2``, ``b_l = b1 + b2``:

* ``RIGID``: ``k1``, ``k2`` rigid, ``x1 = x2 = x3``: the lines add to the arm the inertia
  ``M_l G`` [kg·m²] (kinetic energy ``1/2 M_l |B^T qdot|²``) and the viscous damping ``b_l G``
  [N·m·s/rad] (both dampers to ground move with the output), and ``tau = B F_c``. With the
  paper's values 0.0102 kg·m² and 0.296 N·m·s/rad on the shoulder, 0.0042 kg·m² and
  0.121 N·m·s/rad on the elbow (the arm's own inertia is 0.177 and 0.038 kg·m²). The inertia
  enters Pinocchio as ``model.armature`` (CRBA adds it to the diagonal of ``M``, RNEA adds
  ``armature * a``, ABA and ``computeRNEADerivatives``' ``M`` follow; its ``dtau/dq`` and
  ``dtau/dv`` do not change), the damping as ``-D v``.
* ``COMPLIANT`` (default): only ``k1`` rigid (its ``m1`` mode, 88 Hz on the arm, is above the
  MPC's 50 Hz Nyquist). The lines' own mode ``M_l`` on ``k2`` is not: about 26 Hz,
  ``zeta`` ~0.1 (``sqrt(k2 / M_l)``; the plant's eigenvalues at the panel posture: 25.0-27.1 Hz),
  so the rigid model's line torque leads the plant's by a lightly damped 26 Hz mode. Per
  cylinder the line mass at ``x`` with stretch ``e = x - x3``::

      M_l x'' = F_c - b_l x' - k2 e,       F_line = k2 e,       tau = B F_line = T

  and for the MPC, per joint, the line torque ``T = k2 B e`` and its rate ``S = T'`` (the
  common mode of a joint's two lines moves no joint and is left out)::

      S' = (k2 / M_l) (B F_c - T - b_l G qdot) - (b_l / M_l) S - k2 G qddot

  with the arm alone (no armature) driven by ``T``. Static: ``T = B F_c``; ``k2`` to infinity:
  ``T = B F_c - b_l G qdot - M_l G qddot`` (the rigid model).
* ``IDEAL``: the actuator of ``PlantOptions(ideal_lines=True)``: massless, undamped lines that
  apply the command at once (``F_c = F_cmd``, ``tau = B F_cmd``).

:class:`ActuatorObserver` estimates the lag and line states the MPC starts from.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import expm

from ..actuation.hydraulics import HydraulicChain
from ..core.errors import InputError
from ..core.params import SrlParams
from ..model.arm import Arm

__all__ = ["LineFidelity", "LineActuator", "ArmWithLines", "ActuatorObserver"]


class LineFidelity(enum.StrEnum):
    """How the MPC models the lines (module docstring)."""

    IDEAL = "ideal"
    RIGID = "rigid"
    COMPLIANT = "compliant"


@dataclass(frozen=True)
class LineActuator:
    """The lines of one design as the MPC models them (module docstring).

    Attributes:
        torque_map_m: ``B`` (2 rows of 4) [m]: joint torque per cylinder force.
        moving_mass_kg: ``M_l = m1 + m2`` of one line, reflected to the output [kg] (Table 1).
        damping_Ns_m: ``b_l = b1 + b2`` of one line, reflected to the output [N·s/m] (Table 1).
        clutch_time_constant_s: ``tau_c`` [s] (Table 1); 0 for ``IDEAL``.
        stiffness_N_m: ``k2`` [N/m] (Table 1), used by ``COMPLIANT``.
        fidelity: :class:`LineFidelity`.
    """

    torque_map_m: tuple[tuple[float, ...], ...]
    moving_mass_kg: float
    damping_Ns_m: float
    clutch_time_constant_s: float
    stiffness_N_m: float
    fidelity: LineFidelity

    def __post_init__(self) -> None:
        for name in ("moving_mass_kg", "damping_Ns_m", "clutch_time_constant_s", "stiffness_N_m"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0.0):
                raise InputError(f"LineActuator.{name} = {value!r} must be finite and >= 0")
        if np.shape(self.torque_map_m) != (2, 4):
            raise InputError(f"LineActuator.torque_map_m must be 2 rows of 4, got shape {np.shape(self.torque_map_m)}")
        positive = ("moving_mass_kg", "clutch_time_constant_s", "stiffness_N_m")
        if self.fidelity is LineFidelity.COMPLIANT and min(getattr(self, n) for n in positive) <= 0.0:
            raise InputError("LineActuator: compliant lines need a moving mass, a clutch lag and a stiffness > 0")
        if self.fidelity is LineFidelity.RIGID and self.clutch_time_constant_s <= 0.0:
            raise InputError("LineActuator: rigid lines need a clutch lag > 0 (IDEAL applies the command at once)")

    @classmethod
    def from_params(cls, params: SrlParams, fidelity: LineFidelity = LineFidelity.COMPLIANT) -> LineActuator:
        """The Table 1 lines of ``params`` on its chain's pulleys, modelled as ``fidelity``."""
        fidelity = LineFidelity(fidelity)
        B = HydraulicChain.from_params(params).B
        line = params.line
        ideal = fidelity is LineFidelity.IDEAL
        return cls(
            torque_map_m=tuple(tuple(float(x) for x in row) for row in B),
            moving_mass_kg=0.0 if ideal else line.m1_kg + line.m2_kg,
            damping_Ns_m=0.0 if ideal else line.b1_Ns_m + line.b2_Ns_m,
            clutch_time_constant_s=0.0 if ideal else line.clutch_time_constant_s,
            stiffness_N_m=line.k2_N_m,
            fidelity=fidelity,
        )

    @property
    def compliant(self) -> bool:
        """Whether the line torque and its rate are states (``COMPLIANT``)."""
        return self.fidelity is LineFidelity.COMPLIANT

    @property
    def line_states(self) -> int:
        """States of the line mode in the MPC: ``T`` and ``S`` per joint (4) or none."""
        return 4 if self.compliant else 0

    @property
    def armature_kg_m2(self) -> np.ndarray:
        """(2, 2) the lines' inertia carried rigidly by the joints [kg·m²]: all of it if ``RIGID``, else none."""
        return self.inertia_kg_m2 if self.fidelity is LineFidelity.RIGID else np.zeros((2, 2))

    @property
    def joint_damping_Nms_rad(self) -> np.ndarray:
        """(2, 2) the lines' damping acting directly on the joints [N·m·s/rad]: all of it if ``RIGID``, else none."""
        return self.damping_Nms_rad if self.fidelity is LineFidelity.RIGID else np.zeros((2, 2))

    @property
    def B(self) -> np.ndarray:
        """(2, 4) joint torque per cylinder force [m]."""
        return np.array(self.torque_map_m, dtype=float)

    @property
    def ideal(self) -> bool:
        """Whether the command is applied at once (no lag)."""
        return self.fidelity is LineFidelity.IDEAL

    @property
    def inertia_kg_m2(self) -> np.ndarray:
        """(2, 2) reflected inertia of the rigid lines ``(m1 + m2) B B^T`` [kg·m²] (diagonal)."""
        B = self.B
        return self.moving_mass_kg * (B @ B.T)

    @property
    def damping_Nms_rad(self) -> np.ndarray:
        """(2, 2) reflected viscous damping of the rigid lines ``(b1 + b2) B B^T`` [N·m·s/rad] (diagonal)."""
        B = self.B
        return self.damping_Ns_m * (B @ B.T)

    def line_torque_Nm(
        self, tau_Nm: np.ndarray, v_rad_s: np.ndarray, a_rad_s2: np.ndarray, *, on_joints_only: bool = False
    ) -> np.ndarray:
        """``B F_c`` [N·m] the clutches must deliver for the arm to get ``tau_Nm`` at ``v``, ``a`` (..., 2).

        ``tau + M_l G a + b_l G v``: the plan's torques plus what the moving lines take (rows
        broadcast: (K, 2) arrays for a trajectory). ``on_joints_only``: only the part the
        model puts on the joints (``armature_kg_m2``, ``joint_damping_Nms_rad``): the torque the
        linearised arm is driven with.
        """
        inertia = self.armature_kg_m2 if on_joints_only else self.inertia_kg_m2
        damping = self.joint_damping_Nms_rad if on_joints_only else self.damping_Nms_rad
        return (
            np.asarray(tau_Nm, dtype=float)
            + np.asarray(a_rad_s2, dtype=float) @ inertia.T
            + np.asarray(v_rad_s, dtype=float) @ damping.T
        )


class ArmWithLines:
    """The arm's Pinocchio model with the rigid lines' inertia as armature, and their damping.

    Has the attributes the MPC's linearisation reads from an :class:`~srl_planner.model.arm.Arm`
    (``model``, ``data``, ``ee_frame_id``) plus ``damping`` (2, 2) [N·m·s/rad] and ``lines``.
    The model is a copy: the arm's own stays as it is.
    """

    def __init__(self, arm: Arm, lines: LineActuator):
        self.arm = arm
        self.lines = lines
        self.model = pin.Model(arm.model)
        self.model.armature = np.diag(lines.armature_kg_m2).copy()  # B B^T is diagonal: one cylinder pair per joint
        self.data = self.model.createData()
        self.ee_frame_id = arm.ee_frame_id
        self.damping = lines.joint_damping_Nms_rad


class ActuatorObserver:
    """Estimate of the clutch forces (and the line torque and its rate) from the commands sent.

    Per cylinder the lag and, for ``COMPLIANT`` lines, the line mass (module docstring) run on
    the clutch command held over the tick (exact: the command is held) and the measured joint
    velocity at the tick's start (``x3' = B^T v``, held). Started from the measured pressures
    times the slave area, every line in static equilibrium (``F_c = F_line``, ``e = F / k2``,
    ``x' = x3'``): how every run starts, and what is left when a tick's command is unknown.
    """

    def __init__(self, lines: LineActuator):
        self.lines = lines
        self._B = lines.B
        self._steps: dict[float, np.ndarray] = {}
        self.clutch_N = np.zeros(4)
        self._stretch_m = np.zeros(4)
        self._velocity_m_s = np.zeros(4)

    def start(self, force_N: np.ndarray, v_rad_s: np.ndarray) -> None:
        """Every line in static equilibrium at cylinder forces ``force_N`` (4,) [N], joints at ``v`` [rad/s]."""
        self.clutch_N = np.array(force_N, dtype=float)
        k2 = self.lines.stiffness_N_m
        self._stretch_m = self.clutch_N / k2 if k2 > 0.0 else np.zeros(4)
        self._velocity_m_s = self._B.T @ np.asarray(v_rad_s, dtype=float)

    def advance(self, dt_s: float, command_N: np.ndarray, v_rad_s: np.ndarray) -> None:
        """Run the model ``dt_s`` [s] with ``command_N`` (4,) [N] held and the joints at ``v_rad_s``."""
        lines = self.lines
        if lines.ideal:
            self.clutch_N = np.array(command_N, dtype=float)
            return
        x3_dot = self._B.T @ np.asarray(v_rad_s, dtype=float)
        step = self._step(float(dt_s))
        w = np.vstack([self.clutch_N, self._stretch_m, self._velocity_m_s, command_N, x3_dot])  # (5, 4)
        self.clutch_N, self._stretch_m, self._velocity_m_s = step @ w

    def line_torque(self, v_rad_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(T, S)``: line torque on the joints [N·m] and its rate [N·m/s] (``COMPLIANT``; joints at ``v``)."""
        k2 = self.lines.stiffness_N_m
        x3_dot = self._B.T @ np.asarray(v_rad_s, dtype=float)
        return k2 * self._B @ self._stretch_m, k2 * self._B @ (self._velocity_m_s - x3_dot)

    def _step(self, dt_s: float) -> np.ndarray:
        """(3, 5) map ``[F_c, e, x', F_cmd, x3'] -> [F_c, e, x']`` over ``dt_s``, the inputs held (cached)."""
        key = round(dt_s * 1e9)  # [ns]: the ticks' spacing, without its rounding noise
        step = self._steps.get(key)
        if step is None:
            lines = self.lines
            rate = 1.0 / lines.clutch_time_constant_s
            block = np.zeros((5, 5))
            block[0, [0, 3]] = -rate, rate  # tau_c F_c' = F_cmd - F_c
            if lines.compliant:
                M, b, k = lines.moving_mass_kg, lines.damping_Ns_m, lines.stiffness_N_m
                block[1, [2, 4]] = 1.0, -1.0  # e' = x' - x3'
                block[2, [0, 1, 2]] = 1.0 / M, -k / M, -b / M  # M_l x'' = F_c - k2 e - b_l x'
            step = expm(block * dt_s)[:3]
            self._steps[key] = step
        return step
