"""The wall (or panel) the end-effector presses on, and the drilling that shakes it.

**Contact law** (unilateral spring-damper, :class:`WallContact`). The wall is the plane
``forward = wall_forward_m`` of the world, seen from the mount (arm-plane coordinates from the
shoulder axis) at ``wall_forward_m - mount_forward(t) - drilling(t)``: when the pelvis sways
forward the wall comes closer, and the drilling moves the panel surface toward the wearer.
With the penetration ``delta = p_forward(q) - wall`` [m] and its rate::

    f_n = max(0, k delta + b d(delta)/dt)  if delta > 0,  else 0           [N]

so the wall never pulls (a damper that would pull on a receding pad gives zero, and a pad
off the wall feels nothing). Along the wall the pad sticks by friction: a tangential spring
and damper (same ``k``, ``b``: the pad's shear compliance, assumption) to a stick point,
bounded by Coulomb ``|f_t| <= mu f_n``; beyond it the stick point slides with the pad.

**Stiffness and damping** (assumption, stated): the paper's compliant test load
``k3 = 12 000 N/m``, ``b3 = 20 N·s/m`` (Section III-B: "represents the presence of human and/or
environmental impedance"), taken as the panel + pad + wall stiffness along the normal, with
no moving mass of its own (the panel rests on the wall; its mass is the task's
``panel_mass_kg``, zero for the drilling task).

**Drilling** (:class:`DrillingVibration`, assumption): a wall-normal sinusoidal displacement of
the panel surface during ``hold`` phases, 0.2 mm at 40 Hz: 40 Hz is the rotation of a drill
at 2 400 rpm (top speed of a cordless drill's second gear), 0.2 mm the order of the
runout/chatter a twist bit transmits to a panel held by hand (the project's earlier
assumption, kept unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.params import SrlParams

__all__ = ["WallContact", "DrillingVibration", "normal_force"]


def _check(name: str, value: float, lo: float, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{name} = {value!r} must be a finite number in [{lo:g}, {hi:g}]")
    if not (lo <= value <= hi):
        raise InputError(f"{name} = {value!r} is outside the allowed range [{lo:g}, {hi:g}]")
    return float(value)


def normal_force(k_N_m: float, b_Ns_m: float, penetration_m, rate_m_s):
    """Unilateral wall force [N]: ``max(0, k delta + b delta')`` where ``delta > 0``, else 0.

    Works on floats and on arrays (broadcast).
    """
    if np.ndim(penetration_m) == 0 and np.ndim(rate_m_s) == 0:
        if penetration_m <= 0.0:
            return 0.0
        f = k_N_m * penetration_m + b_Ns_m * rate_m_s
        return f if f > 0.0 else 0.0
    delta = np.asarray(penetration_m, dtype=float)
    f = k_N_m * delta + b_Ns_m * np.asarray(rate_m_s, dtype=float)
    return np.where(delta > 0.0, np.maximum(f, 0.0), 0.0)


@dataclass(frozen=True)
class WallContact:
    """The wall's impedance and friction.

    Attributes:
        k_N_m: normal stiffness [N/m], > 0 (default: paper's k3, assumption as the panel's).
        b_Ns_m: normal damping [N·s/m], >= 0 (default: paper's b3).
        friction: Coulomb coefficient of the pad on the panel, >= 0 (the task's ``contact.friction``).
        tangential_k_N_m: shear stiffness of the pad [N/m] (``None``: equal to ``k_N_m``).
        tangential_b_Ns_m: shear damping [N·s/m] (``None``: equal to ``b_Ns_m``).

    """

    k_N_m: float = 12_000.0
    b_Ns_m: float = 20.0
    friction: float = 0.5
    tangential_k_N_m: float | None = None
    tangential_b_Ns_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_N_m", _check("contact.k_N_m", self.k_N_m, 1e-9, 1e9))
        object.__setattr__(self, "b_Ns_m", _check("contact.b_Ns_m", self.b_Ns_m, 0.0, 1e7))
        object.__setattr__(self, "friction", _check("contact.friction", self.friction, 0.0, 5.0))
        kt = self.k_N_m if self.tangential_k_N_m is None else self.tangential_k_N_m
        bt = self.b_Ns_m if self.tangential_b_Ns_m is None else self.tangential_b_Ns_m
        object.__setattr__(self, "tangential_k_N_m", _check("contact.tangential_k_N_m", kt, 0.0, 1e9))
        object.__setattr__(self, "tangential_b_Ns_m", _check("contact.tangential_b_Ns_m", bt, 0.0, 1e7))

    @classmethod
    def from_params(cls, params: SrlParams, friction: float = 0.5) -> WallContact:
        """The paper's compliant test load ``[test_load]`` (k3, b3) as the panel, without its mass."""
        t = params.test_load
        return cls(k_N_m=t.k3_N_m, b_Ns_m=t.b3_Ns_m, friction=friction)

    @property
    def sticks(self) -> bool:
        """Whether the pad can hold any tangential force (``friction > 0``)."""
        return self.friction > 0.0

    def to_json(self) -> dict:
        """``{"k_N_m", "b_Ns_m", "friction", "source"}``."""
        return {
            "k_N_m": self.k_N_m,
            "b_Ns_m": self.b_Ns_m,
            "friction": self.friction,
            "source": "assumption: the paper's compliant test load k3, b3 as the panel (no moving mass)",
        }


@dataclass(frozen=True)
class DrillingVibration:
    """Wall-normal vibration of the panel surface while the wearer drills (assumption, module docstring).

    Attributes:
        amplitude_m: displacement amplitude [m], in [0, 0.01].
        frequency_Hz: frequency [Hz], in [0, 500].

    """

    amplitude_m: float = 2e-4
    frequency_Hz: float = 40.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude_m", _check("drilling.amplitude_m", self.amplitude_m, 0.0, 0.01))
        object.__setattr__(self, "frequency_Hz", _check("drilling.frequency_Hz", self.frequency_Hz, 0.0, 500.0))

    def displacement(self, t_s) -> np.ndarray:
        """Panel surface displacement toward the wearer [m] at ``t_s`` [s] (time since drilling started)."""
        return self.amplitude_m * np.sin(2.0 * math.pi * self.frequency_Hz * np.asarray(t_s, dtype=float))

    def velocity(self, t_s) -> np.ndarray:
        """Its rate [m/s]."""
        w = 2.0 * math.pi * self.frequency_Hz
        return self.amplitude_m * w * np.cos(w * np.asarray(t_s, dtype=float))

    def acceleration(self, t_s) -> np.ndarray:
        """Its acceleration [m/s²]."""
        w = 2.0 * math.pi * self.frequency_Hz
        return -w * w * self.displacement(t_s)

    def to_json(self) -> dict:
        """``{"amplitude_m", "frequency_Hz", "source"}``."""
        return {
            "amplitude_m": self.amplitude_m,
            "frequency_Hz": self.frequency_Hz,
            "source": "assumption: drill rotation 2400 rpm, 0.2 mm panel-surface runout, during hold phases",
        }
