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

**Drilling** (:class:`DrillingVibration`, assumption with its rationale): a wall-normal
sinusoidal motion of the panel surface during ``hold`` phases, stated as an acceleration
amplitude at the pad at the drill's rotation frequency:

* frequency: the bit's rotation, ``DRILL_SPEED_RPM`` = 1 800 rpm (assumption: the top of the
  second gear of a typical 18 V cordless drill-driver, declared no-load speeds 0-450 /
  0-1 800 rpm) -> 30 Hz; the imbalance and runout of bit and chuck act once a revolution;
* amplitude: the vibration declared for drilling at the drill's HANDLE (EN 62841-2-1 /
  ISO 28927-type declarations of cordless drills: ``a_h,D`` = 2.5 m/s², frequency-weighted rms
  vector sum; also the daily exposure action value of the EU directive 2002/44/EC), taken off
  the ISO 5349-1 hand-arm weighting ``W_h`` at 30 Hz (|W_h| = 0.55, :func:`hand_arm_weighting`:
  the declaration discounts 30 Hz by that factor) -> 4.6 m/s² rms unweighted, all of it put on
  the wall normal (conservative), -> 6.5 m/s² peak of a sinusoid. The panel, pressed onto the
  wall and carrying the drill's reaction into it, moves less than the handle; the handle's
  value is used unchanged as an upper bound for the pad (no transmissibility is claimed).
  Displacement ``a / (2 pi f)^2`` = 0.18 mm.

``benchmarks/bench_drilling.py`` prints the band against the frequency and the acceleration
amplitude per controller (what the paper's ±2 N implies for the source).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError, ParameterError
from ..core.params import SrlParams

__all__ = [
    "WallContact",
    "DrillingVibration",
    "normal_force",
    "hand_arm_weighting",
    "DRILL_SPEED_RPM",
    "DRILL_FREQUENCY_HZ",
    "DECLARED_HANDLE_VIBRATION_M_S2",
    "PAD_ACCELERATION_M_S2",
]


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
        if not t.k3_N_m > 0.0:  # the bench takes k3 = 0 (no static force); the arm's panel cannot
            raise ParameterError(
                f"k3_N_m = {t.k3_N_m!r} N/m: the arm's panel contact is the test load's spring and needs k3 > 0"
                " (allowed for the arm: (0, 1e9] N/m)",
                file=params.source_file,
                key="test_load.k3_N_m",
            )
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


def hand_arm_weighting(frequency_Hz) -> np.ndarray:
    """``|W_h(f)|`` of ISO 5349-1 (hand-arm vibration weighting, the filter of ISO 8041).

    Band limiting (2nd-order Butterworth high pass at ``f1 = 10^0.8`` = 6.31 Hz, low pass at
    ``f2 = 10^3.1`` = 1 258.9 Hz) times the acceleration-velocity transition
    ``(1 + s/w3) / (1 + s/(Q4 w4) + s²/w4²)`` with ``f3 = f4 = 100 / (2 pi)`` = 15.915 Hz,
    ``Q4 = 0.64`` (ISO 8041 parameters). Gives 0.89 at 16 Hz, 0.55 at 30 Hz, 0.52 at 31.5 Hz;
    proportional to 1/f (a velocity weighting) well above 16 Hz.
    """
    s = 2j * math.pi * np.asarray(frequency_Hz, dtype=float)
    w1, w2, w4 = (2.0 * math.pi * f for f in (10.0**0.8, 10.0**3.1, 100.0 / (2.0 * math.pi)))
    high = s * s / (s * s + math.sqrt(2.0) * w1 * s + w1 * w1)
    low = 1.0 / (1.0 + math.sqrt(2.0) * s / w2 + (s / w2) ** 2)
    transition = (1.0 + s / w4) / (1.0 + s / (0.64 * w4) + (s / w4) ** 2)
    return np.abs(high * low * transition)


DRILL_SPEED_RPM = 1800.0  # [rpm] top of a cordless drill-driver's second gear (assumption, module docstring)
DRILL_FREQUENCY_HZ = DRILL_SPEED_RPM / 60.0  # [Hz] once a revolution: 30 Hz
DECLARED_HANDLE_VIBRATION_M_S2 = 2.5  # [m/s²] weighted rms at the handle, drilling (EN 62841-2-1 declarations)
PAD_ACCELERATION_M_S2 = (
    math.sqrt(2.0) * DECLARED_HANDLE_VIBRATION_M_S2 / float(hand_arm_weighting(DRILL_FREQUENCY_HZ))
)  # [m/s²] peak at the pad: the handle's, unweighted, as an upper bound (module docstring): 6.5 m/s²


@dataclass(frozen=True)
class DrillingVibration:
    """Wall-normal vibration of the panel surface while the wearer drills (assumption, module docstring).

    Attributes:
        amplitude_m: displacement amplitude [m], in [0, 0.01] (default: ``PAD_ACCELERATION_M_S2``
            at ``DRILL_FREQUENCY_HZ``, 0.18 mm).
        frequency_Hz: frequency [Hz], in [0, 500] (default: ``DRILL_FREQUENCY_HZ``, 30 Hz).

    """

    amplitude_m: float = PAD_ACCELERATION_M_S2 / (2.0 * math.pi * DRILL_FREQUENCY_HZ) ** 2
    frequency_Hz: float = DRILL_FREQUENCY_HZ

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude_m", _check("drilling.amplitude_m", self.amplitude_m, 0.0, 0.01))
        object.__setattr__(self, "frequency_Hz", _check("drilling.frequency_Hz", self.frequency_Hz, 0.0, 500.0))

    @classmethod
    def from_acceleration(cls, acceleration_m_s2: float, frequency_Hz: float) -> DrillingVibration:
        """A vibration of peak acceleration ``acceleration_m_s2`` [m/s²] at ``frequency_Hz`` [Hz] (> 0)."""
        f = _check("drilling.frequency_Hz", frequency_Hz, 1e-3, 500.0)
        a = _check("drilling.acceleration_m_s2", acceleration_m_s2, 0.0, 1e4)
        return cls(amplitude_m=a / (2.0 * math.pi * f) ** 2, frequency_Hz=f)

    @property
    def acceleration_m_s2(self) -> float:
        """Peak acceleration of the panel surface [m/s²]."""
        return self.amplitude_m * (2.0 * math.pi * self.frequency_Hz) ** 2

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
        """``{"amplitude_m", "frequency_Hz", "acceleration_m_s2", "source"}``."""
        return {
            "amplitude_m": self.amplitude_m,
            "frequency_Hz": self.frequency_Hz,
            "acceleration_m_s2": self.acceleration_m_s2,
            "source": (
                "assumption: bit rotation at 1800 rpm (30 Hz); the drill handle's declared 2.5 m/s2 "
                "(weighted rms) unweighted by ISO 5349-1 W_h and taken as the pad's peak acceleration "
                "(upper bound), during hold phases"
            ),
        }
