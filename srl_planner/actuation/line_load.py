"""The external impedance on a line's output and where the load cell sits in it."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..core.errors import ParameterError
from ..core.params import LoadParams

__all__ = ["LoadCase", "LoadImpedance", "check_number"]


class LoadCase(enum.StrEnum):
    """What the output pushes on."""

    BLOCKED = "blocked"  # rigid wall: x3 = x_env
    COMPLIANT = "compliant"  # Z3 = m3 s² + b3 s + k3


@dataclass(frozen=True)
class LoadImpedance:
    """External load Z3 = m3 s² + b3 s + k3 on the output [kg, N·s/m, N/m].

    Attributes:
        m3_kg: moving mass at the output (output assembly, slave piston and load) [kg], > 0.
        b3_Ns_m: load damper to the environment [N·s/m], >= 0.
        k3_N_m: load spring to the environment [N/m], >= 0.
        mass_before_load_cell_kg: part of ``m3`` on the line side of the load cell [kg],
            in [0, m3]. ``None`` (default): all of ``m3``, the bench's placement (paper
            Section IV-A: the load cell measures the interaction force between the line and
            the impedance), so it reads the spring and damper force
            ``k3 (x3 - x_env) + b3 (v3 - v_env)``; 0: it reads the force through ``k2``.

    """

    m3_kg: float
    b3_Ns_m: float
    k3_N_m: float
    mass_before_load_cell_kg: float | None = None

    def __post_init__(self) -> None:
        if self.mass_before_load_cell_kg is None and isinstance(self.m3_kg, (int, float)):
            object.__setattr__(self, "mass_before_load_cell_kg", self.m3_kg)
        checks = (
            ("m3_kg", self.m3_kg, lambda v: v > 0.0, "(0, inf)"),
            ("b3_Ns_m", self.b3_Ns_m, lambda v: v >= 0.0, "[0, inf)"),
            ("k3_N_m", self.k3_N_m, lambda v: v >= 0.0, "[0, inf)"),
        )
        for name, value, ok, allowed in checks:
            check_number(f"test_load.{name}", value, ok, allowed)
        check_number(
            "test_load.mass_before_load_cell_kg",
            self.mass_before_load_cell_kg,
            lambda v: 0.0 <= v <= self.m3_kg,
            f"[0, m3_kg = {self.m3_kg:g}]",
        )
        for f in fields(self):
            object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @classmethod
    def from_params(cls, load: LoadParams) -> LoadImpedance:
        """Build the load of a parameter set (``[test_load]``: the paper's compliant test load)."""
        return cls(m3_kg=load.m3_kg, b3_Ns_m=load.b3_Ns_m, k3_N_m=load.k3_N_m)

    def impedance(self, s: np.ndarray | complex) -> np.ndarray:
        """Z3(s) = m3 s² + b3 s + k3 [N/m] (paper eq. 7)."""
        s = np.asarray(s)
        return self.m3_kg * s**2 + self.b3_Ns_m * s + self.k3_N_m


def check_number(key: str, value: Any, ok, allowed: str) -> None:
    """``ParameterError`` naming ``key`` unless ``value`` is a finite number with ``ok(value)`` (range ``allowed``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"expected a number, got {value!r}", key=key)
    if not math.isfinite(value) or not ok(float(value)):
        raise ParameterError(f"value {value!r} is outside the allowed range {allowed}", key=key)
