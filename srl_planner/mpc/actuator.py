"""The four actuation lines as the MPC models them: rigid below their modes, behind the clutch lag.

The coupled plant (:mod:`srl_planner.simulation.plant`) has each cylinder's full Table 1 line
(``m1``, ``m2``, ``b1``, ``b2``, ``k1``, ``k2``) on the joint pulley, the output at
``x3 = (B^T q)_i`` with ``B`` the chain's (2, 4) map from cylinder forces to joint torques
(:attr:`~srl_planner.actuation.hydraulics.HydraulicChain.B`, the pulley radii with their signs).
Below the line modes (67-88 Hz on the arm, above the MPC's 50 Hz Nyquist) the springs
``k1``, ``k2`` are rigid, ``x1 = x2 = x3``, and the line adds to the arm

* inertia ``(m1 + m2) B B^T`` [kg·m²] (kinetic energy ``1/2 (m1 + m2) |B^T qdot|²``),
* viscous damping ``(b1 + b2) B B^T`` [N·m·s/rad] (both dampers to ground move with the output),

while the clutch force reaches the pulley through the magnetic lag
``tau_c F_c' = F_cmd - F_c`` (10 ms, Table 1). ``B B^T`` is diagonal (each cylinder drives
one joint): with the paper's values 0.0102 kg·m² and 0.296 N·m·s/rad on the shoulder,
0.0042 kg·m² and 0.121 N·m·s/rad on the elbow (the arm's own inertia is 0.177 and
0.038 kg·m²). The inertia enters Pinocchio as ``model.armature`` (CRBA adds it to the
diagonal of ``M``, RNEA adds ``armature * a``, ABA and ``computeRNEADerivatives``' ``M`` follow;
its ``dtau/dq`` and ``dtau/dv`` do not change), the damping as ``-D v``.

:meth:`LineActuator.ideal` is the actuator of ``PlantOptions(ideal_lines=True)``: massless,
undamped lines that apply the command at once (``F_c = F_cmd``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..actuation.hydraulics import HydraulicChain
from ..core.errors import InputError
from ..core.params import SrlParams
from ..model.arm import Arm

__all__ = ["LineActuator", "ArmWithLines"]


@dataclass(frozen=True)
class LineActuator:
    """The lines of one design as a rigid load on the joints and a clutch lag (module docstring).

    Attributes:
        torque_map_m: ``B`` (2 rows of 4) [m]: joint torque per cylinder force.
        moving_mass_kg: ``m1 + m2`` of one line, reflected to the output [kg] (Table 1).
        damping_Ns_m: ``b1 + b2`` of one line, reflected to the output [N·s/m] (Table 1).
        clutch_time_constant_s: ``tau_c`` [s] (Table 1); 0: the command is applied at once.
    """

    torque_map_m: tuple[tuple[float, ...], ...]
    moving_mass_kg: float
    damping_Ns_m: float
    clutch_time_constant_s: float

    def __post_init__(self) -> None:
        for name in ("moving_mass_kg", "damping_Ns_m", "clutch_time_constant_s"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0.0):
                raise InputError(f"LineActuator.{name} = {value!r} must be finite and >= 0")
        if np.shape(self.torque_map_m) != (2, 4):
            raise InputError(f"LineActuator.torque_map_m must be 2 rows of 4, got shape {np.shape(self.torque_map_m)}")

    @classmethod
    def from_params(cls, params: SrlParams, *, ideal: bool = False) -> LineActuator:
        """The Table 1 lines of ``params`` on its chain's pulleys; ``ideal``: applied at once, massless."""
        B = HydraulicChain.from_params(params).B
        line = params.line
        return cls(
            torque_map_m=tuple(tuple(float(x) for x in row) for row in B),
            moving_mass_kg=0.0 if ideal else line.m1_kg + line.m2_kg,
            damping_Ns_m=0.0 if ideal else line.b1_Ns_m + line.b2_Ns_m,
            clutch_time_constant_s=0.0 if ideal else line.clutch_time_constant_s,
        )

    @property
    def B(self) -> np.ndarray:
        """(2, 4) joint torque per cylinder force [m]."""
        return np.array(self.torque_map_m, dtype=float)

    @property
    def ideal(self) -> bool:
        """Whether the command is applied at once (no lag)."""
        return self.clutch_time_constant_s == 0.0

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

    def line_torque_Nm(self, tau_Nm: np.ndarray, v_rad_s: np.ndarray, a_rad_s2: np.ndarray) -> np.ndarray:
        """Joint torques the lines must deliver [N·m] for the arm to get ``tau_Nm`` at ``v``, ``a`` (..., 2).

        ``tau + (m1 + m2) B B^T a + (b1 + b2) B B^T v``: the plan's torques plus what the moving
        lines take (rows broadcast: (K, 2) arrays for a trajectory).
        """
        return (
            np.asarray(tau_Nm, dtype=float)
            + np.asarray(a_rad_s2, dtype=float) @ self.inertia_kg_m2.T
            + np.asarray(v_rad_s, dtype=float) @ self.damping_Nms_rad.T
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
        inertia = lines.inertia_kg_m2
        self.model.armature = np.diag(inertia).copy()  # B B^T is diagonal: one cylinder pair per joint
        self.data = self.model.createData()
        self.ee_frame_id = arm.ee_frame_id
        self.damping = lines.damping_Nms_rad
