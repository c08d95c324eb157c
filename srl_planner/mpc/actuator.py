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
* ``COMPLIANT`` (default): the plant's line equations, both springs. The rigid model is not
  what the plant does below 50 Hz: the lines' own mode, ``M_l`` on ``k2``, is at about 26 Hz,
  ``zeta`` ~0.1 (``sqrt(k2 / M_l)``; the plant's eigenvalues at the panel posture: 25.0-27.1 Hz;
  the ``m1`` mode on ``k1`` at 88 Hz), so the rigid lines' torque leads the plant's. Per
  cylinder, stretches ``e1 = x1 - x2``, ``e2 = x2 - x3`` and velocities ``w1``, ``w2``::

      e1' = w1 - w2,   e2' = w2 - x3',   m1 w1' = F_c - k1 e1 - b1 w1,   m2 w2' = k1 e1 - k2 e2 - b2 w2

  and the line force on the pulley ``k2 e2``. The equations are the same for every cylinder and
  linear, so the differences of a joint's two cylinders (``+`` minus ``-``: ``D = B / r``) obey
  them with ``D F_c`` as the force and ``D x3 = 2 r q``; the MPC keeps these 8 differential
  states (the common mode of a joint's two lines moves no joint), the arm alone (no armature)
  driven by ``tau = r k2 D e2``. These are the plant's line equations in stretch coordinates,
  both from their one home (:mod:`~srl_planner.actuation.line_equations`:
  :func:`~srl_planner.actuation.line_equations.stretch_matrix` here,
  :func:`~srl_planner.actuation.line_equations.absolute_matrices` in
  :meth:`~srl_planner.simulation.plant.CoupledArm.linear_matrix`); the MPC's prediction is
  checked against the plant in ``tests/test_mpc_lines.py``.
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

from ..actuation import line_equations
from ..actuation.hydraulics import HydraulicChain
from ..core.errors import InputError
from ..core.params import LineParams, SrlParams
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
        line: the Table 1 line (masses, springs, dampers, clutch lag), reflected to the output.
        fidelity: :class:`LineFidelity`.
    """

    torque_map_m: tuple[tuple[float, ...], ...]
    line: LineParams
    fidelity: LineFidelity

    def __post_init__(self) -> None:
        if np.shape(self.torque_map_m) != (2, 4):
            shape = np.shape(self.torque_map_m)
            raise InputError(f"LineActuator.torque_map_m must be 2 rows of 4, got shape {shape}")
        if not isinstance(self.fidelity, LineFidelity):
            allowed = [f.value for f in LineFidelity]
            raise InputError(f"LineActuator.fidelity = {self.fidelity!r} must be one of {allowed}")

    @classmethod
    def from_params(cls, params: SrlParams, fidelity: LineFidelity = LineFidelity.COMPLIANT) -> LineActuator:
        """The Table 1 lines of ``params`` on its chain's pulleys, modelled as ``fidelity``."""
        B = HydraulicChain.from_params(params).B
        return cls(tuple(tuple(float(x) for x in row) for row in B), params.line, LineFidelity(fidelity))

    @property
    def moving_mass_kg(self) -> float:
        """``M_l = m1 + m2`` of one line [kg] (0 for ``IDEAL``)."""
        return 0.0 if self.ideal else self.line.m1_kg + self.line.m2_kg

    @property
    def damping_Ns_m(self) -> float:
        """``b_l = b1 + b2`` of one line [N·s/m] (0 for ``IDEAL``)."""
        return 0.0 if self.ideal else self.line.b1_Ns_m + self.line.b2_Ns_m

    @property
    def clutch_time_constant_s(self) -> float:
        """``tau_c`` [s] (0 for ``IDEAL``)."""
        return 0.0 if self.ideal else self.line.clutch_time_constant_s

    @property
    def compliant(self) -> bool:
        """Whether the lines' stretches and velocities are states (``COMPLIANT``)."""
        return self.fidelity is LineFidelity.COMPLIANT

    @property
    def line_states(self) -> int:
        """States of the lines in the MPC: ``D e1, D e2, D w1, D w2`` per joint (8) or none."""
        return 8 if self.compliant else 0

    @property
    def difference(self) -> np.ndarray:
        """(2, 4) ``D = B / r``: a joint's ``+`` cylinder minus its ``-`` one."""
        B = self.B
        return B / np.abs(B).max(axis=1, keepdims=True)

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
    """Estimate of the clutch forces (and the lines' stretches and velocities) from the commands sent.

    Per cylinder the lag and, for ``COMPLIANT`` lines, the line (module docstring) run on the
    clutch command held over the tick (exact: the command is held) and the measured joint
    velocity at the tick's start (``x3' = B^T v``, held). Started from the measured pressures
    times the slave area, every line in static equilibrium (``F_c = k1 e1 = k2 e2``,
    ``w1 = w2 = x3'``): how every run starts, and what is left when a tick's command is unknown.
    """

    def __init__(self, lines: LineActuator):
        self.lines = lines
        self._B = lines.B
        self._steps: dict[int, np.ndarray] = {}
        self._state = np.zeros((5, 4))  # F_c, e1, e2, w1, w2 per cylinder

    @property
    def clutch_N(self) -> np.ndarray:
        """(4,) clutch forces after the lag [N]."""
        return self._state[0].copy()

    def start(self, force_N: np.ndarray, v_rad_s: np.ndarray) -> None:
        """Every line in static equilibrium at cylinder forces ``force_N`` (4,) [N], joints at ``v`` [rad/s]."""
        force = np.array(force_N, dtype=float)
        x3_dot = self._B.T @ np.asarray(v_rad_s, dtype=float)
        self._state = np.vstack([force, *line_equations.settled_stretches_m(self.lines.line, force), x3_dot, x3_dot])

    def advance(self, dt_s: float, command_N: np.ndarray, v_rad_s: np.ndarray) -> None:
        """Run the model ``dt_s`` [s] with ``command_N`` (4,) [N] held and the joints at ``v_rad_s``."""
        if self.lines.ideal:
            self._state[0] = command_N
            return
        x3_dot = self._B.T @ np.asarray(v_rad_s, dtype=float)
        self._state = self._step(float(dt_s)) @ np.vstack([self._state, command_N, x3_dot])

    def line_states(self) -> np.ndarray:
        """(8,) the MPC's line states: ``D e1, D e2, D w1, D w2`` (``COMPLIANT``, module docstring)."""
        return (self.lines.difference @ self._state[1:].T).T.ravel()

    def line_torque_Nm(self) -> np.ndarray:
        """(2,) the lines' torque on the joints [N·m]: ``B k2 e2`` (``COMPLIANT``)."""
        return self._B @ (line_equations.output_force_row(self.lines.line) @ self._state)

    def _step(self, dt_s: float) -> np.ndarray:
        """(5, 7) map ``[F_c, e1, e2, w1, w2, F_cmd, x3'] -> [F_c, e1, e2, w1, w2]`` over ``dt_s``, inputs held."""
        key = round(dt_s * 1e9)  # [ns]: the ticks' spacing, without its rounding noise
        step = self._steps.get(key)
        if step is None:
            block = np.zeros((7, 7))
            rows = slice(0, 5) if self.lines.compliant else slice(0, 1)  # the lag alone for rigid lines
            block[rows] = line_equations.stretch_matrix(self.lines.line, lag=True)[rows]
            step = expm(block * dt_s)[:5]
            self._steps[key] = step
        return step
