"""Physical parameters of the arm, its actuation and its mount, loaded from ``robots/*.toml``.

Each value in the TOML file is a table ``{value = ..., source = ..., note = ...}``
where ``source`` is ``"paper"``, ``"derived"`` or ``"assumption"`` (the
provenance). Everything is SI; the unit is in the key name. Values are validated
on load: a missing key, an unknown key, a non-finite number or a value outside
its physical range raises :class:`~srl_planner.core.errors.ParameterError` naming the
file, the key, the value and the allowed range. The ranges (each section's ``RANGES``) are those
of a wearable arm and its hydrostatic lines, about three decades either side of the paper's
values where the physics allows (an assumption): beyond them a value is a typo or a unit slip
(a 1e-300 m² piston, a 1 MHz controller), and the solvers and simulations would run on numbers
they cannot resolve, or for hours. Derived quantities (joint pulley
radii, working pressure) are properties, never stored twice.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from .errors import ParameterError
from .inputs import load_toml_file
from .resources import robots_dir

__all__ = [
    "ArmParams",
    "LimitParams",
    "MountParams",
    "HydraulicParams",
    "LineParams",
    "LoadParams",
    "SrlParams",
    "Provenance",
    "load_params",
    "DEFAULT_PARAMS_FILE",
    "ENTRY_KEYS",
    "check_entry",
]

DEFAULT_PARAMS_FILE = "srl_2dof.toml"
SOURCES = ("paper", "derived", "assumption")
_MASS_SUM_TOLERANCE_KG = 1e-6


@dataclass(frozen=True)
class Provenance:
    """Where one value comes from: ``source`` in {paper, derived, assumption} and a note."""

    source: str
    note: str = ""


ENTRY_KEYS = ("value", "source", "note")  # the keys of one value's table in a parameter file


def check_entry(entry: dict, *, file: str | None, key: str) -> None:
    """A value's table ``{value = ..., source = ..., note = ...}`` has its value and no other key.

    Raises:
        ParameterError: ``value`` is missing, or a key other than :data:`ENTRY_KEYS` is there (named).
    """
    if "value" not in entry:
        raise ParameterError("missing 'value'", file=file, key=key)
    odd = sorted(set(entry) - set(ENTRY_KEYS))
    if odd:
        raise ParameterError(f"unknown key; allowed: {', '.join(ENTRY_KEYS)}", file=file, key=f"{key}.{odd[0]}")


# A range is (lower, upper, lower_inclusive); upper is inclusive.
_Range = tuple[float, float, bool]
_POSITIVE: _Range = (0.0, math.inf, False)
_NON_NEGATIVE: _Range = (0.0, math.inf, True)
_ANY: _Range = (-math.inf, math.inf, True)


def _describe(bounds: _Range) -> str:
    lo, hi, lo_inclusive = bounds
    left = "[" if lo_inclusive else "("
    return f"{left}{lo:g}, {hi:g}]"


def _in_range(value: float, bounds: _Range) -> bool:
    lo, hi, lo_inclusive = bounds
    return (value >= lo if lo_inclusive else value > lo) and value <= hi


class _Section:
    """Mixin: validation of a frozen parameter section from its ``RANGES`` table."""

    SECTION: ClassVar[str]
    RANGES: ClassVar[dict[str, _Range]]

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            bounds = self.RANGES.get(f.name, _ANY)
            key = f"{self.SECTION}.{f.name}"
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"expected a number, got {value!r}", key=key)
            if not math.isfinite(value):
                raise ParameterError(f"value {value!r} is not finite; allowed {_describe(bounds)}", key=key)
            if not _in_range(float(value), bounds):
                raise ParameterError(f"value {value:g} is outside the allowed range {_describe(bounds)}", key=key)
            object.__setattr__(self, f.name, float(value))


@dataclass(frozen=True)
class ArmParams(_Section):
    """Geometry and masses of the two links [m, kg]. Centres of mass at mid-link."""

    SECTION: ClassVar[str] = "arm"
    RANGES: ClassVar[dict[str, _Range]] = {
        "link1_length_m": (0.05, 2.0, True),
        "link2_length_m": (0.05, 2.0, True),
        "link1_mass_kg": (0.01, 50.0, True),
        "link2_mass_kg": (0.01, 50.0, True),
        "mount_mass_kg": (0.0, 50.0, True),
        "total_mass_kg": (0.02, 150.0, True),
        "link_radius_m": (0.001, 0.2, True),
    }
    link1_length_m: float
    link2_length_m: float
    link1_mass_kg: float
    link2_mass_kg: float
    mount_mass_kg: float
    total_mass_kg: float
    link_radius_m: float

    def __post_init__(self) -> None:
        super().__post_init__()
        parts = self.link1_mass_kg + self.link2_mass_kg + self.mount_mass_kg
        if abs(parts - self.total_mass_kg) > _MASS_SUM_TOLERANCE_KG:
            raise ParameterError(
                f"link1 + link2 + mount masses = {parts:g} kg but total_mass_kg = {self.total_mass_kg:g} kg;"
                " make them agree",
                key="arm.total_mass_kg",
            )


@dataclass(frozen=True)
class LimitParams(_Section):
    """Joint torque [N·m], range [deg] and velocity [rad/s] limits."""

    SECTION: ClassVar[str] = "limits"
    RANGES: ClassVar[dict[str, _Range]] = {
        "shoulder_torque_Nm": _POSITIVE,
        "elbow_torque_Nm": _POSITIVE,
        "shoulder_lower_deg": (-180.0, 180.0, True),
        "shoulder_upper_deg": (-180.0, 180.0, True),
        "elbow_lower_deg": (-180.0, 180.0, True),
        "elbow_upper_deg": (-180.0, 180.0, True),
        "shoulder_velocity_rad_s": _POSITIVE,
        "elbow_velocity_rad_s": _POSITIVE,
    }
    shoulder_torque_Nm: float
    elbow_torque_Nm: float
    shoulder_lower_deg: float
    shoulder_upper_deg: float
    elbow_lower_deg: float
    elbow_upper_deg: float
    shoulder_velocity_rad_s: float
    elbow_velocity_rad_s: float

    def __post_init__(self) -> None:
        super().__post_init__()
        for joint in ("shoulder", "elbow"):
            lo, hi = getattr(self, f"{joint}_lower_deg"), getattr(self, f"{joint}_upper_deg")
            if not lo < hi:
                raise ParameterError(
                    f"{joint}_lower_deg = {lo:g} must be below {joint}_upper_deg = {hi:g}",
                    key=f"limits.{joint}_lower_deg",
                )

    @property
    def torque_Nm(self) -> tuple[float, float]:
        """(shoulder, elbow) torque limits [N·m]."""
        return (self.shoulder_torque_Nm, self.elbow_torque_Nm)

    @property
    def lower_rad(self) -> tuple[float, float]:
        """(shoulder, elbow) lower joint limits [rad]."""
        return (math.radians(self.shoulder_lower_deg), math.radians(self.elbow_lower_deg))

    @property
    def upper_rad(self) -> tuple[float, float]:
        """(shoulder, elbow) upper joint limits [rad]."""
        return (math.radians(self.shoulder_upper_deg), math.radians(self.elbow_upper_deg))

    @property
    def range_rad(self) -> tuple[float, float]:
        """(shoulder, elbow) range of motion [rad]: 115° and 180° by default (paper)."""
        return tuple(hi - lo for lo, hi in zip(self.lower_rad, self.upper_rad, strict=False))  # type: ignore[return-value]

    @property
    def velocity_rad_s(self) -> tuple[float, float]:
        """(shoulder, elbow) velocity limits [rad/s]."""
        return (self.shoulder_velocity_rad_s, self.elbow_velocity_rad_s)


@dataclass(frozen=True)
class MountParams(_Section):
    """Shoulder axis position relative to the human model's pelvis frame [m]."""

    SECTION: ClassVar[str] = "mount"
    RANGES: ClassVar[dict[str, _Range]] = {
        "forward_m": (-0.5, 0.5, True),
        "right_m": (-0.5, 0.5, True),
        "up_m": (-0.5, 0.5, True),
    }
    forward_m: float
    right_m: float
    up_m: float


@dataclass(frozen=True)
class HydraulicParams(_Section):
    """Static chain from joint to clutch: cylinders, pressures, clutch and motor."""

    SECTION: ClassVar[str] = "hydraulics"
    RANGES: ClassVar[dict[str, _Range]] = {
        "slave_stroke_m": (1e-3, 1.0, True),
        "slave_area_m2": (1e-6, 1e-2, True),  # 1 mm² to 100 cm² (the paper's 6.7 cm²)
        "master_area_m2": (1e-6, 1e-2, True),
        "pressure_rating_Pa": (1e4, 1e8, True),
        "min_pressure_Pa": (0.0, 1e8, True),
        "clutch_pulley_radius_m": (1e-3, 0.1, True),
        "clutch_torque_max_Nm": (1e-3, 1e3, True),
        "clutch_current_max_A": (1e-3, 100.0, True),
        "motor_torque_max_Nm": (1e-3, 1e3, True),
    }
    slave_stroke_m: float
    slave_area_m2: float
    master_area_m2: float
    pressure_rating_Pa: float
    min_pressure_Pa: float
    clutch_pulley_radius_m: float
    clutch_torque_max_Nm: float
    clutch_current_max_A: float
    motor_torque_max_Nm: float

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.min_pressure_Pa < self.pressure_rating_Pa:
            raise ParameterError(
                f"min_pressure_Pa = {self.min_pressure_Pa:g} must be below pressure_rating_Pa ="
                f" {self.pressure_rating_Pa:g}",
                key="hydraulics.min_pressure_Pa",
            )


@dataclass(frozen=True)
class LineParams(_Section):
    """Table 1 of the paper: lumped actuation-line model, reflected to the output [SI]."""

    SECTION: ClassVar[str] = "line"
    RANGES: ClassVar[dict[str, _Range]] = {
        "m1_kg": (1e-3, 1e3, True),
        "k1_N_m": (1e2, 1e9, True),
        "b1_Ns_m": (0.0, 1e5, True),
        "m2_kg": (1e-3, 1e3, True),
        "k2_N_m": (1e2, 1e9, True),
        "b2_Ns_m": (0.0, 1e5, True),
        "clutch_time_constant_s": (1e-4, 1.0, True),
        "controller_rate_Hz": (10.0, 2e4, True),  # the simulations tick at this rate: 1.5 kHz in the paper
    }
    m1_kg: float
    k1_N_m: float
    b1_Ns_m: float
    m2_kg: float
    k2_N_m: float
    b2_Ns_m: float
    clutch_time_constant_s: float
    controller_rate_Hz: float


@dataclass(frozen=True)
class LoadParams(_Section):
    """External impedance Z3 = m3 s² + b3 s + k3 (the paper's compliant test load)."""

    SECTION: ClassVar[str] = "test_load"
    RANGES: ClassVar[dict[str, _Range]] = {
        "m3_kg": (1e-3, 1e3, True),
        "k3_N_m": (0.0, 1e9, True),
        "b3_Ns_m": (0.0, 1e5, True),
    }
    m3_kg: float
    k3_N_m: float
    b3_Ns_m: float


_SECTIONS: dict[str, type[_Section]] = {
    "arm": ArmParams,
    "limits": LimitParams,
    "mount": MountParams,
    "hydraulics": HydraulicParams,
    "line": LineParams,
    "test_load": LoadParams,
}


@dataclass(frozen=True)
class SrlParams:
    """All parameters of one arm design, with the provenance of each value.

    Derived quantities are properties; change a design with :meth:`with_overrides`.
    """

    arm: ArmParams
    limits: LimitParams
    mount: MountParams
    hydraulics: HydraulicParams
    line: LineParams
    test_load: LoadParams
    provenance: dict[str, Provenance] = field(default_factory=dict, compare=False, repr=False)
    source_file: str | None = field(default=None, compare=False)

    @classmethod
    def default(cls) -> SrlParams:
        """Parameters from the packaged ``robots/srl_2dof.toml``."""
        return load_params(robots_dir() / DEFAULT_PARAMS_FILE)

    # -- derived --------------------------------------------------------------
    @property
    def joint_pulley_radius_m(self) -> tuple[float, float]:
        """(shoulder, elbow) joint pulley radius [m] = slave stroke / joint range [rad] (derived).

        44 mm / 115° = 21.9 mm and 44 mm / 180° = 14.0 mm with the paper's values.
        """
        stroke = self.hydraulics.slave_stroke_m
        return tuple(stroke / r for r in self.limits.range_rad)  # type: ignore[return-value]

    @property
    def working_pressure_Pa(self) -> tuple[float, float]:
        """(shoulder, elbow) line pressure [Pa] at the rated joint torque, preload ignored (derived)."""
        area = self.hydraulics.slave_area_m2
        return tuple(tau / r / area for tau, r in zip(self.limits.torque_Nm, self.joint_pulley_radius_m, strict=False))  # type: ignore[return-value]

    def with_overrides(self, overrides: dict[str, float]) -> SrlParams:
        """A copy with values replaced, e.g. ``{"arm.link1_length_m": 0.5}``; re-validated.

        Raises:
            ParameterError: unknown key or a value outside its range.
        """
        sections = {name: getattr(self, name) for name in _SECTIONS}
        changes: dict[str, dict[str, float]] = {}
        for dotted, value in overrides.items():
            section, _, key = dotted.partition(".")
            if section not in _SECTIONS or key not in {f.name for f in dataclasses.fields(_SECTIONS[section])}:
                raise ParameterError(f"unknown parameter; known: {', '.join(_all_keys())}", key=dotted)
            changes.setdefault(section, {})[key] = value
        for section, values in changes.items():
            sections[section] = dataclasses.replace(sections[section], **values)
        provenance = dict(self.provenance)
        for dotted in overrides:
            provenance[dotted] = Provenance("assumption", "overridden in code")
        return SrlParams(**sections, provenance=provenance, source_file=self.source_file)  # type: ignore[arg-type]


def _all_keys() -> list[str]:
    return [f"{s}.{f.name}" for s, cls in _SECTIONS.items() for f in dataclasses.fields(cls)]


def _read_toml(path: Path) -> dict[str, Any]:
    """The parameter file's TOML: a regular file of at most 1 MiB only (no FIFO, device or folder)."""
    return load_toml_file(path, what="parameter file", error_cls=ParameterError)


def load_params(path: str | Path) -> SrlParams:
    """Load and validate a parameter file (format: ``robots/srl_2dof.toml``).

    Raises:
        ParameterError: naming the file, the key, the value and the allowed range.
    """
    path = Path(path)
    data = _read_toml(path)
    file = str(path)
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"unknown section; allowed: {', '.join(_SECTIONS)}", file=file, key=unknown[0])
    sections: dict[str, _Section] = {}
    provenance: dict[str, Provenance] = {}
    for name, cls in _SECTIONS.items():
        table = data.get(name)
        if not isinstance(table, dict):
            raise ParameterError("missing section", file=file, key=name)
        fields = [f.name for f in dataclasses.fields(cls)]
        extra = sorted(set(table) - set(fields))
        if extra:
            raise ParameterError(f"unknown key; allowed: {', '.join(fields)}", file=file, key=f"{name}.{extra[0]}")
        values: dict[str, Any] = {}
        for key in fields:
            dotted = f"{name}.{key}"
            entry = table.get(key)
            if entry is None:
                raise ParameterError("missing key", file=file, key=dotted)
            if isinstance(entry, dict):
                check_entry(entry, file=file, key=dotted)
                source = entry.get("source", "")
                if source not in SOURCES:
                    raise ParameterError(
                        f"source {source!r} not one of {', '.join(SOURCES)}", file=file, key=f"{dotted}.source"
                    )
                provenance[dotted] = Provenance(source, str(entry.get("note", "")))
                values[key] = entry["value"]
            else:
                raise ParameterError(
                    'expected a table {value = ..., source = "paper|derived|assumption"}', file=file, key=dotted
                )
        try:
            sections[name] = cls(**values)
        except ParameterError as exc:
            raise ParameterError(str(exc), file=file, key=None) from None
    return SrlParams(**sections, provenance=provenance, source_file=file)  # type: ignore[arg-type]
