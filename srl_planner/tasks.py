"""Task files (``tasks/*.toml``): schema, validation and loading.

A task says where the wearer stands, where the end-effector meets the wall,
the phases of the motion and the verdict the task is expected to get. Every
key carries its unit in its name. Validation is strict: a missing key, an
unknown key, a wrong type, a non-finite number or a value out of range raises
:class:`~srl_planner.core.errors.TaskError` naming the file, the key path (e.g.
``phase[2].force_N``) and the allowed values.

Schema (``?`` marks an optional key, with its default)::

    name = "panel_hold_drilling"            # [a-z0-9_-]+
    description = "..."                     # ? ""
    controller = "force_pi"                 # ? "force_pi" | "open_loop" | "pressure_pi" | "mpc"
    [mpc]                                   # ? only with controller = "mpc" (defaults: MpcOptions)
    horizon_s = 0.2                         # ? [0.02, 1]
    knots = 20                              # ? integer [2, 60]
    rate_Hz = 100.0                         # ? [1, 1500]
    [wearer]
    wall_distance_m = 0.55                  # (0.05, 3] horizontal pelvis frame -> wall, and beyond the
                                            # shoulder axis: > mount.forward_m + 0.001 (0.121 by default)
    motion = "sway"                         # "still" | "sway" | "random" (planned sway + unplanned motion)
    sway_amplitude_m = 0.01                 # sway: [0, 0.1] forward amplitude (random: ? 0)
    sway_vertical_amplitude_m = 0.0         # ? 0, sway/random: [0, 0.1] up amplitude
    sway_frequency_Hz = 0.5                 # sway: (0, 5] (random: ? 0.5)
    random_rms_m = [0.005, 0.002]           # ? this, random only: (forward, up) RMS [0, 0.05]
    random_seed = 0                         # ? 0, random only: integer [0, 2**31)
    drilling = false                        # ? false: add the drilling vibration to tracking
    [contact]
    height_m = 1.20                         # (0, 2.5] above the ground
    friction = 0.5                          # [0, 2] Coulomb coefficient
    panel_mass_kg = 0.0                     # ? 0, [0, 50]
    [[phase]]                               # 2..20 phases: reach, press, then hold/stroke..., release?
    kind = "reach"                          # reach | press | hold | stroke | release
    duration_s = 1.0                        # [0.01, 60]
    force_N = 23.0                          # press, hold, stroke: (0, 500]
    to_height_m = 1.4                       # stroke only: (0, 2.5]
    [expect]                                # ? (plan, view, optimise); `check` calls a task without it unchecked
    feasible = true
    limits = ["joint_torque"]               # ? []: limits an infeasible task must report

Size: a task file is at most 1 MiB, ``name`` at most 64 and ``description`` at most
2000 characters; the planner's grid (``max(2, round(duration_s * knots_per_second))``
intervals per phase, release split in two) may hold at most :data:`MAX_INTERVALS`
intervals (:func:`check_task_size`, checked before anything is built).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .core.controllers import Controller, ExtraController
from .core.errors import TaskError
from .core.inputs import MAX_INPUT_BYTES, load_toml_file, shorten
from .core.limits import Limit
from .core.phases import (
    FORCE_PHASES,
    MAX_DURATION_S,
    MAX_FORCE_N,
    MAX_PHASES,
    MIN_DURATION_S,
    PHASE_RULE,
    PhaseKind,
    phase_sequence_problem,
)
from .core.table_reader import TableReader, type_name
from .mpc.options import HORIZON_RANGE_S, KNOTS_RANGE, RATE_RANGE_HZ, MpcOptions, most_knots

__all__ = [
    "Task",
    "PhaseSpec",
    "PhaseKind",
    "WearerSpec",
    "ContactSpec",
    "Expectation",
    "Controller",
    "ExtraController",
    "load_task",
    "parse_task",
    "task_files",
    "MAX_TASK_BYTES",
]


MAX_TASK_BYTES = MAX_INPUT_BYTES  # [byte] largest task file read
DEFAULT_RANDOM_RMS_M = (0.005, 0.002)  # [m] (forward, up) unplanned motion, srl_planner.mpc.disturbance


@dataclass(frozen=True)
class WearerSpec:
    """Where the wearer stands and how the pelvis moves [m, Hz].

    ``motion = "random"``: the planned sway (possibly none) plus unplanned band-limited
    random motion of RMS ``random_rms_m`` (forward, up) [m], seeded by ``random_seed``
    (:class:`srl_planner.mpc.RandomPelvisMotion`); the planner sees only the sway.
    """

    wall_distance_m: float
    motion: str
    sway_amplitude_m: float = 0.0
    sway_vertical_amplitude_m: float = 0.0
    sway_frequency_Hz: float = 0.0
    drilling: bool = False
    random_rms_m: tuple[float, float] = (0.0, 0.0)
    random_seed: int = 0


@dataclass(frozen=True)
class ContactSpec:
    """Where the end-effector meets the wall [m] and what the contact carries."""

    height_m: float
    friction: float
    panel_mass_kg: float = 0.0


@dataclass(frozen=True)
class PhaseSpec:
    """One phase: kind, duration [s], normal force [N], stroke target height [m]."""

    kind: PhaseKind
    duration_s: float
    force_N: float = 0.0
    to_height_m: float | None = None


@dataclass(frozen=True)
class Expectation:
    """The verdict a task must get: feasible or not, and which limits it must report."""

    feasible: bool
    limits: tuple[Limit, ...] = ()


@dataclass(frozen=True)
class Task:
    """A validated task file (``expect`` is ``None`` when the file has no ``[expect]`` table)."""

    name: str
    description: str
    wearer: WearerSpec
    contact: ContactSpec
    phases: tuple[PhaseSpec, ...]
    expect: Expectation | None
    controller: Controller | ExtraController = Controller.FORCE_PI
    file: str | None = None
    mpc: MpcOptions | None = None

    @property
    def duration_s(self) -> float:
        """Sum of the phase durations [s]."""
        return sum(p.duration_s for p in self.phases)

    @property
    def peak_force_N(self) -> float:
        """Largest normal force any phase asks for [N]."""
        return max((p.force_N for p in self.phases), default=0.0)


# -- validation helpers -----------------------------------------------------------------
MAX_DESCRIPTION_CHARS = 2000  # longest description accepted (the library's are < 200)
MAX_NAME_CHARS = 64  # longest task name accepted

# Keys of each table, in the order the schema above lists them.
TOP_KEYS = ("name", "description", "controller", "mpc", "wearer", "contact", "phase", "expect")
WEARER_KEYS = (
    "wall_distance_m",
    "motion",
    "sway_amplitude_m",
    "sway_vertical_amplitude_m",
    "sway_frequency_Hz",
    "random_rms_m",
    "random_seed",
    "drilling",
)
CONTACT_KEYS = ("height_m", "friction", "panel_mass_kg")
PHASE_KEYS = ("kind", "duration_s", "force_N", "to_height_m")
EXPECT_KEYS = ("feasible", "limits")
MPC_KEYS = ("horizon_s", "knots", "rate_Hz")


WALL_DISTANCE_RANGE_M = (0.05, 3.0)  # [m] wearer.wall_distance_m, lower bound open (and beyond the shoulder axis)
HEIGHT_RANGE_M = (0.0, 2.5)  # [m] contact.height_m and a stroke's to_height_m above the ground, lower bound open


def _mpc_options(raw: Any, file: str | None) -> MpcOptions:
    r = TableReader({} if raw is None else raw, file, "mpc", MPC_KEYS)
    defaults = MpcOptions()
    horizon = r.number("horizon_s", *HORIZON_RANGE_S, default=defaults.horizon_s)
    knots = r.integer("knots", *KNOTS_RANGE, default=defaults.knots)
    if knots > most_knots(horizon):
        raise r.error(
            f"{knots} knots over the {horizon:g} s horizon are {1e3 * horizon / knots:.3g} ms apart, closer than"
            f" the 1.5 kHz control tick; allowed: at most {most_knots(horizon)} for this horizon_s",
            "knots",
        )
    rate = r.number("rate_Hz", *RATE_RANGE_HZ, default=defaults.rate_Hz)
    r.finish()
    return MpcOptions(horizon_s=horizon, knots=knots, rate_Hz=rate)


def _random_rms(w: TableReader) -> tuple[float, float]:
    value = w.get("random_rms_m", False)
    if value is None:
        return DEFAULT_RANDOM_RMS_M
    ok = isinstance(value, list) and len(value) == 2
    ok = ok and all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in value)
    if not ok or not all(0.0 <= x <= 0.05 for x in value):
        raise w.error(f"expected two numbers (forward, up) in [0, 0.05] m, got {value!r}", "random_rms_m")
    return (float(value[0]), float(value[1]))


def _phases(raw: Any, file: str | None) -> tuple[PhaseSpec, ...]:
    if raw is None:
        raise TaskError("missing key: at least one [[phase]] table", file=file, key="phase")
    if not isinstance(raw, list) or not raw:
        raise TaskError(f"expected an array of [[phase]] tables, got {type_name(raw)}", file=file, key="phase")
    if len(raw) > MAX_PHASES:
        raise TaskError(f"{len(raw)} phases; at most {MAX_PHASES} allowed ({PHASE_RULE})", file=file, key="phase")
    phases: list[PhaseSpec] = []
    kinds = tuple(k.value for k in PhaseKind)
    for i, table in enumerate(raw):
        r = TableReader(table, file, f"phase[{i}]", PHASE_KEYS)
        kind = PhaseKind(r.string("kind", choices=kinds))
        duration = r.number("duration_s", MIN_DURATION_S, MAX_DURATION_S)
        to_height = None
        if kind in FORCE_PHASES:
            new_force = r.number("force_N", 0.0, MAX_FORCE_N, lo_open=True)
        else:
            r.forbid("force_N", f"in a {kind.value} phase (it starts or ends at zero force)")
            new_force = 0.0
        if kind is PhaseKind.STROKE:
            to_height = r.number("to_height_m", *HEIGHT_RANGE_M, lo_open=True)
        else:
            r.forbid("to_height_m", f"in a {kind.value} phase (only stroke moves along the wall)")
        r.finish()
        phases.append(PhaseSpec(kind=kind, duration_s=duration, force_N=new_force, to_height_m=to_height))
        # The ordering rules (srl_planner.core.phases), checked as each phase is read.
        problem = phase_sequence_problem([p.kind for p in phases], [p.force_N for p in phases])
        if problem is not None:
            raise r.error(problem[2], problem[1])
    problem = phase_sequence_problem([p.kind for p in phases], [p.force_N for p in phases], require_contact=True)
    if problem is not None:
        raise TaskError(problem[2], file=file, key="phase")
    return tuple(phases)


def _expectation(raw: Any, file: str | None) -> Expectation | None:
    if raw is None:
        return None  # optional: `check` reports a task without [expect] as unchecked
    r = TableReader(raw, file, "expect", EXPECT_KEYS)
    feasible = r.boolean("feasible")
    limits_raw = r.table.get("limits", [])
    r.used.add("limits")
    names = tuple(m.value for m in Limit)
    if not isinstance(limits_raw, list) or not all(isinstance(x, str) for x in limits_raw):
        raise r.error(f"expected an array of limit names from {', '.join(names)}", "limits")
    for x in limits_raw:
        if x not in names:
            close = difflib.get_close_matches(x, names, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise r.error(f"{shorten(repr(x), 40)} is not a limit name; {hint}allowed: {', '.join(names)}", "limits")
    if feasible and limits_raw:
        raise r.error("a feasible task reports no violated limits: remove 'limits' or set feasible = false", "limits")
    r.finish()
    return Expectation(feasible=feasible, limits=tuple(Limit(x) for x in limits_raw))


def parse_task(data: dict, file: str | None = None) -> Task:
    """Validate a task given as a parsed TOML dict (``file`` names it in errors)."""
    top = TableReader(data, file, "", TOP_KEYS)
    name = top.string("name", pattern=rf"[a-z0-9_-]{{1,{MAX_NAME_CHARS}}}", max_chars=MAX_NAME_CHARS)
    description = top.string("description", default="", max_chars=MAX_DESCRIPTION_CHARS)
    choices = tuple(c.value for c in Controller) + tuple(c.value for c in ExtraController)
    name_of_controller = top.string("controller", choices=choices, default="force_pi")
    controller = ExtraController.MPC if name_of_controller == "mpc" else Controller(name_of_controller)
    mpc = None
    if controller is ExtraController.MPC:
        mpc = _mpc_options(top.get("mpc", False), file)
    else:
        top.forbid("mpc", 'unless controller = "mpc"')
    w = TableReader(top.get("wearer", True), file, "wearer", WEARER_KEYS)
    wall = w.number("wall_distance_m", *WALL_DISTANCE_RANGE_M, lo_open=True)
    motion = w.string("motion", choices=("still", "sway", "random"))
    random_rms, random_seed = (0.0, 0.0), 0
    if motion == "sway":
        amp = w.number("sway_amplitude_m", 0.0, 0.1)
        vert = w.number("sway_vertical_amplitude_m", 0.0, 0.1, default=0.0)
        freq = w.number("sway_frequency_Hz", 0.0, 5.0, lo_open=True)
    elif motion == "random":
        amp = w.number("sway_amplitude_m", 0.0, 0.1, default=0.0)
        vert = w.number("sway_vertical_amplitude_m", 0.0, 0.1, default=0.0)
        freq = w.number("sway_frequency_Hz", 0.0, 5.0, lo_open=True, default=0.5)
        random_rms = _random_rms(w)
        random_seed = w.integer("random_seed", 0, 2**31 - 1, default=0)
    else:
        for key in ("sway_amplitude_m", "sway_vertical_amplitude_m", "sway_frequency_Hz"):
            w.forbid(key, 'with motion = "still"')
        amp = vert = freq = 0.0
    if motion != "random":
        for key in ("random_rms_m", "random_seed"):
            w.forbid(key, 'unless motion = "random"')
    drilling = w.boolean("drilling", default=False)
    w.finish()
    c = TableReader(top.get("contact", True), file, "contact", CONTACT_KEYS)
    contact = ContactSpec(
        height_m=c.number("height_m", *HEIGHT_RANGE_M, lo_open=True),
        friction=c.number("friction", 0.0, 2.0),
        panel_mass_kg=c.number("panel_mass_kg", 0.0, 50.0, default=0.0),
    )
    c.finish()
    phases = _phases(top.get("phase", True), file)
    if contact.panel_mass_kg > 0 and any(p.kind is PhaseKind.STROKE for p in phases):
        raise TaskError(
            "must be 0 in a task with a stroke (a carried panel is not slid)", file=file, key="contact.panel_mass_kg"
        )
    expect = _expectation(top.get("expect", False), file)
    top.finish()
    return Task(
        name=name,
        description=description,
        wearer=WearerSpec(wall, motion, amp, vert, freq, drilling, random_rms, random_seed),
        contact=contact,
        phases=phases,
        expect=expect,
        controller=controller,
        file=file,
        mpc=mpc,
    )


def load_task(path: str | Path) -> Task:
    """Read and validate a task file.

    Only a regular file of at most :data:`MAX_TASK_BYTES` is read (a FIFO or a device is
    refused at once); a UTF-8 byte-order mark is accepted; tables nested deeper than
    :data:`~srl_planner.core.inputs.MAX_NESTING` are refused before parsing.

    Raises:
        TaskError: one line naming the file, the key path and the allowed values.
    """
    file = str(path)
    data = load_toml_file(path, what="task file", cap_bytes=MAX_TASK_BYTES, error_cls=TaskError)
    return parse_task(data, file)


def task_files(paths: list[str | Path] | None = None) -> list[Path]:
    """Task files under ``paths`` (files or folders; default: the packaged ``tasks/``), sorted."""
    from .core.resources import tasks_dir

    found: list[Path] = []
    for p in [Path(x) for x in (paths or [tasks_dir()])]:
        if p.is_dir():
            found.extend(sorted(p.glob("*.toml")))
        else:
            found.append(p)
    return found
