"""Task files (``tasks/*.toml``): schema, validation and loading.

A task says where the wearer stands, where the end-effector meets the wall,
the phases of the motion and the verdict the task is expected to get. Every
key carries its unit in its name. Validation is strict: a missing key, an
unknown key, a wrong type, a non-finite number or a value out of range raises
:class:`~srl_planner.errors.TaskError` naming the file, the key path (e.g.
``phase[2].force_N``) and the allowed values.

Schema (``?`` marks an optional key, with its default)::

    name = "panel_hold_drilling"            # [a-z0-9_-]+
    description = "..."                     # ? ""
    controller = "force_pi"                 # ? "force_pi" | "open_loop" | "pressure_pi"
    [wearer]
    wall_distance_m = 0.55                  # (0.05, 3] horizontal pelvis frame -> wall, and beyond the
                                            # shoulder axis: > mount.forward_m + 0.001 (0.121 by default)
    motion = "sway"                         # "still" | "sway"
    sway_amplitude_m = 0.01                 # sway only: [0, 0.1] forward amplitude
    sway_vertical_amplitude_m = 0.0         # ? 0, sway only: [0, 0.1] up amplitude
    sway_frequency_Hz = 0.5                 # sway only: (0, 5]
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
import enum
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .actuation.force_control import Controller
from .errors import TaskError
from .feasibility import Limit
from .inputs import MAX_INPUT_BYTES, load_toml_file, shorten

__all__ = [
    "Task",
    "PhaseSpec",
    "PhaseKindName",
    "WearerSpec",
    "ContactSpec",
    "Expectation",
    "Controller",
    "load_task",
    "parse_task",
    "task_files",
    "task_intervals",
    "check_task_size",
    "check_task_for_design",
    "MAX_TASK_BYTES",
    "MAX_INTERVALS",
    "DEFAULT_KNOTS_PER_SECOND",
]


class PhaseKindName(enum.StrEnum):
    """Phase kinds of a task file."""

    REACH = "reach"
    PRESS = "press"
    HOLD = "hold"
    STROKE = "stroke"
    RELEASE = "release"


@dataclass(frozen=True)
class WearerSpec:
    """Where the wearer stands and how the pelvis moves [m, Hz]."""

    wall_distance_m: float
    motion: str
    sway_amplitude_m: float = 0.0
    sway_vertical_amplitude_m: float = 0.0
    sway_frequency_Hz: float = 0.0
    drilling: bool = False


@dataclass(frozen=True)
class ContactSpec:
    """Where the end-effector meets the wall [m] and what the contact carries."""

    height_m: float
    friction: float
    panel_mass_kg: float = 0.0


@dataclass(frozen=True)
class PhaseSpec:
    """One phase: kind, duration [s], normal force [N], stroke target height [m]."""

    kind: PhaseKindName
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
    controller: Controller = Controller.FORCE_PI
    file: str | None = None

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

_UNITS = {"_m": "m", "_s": "s", "_N": "N", "_kg": "kg", "_Hz": "Hz"}

# Keys of each table, in the order the schema above lists them.
TOP_KEYS = ("name", "description", "controller", "wearer", "contact", "phase", "expect")
WEARER_KEYS = (
    "wall_distance_m",
    "motion",
    "sway_amplitude_m",
    "sway_vertical_amplitude_m",
    "sway_frequency_Hz",
    "drilling",
)
CONTACT_KEYS = ("height_m", "friction", "panel_mass_kg")
PHASE_KEYS = ("kind", "duration_s", "force_N", "to_height_m")
EXPECT_KEYS = ("feasible", "limits")


def _unit(name: str) -> str:
    """The unit a key's name carries (``duration_s`` -> ``"s"``), or ``""``."""
    return next((u for suffix, u in _UNITS.items() if name.endswith(suffix)), "")


def _key_text(name: Any) -> str:
    """A key as it may appear in a one-line message (quoted and shortened unless it is a bare key)."""
    text = str(name)
    if re.fullmatch(r"[A-Za-z0-9_-]{1,64}", text):
        return text
    return '"' + shorten(text, 40) + '"'


def _show(value: Any) -> str:
    """A value as it may appear in a one-line message."""
    return shorten(repr(value), 40)


def _num(value: int | float) -> str:
    """``value`` formatted with ``:g``; integers too large for a float are shortened, not converted."""
    if isinstance(value, int) and abs(value) > 10**15:
        return shorten(str(value), 24)
    return f"{float(value):g}"


class _Reader:
    """Reads one table, tracking the key path and the keys used.

    ``known`` lists the keys the table may hold: any other key is reported at once as
    unknown, with the closest known key when one is close (a misspelling).
    """

    def __init__(self, table: Any, file: str | None, path: str, known: tuple[str, ...] = ()):
        self.file = file
        self.path = path
        if not isinstance(table, dict):
            raise self.error(f"expected a table, got {_type_name(table)}")
        self.table = table
        self.used: set[str] = set()
        if known:
            for name in table:
                if name not in known:
                    raise self.error(_unknown_key_message(name, known), name)

    def key(self, name: str) -> str:
        return f"{self.path}.{_key_text(name)}" if self.path else _key_text(name)

    def error(self, message: str, name: str | None = None) -> TaskError:
        return TaskError(message, file=self.file, key=self.key(name) if name else (self.path or None))

    def _get(self, name: str, required: bool):
        self.used.add(name)
        if name not in self.table:
            if required:
                raise self.error("missing key", name)
            return None
        return self.table[name]

    def number(
        self,
        name: str,
        lo: float,
        hi: float,
        *,
        lo_open: bool = False,
        default: float | None = None,
        required: bool = True,
    ) -> float:
        value = self._get(name, required and default is None)
        unit = _unit(name)
        allowed = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]{' ' + unit if unit else ''}"
        if value is None:
            return default  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"expected a number in {allowed}, got {_type_name(value)} {_show(value)}", name)
        if isinstance(value, float) and not math.isfinite(value):
            raise self.error(f"value {value!r} is not finite; allowed {allowed}", name)
        if value < lo or value > hi or (lo_open and value == lo):
            raise self.error(f"value {_num(value)} is outside the allowed range {allowed}", name)
        return float(value)

    def string(
        self,
        name: str,
        *,
        choices: tuple[str, ...] | None = None,
        pattern: str | None = None,
        default: str | None = None,
        max_chars: int = MAX_DESCRIPTION_CHARS,
    ) -> str:
        value = self._get(name, default is None)
        if value is None:
            return default  # type: ignore[return-value]
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {_type_name(value)} {_show(value)}", name)
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(f"{_show(value)} is not one of {', '.join(map(repr, choices))}{hint}", name)
        if len(value) > max_chars:
            raise self.error(f"{len(value)} characters; at most {max_chars} allowed", name)
        if pattern is not None and not re.fullmatch(pattern, value):
            raise self.error(f"{_show(value)} does not match {pattern}", name)
        return value

    def boolean(self, name: str, *, default: bool | None = None) -> bool:
        value = self._get(name, default is None)
        if value is None:
            return default  # type: ignore[return-value]
        if not isinstance(value, bool):
            raise self.error(f"expected true or false, got {_type_name(value)} {_show(value)}", name)
        return value

    def forbid(self, name: str, reason: str) -> None:
        if name in self.table:
            raise self.error(f"not allowed {reason}", name)
        self.used.add(name)

    def finish(self) -> None:
        extra = [k for k in self.table if k not in self.used]
        if extra:
            raise self.error(_unknown_key_message(extra[0], tuple(sorted(self.used))), extra[0])


def _unknown_key_message(name: Any, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean {close[0]!r}?"
    return f"unknown key; allowed here: {', '.join(sorted(known))}"


def _type_name(value: Any) -> str:
    return {bool: "boolean", int: "integer", float: "number", str: "string", list: "array", dict: "table"}.get(
        type(value), type(value).__name__
    )


_CONTACT_KINDS = (PhaseKindName.HOLD, PhaseKindName.STROKE, PhaseKindName.PRESS, PhaseKindName.RELEASE)
MAX_FORCE_N = 500.0  # [N] input sanity bound, far above the arm's capability
MIN_DURATION_S = 0.01  # [s] shortest phase
MAX_PHASES = 20
PHASE_RULE = (
    "phases run: reach, press, then any number of hold or stroke at the press force, and optionally a release last"
)


def _phases(raw: Any, file: str | None) -> tuple[PhaseSpec, ...]:
    if raw is None:
        raise TaskError("missing key: at least one [[phase]] table", file=file, key="phase")
    if not isinstance(raw, list) or not raw:
        raise TaskError(f"expected an array of [[phase]] tables, got {_type_name(raw)}", file=file, key="phase")
    if len(raw) > MAX_PHASES:
        raise TaskError(f"{len(raw)} phases; at most {MAX_PHASES} allowed ({PHASE_RULE})", file=file, key="phase")
    phases: list[PhaseSpec] = []
    in_contact = False
    force = 0.0
    kinds = tuple(k.value for k in PhaseKindName)
    for i, table in enumerate(raw):
        r = _Reader(table, file, f"phase[{i}]", PHASE_KEYS)
        kind = PhaseKindName(r.string("kind", choices=kinds))
        duration = r.number("duration_s", MIN_DURATION_S, 60.0)
        to_height = None
        if kind in (PhaseKindName.PRESS, PhaseKindName.HOLD, PhaseKindName.STROKE):
            new_force = r.number("force_N", 0.0, MAX_FORCE_N, lo_open=True)
        else:
            r.forbid("force_N", f"in a {kind.value} phase (it starts or ends at zero force)")
            new_force = 0.0
        if kind is PhaseKindName.STROKE:
            to_height = r.number("to_height_m", 0.0, 2.5, lo_open=True)
        else:
            r.forbid("to_height_m", f"in a {kind.value} phase (only stroke moves along the wall)")
        r.finish()
        # Sequence rules: reach -> press -> (hold | stroke)* -> release?
        if i == 0 and kind is not PhaseKindName.REACH:
            raise r.error(f"the first phase must be 'reach', got {kind.value!r} ({PHASE_RULE})", "kind")
        if i > 0 and kind is PhaseKindName.REACH:
            raise r.error(f"'reach' is allowed only as the first phase ({PHASE_RULE})", "kind")
        if i > 0 and phases[-1].kind is PhaseKindName.RELEASE:
            raise r.error(f"no phase may follow 'release': it ends at rest off the wall ({PHASE_RULE})", "kind")
        if kind is PhaseKindName.PRESS and i != 1:
            raise r.error(
                "'press' is allowed only right after 'reach', as the second phase: it ramps the force up from zero"
                " once, and hold and stroke keep that force",
                "kind",
            )
        if kind in (PhaseKindName.HOLD, PhaseKindName.STROKE, PhaseKindName.RELEASE) and not in_contact:
            raise r.error(f"{kind.value!r} needs contact: the second phase must be 'press' ({PHASE_RULE})", "kind")
        if kind in (PhaseKindName.HOLD, PhaseKindName.STROKE) and abs(new_force - force) > 1e-9:
            raise r.error(
                f"{kind.value} keeps the contact force: {new_force:g} N must equal the {force:g} N the press"
                " ramped to (the force is set once, by the 'press' right after 'reach')",
                "force_N",
            )
        in_contact = kind in _CONTACT_KINDS and kind is not PhaseKindName.RELEASE
        force = new_force
        phases.append(PhaseSpec(kind=kind, duration_s=duration, force_N=new_force, to_height_m=to_height))
    if len(phases) < 2:
        raise TaskError(f"a task needs at least 'reach' and 'press' phases ({PHASE_RULE})", file=file, key="phase")
    return tuple(phases)


def _expectation(raw: Any, file: str | None) -> Expectation | None:
    if raw is None:
        return None  # optional: `check` reports a task without [expect] as unchecked
    r = _Reader(raw, file, "expect", EXPECT_KEYS)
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
            raise r.error(f"{_show(x)} is not a limit name; {hint}allowed: {', '.join(names)}", "limits")
    if feasible and limits_raw:
        raise r.error("a feasible task reports no violated limits: remove 'limits' or set feasible = false", "limits")
    r.finish()
    return Expectation(feasible=feasible, limits=tuple(Limit(x) for x in limits_raw))


def parse_task(data: dict, file: str | None = None) -> Task:
    """Validate a task given as a parsed TOML dict (``file`` names it in errors)."""
    top = _Reader(data, file, "", TOP_KEYS)
    name = top.string("name", pattern=rf"[a-z0-9_-]{{1,{MAX_NAME_CHARS}}}", max_chars=MAX_NAME_CHARS)
    description = top.string("description", default="", max_chars=MAX_DESCRIPTION_CHARS)
    controller = Controller(top.string("controller", choices=tuple(c.value for c in Controller), default="force_pi"))
    w = _Reader(top._get("wearer", True), file, "wearer", WEARER_KEYS)
    wall = w.number("wall_distance_m", 0.05, 3.0, lo_open=True)
    motion = w.string("motion", choices=("still", "sway"))
    if motion == "sway":
        amp = w.number("sway_amplitude_m", 0.0, 0.1)
        vert = w.number("sway_vertical_amplitude_m", 0.0, 0.1, default=0.0)
        freq = w.number("sway_frequency_Hz", 0.0, 5.0, lo_open=True)
    else:
        for key in ("sway_amplitude_m", "sway_vertical_amplitude_m", "sway_frequency_Hz"):
            w.forbid(key, 'with motion = "still"')
        amp = vert = freq = 0.0
    drilling = w.boolean("drilling", default=False)
    w.finish()
    c = _Reader(top._get("contact", True), file, "contact", CONTACT_KEYS)
    contact = ContactSpec(
        height_m=c.number("height_m", 0.0, 2.5, lo_open=True),
        friction=c.number("friction", 0.0, 2.0),
        panel_mass_kg=c.number("panel_mass_kg", 0.0, 50.0, default=0.0),
    )
    c.finish()
    phases = _phases(top._get("phase", True), file)
    if contact.panel_mass_kg > 0 and any(p.kind is PhaseKindName.STROKE for p in phases):
        raise TaskError(
            "must be 0 in a task with a stroke (a carried panel is not slid)", file=file, key="contact.panel_mass_kg"
        )
    expect = _expectation(top._get("expect", False), file)
    top.finish()
    return Task(
        name=name,
        description=description,
        wearer=WearerSpec(wall, motion, amp, vert, freq, drilling),
        contact=contact,
        phases=phases,
        expect=expect,
        controller=controller,
        file=file,
    )


def load_task(path: str | Path) -> Task:
    """Read and validate a task file.

    Only a regular file of at most :data:`MAX_TASK_BYTES` is read (a FIFO or a device is
    refused at once); a UTF-8 byte-order mark is accepted; tables nested deeper than
    :data:`~srl_planner.inputs.MAX_NESTING` are refused before parsing.

    Raises:
        TaskError: one line naming the file, the key path and the allowed values.
    """
    file = str(path)
    data = load_toml_file(path, what="task file", cap_bytes=MAX_TASK_BYTES, error_cls=TaskError)
    return parse_task(data, file)


def task_files(paths: list[str | Path] | None = None) -> list[Path]:
    """Task files under ``paths`` (files or folders; default: the packaged ``tasks/``), sorted."""
    from .resources import tasks_dir

    found: list[Path] = []
    for p in [Path(x) for x in (paths or [tasks_dir()])]:
        if p.is_dir():
            found.extend(sorted(p.glob("*.toml")))
        else:
            found.append(p)
    return found


# -- bounded work -----------------------------------------------------------------------
MAX_TASK_BYTES = MAX_INPUT_BYTES  # [byte] largest task file read
DEFAULT_KNOTS_PER_SECOND = 100.0  # [1/s] the planner's default grid density
# Largest planner grid accepted: the library's largest task (panel_hold_drilling) needs 730.
# Measured with `srl-plan plan` (IPOPT), CPU time (user + system) and peak memory of the process,
# wall 0.55 m, sway 0.5 Hz, reach 1 s, press 0.3 s, hold, release 1 s:
#   feasible 23 N hold: 800 intervals 9 s, 0.47 GB; 4000 intervals 28 s, 1.2 GB
#   infeasible 200 N hold (the relaxed solve): 400: 25 s, 0.46 GB; 600: 44 s, 0.55 GB; 730: 58 s, 0.61 GB;
#   790 and 800: stopped past 90 s / 2.1 GB and 235 s / 2.3 GB (1030: 62 s, 0.74 GB: not monotonic).
# Raise it when the planner's cost is linear and bounded (benchmarks/bench_task_size.py re-measures).
MAX_INTERVALS = 730


def task_intervals(task: Task, knots_per_second: float = DEFAULT_KNOTS_PER_SECOND) -> int:
    """Number of planner grid intervals of ``task``: ``max(2, round(duration_s * knots_per_second))`` a phase.

    The same count as :meth:`srl_planner.planning.Planner._intervals` (a test keeps them equal).
    """
    return sum(max(2, int(round(p.duration_s * knots_per_second))) for p in task.phases)


def check_task_size(
    task: Task, knots_per_second: float = DEFAULT_KNOTS_PER_SECOND, max_intervals: int = MAX_INTERVALS
) -> int:
    """The task's interval count, or :class:`TaskError` when it exceeds ``max_intervals``.

    Called before anything is built: the planner's memory and time grow with the grid.
    :data:`MAX_INTERVALS` keeps the library and, in the measurements listed with it,
    feasible plans well within 60 s and 2 GB; a relaxed (infeasible) solve can exceed that.
    """
    n = task_intervals(task, knots_per_second)
    if n > max_intervals:
        raise TaskError(
            f"task needs {n} intervals ({task.duration_s:g} s at {knots_per_second:g} knots per second);"
            f" at most {max_intervals}: shorten the phases or lower knots_per_second (--knots-per-second)",
            file=task.file,
            key="phase",
        )
    return n


def check_task_for_design(task: Task, params) -> None:
    """Checks of the task that depend on the design ``params`` (:class:`~srl_planner.params.SrlParams`).

    The planner measures the wall from the shoulder axis, ``mount.forward_m`` in front of
    the pelvis frame: a wall closer than that (plus 1 mm) is inside the arm's mount.

    Raises:
        TaskError: naming the file, ``wearer.wall_distance_m`` and the range for this design.
    """
    forward = float(params.mount.forward_m)
    lo = max(0.05, forward + 1e-3)
    wall = task.wearer.wall_distance_m
    if wall <= lo:
        raise TaskError(
            f"value {wall:g} is outside the allowed range ({lo:g}, 3] m for this design: the wall must be beyond"
            f" the shoulder axis, which is {forward:g} m in front of the pelvis (mount.forward_m)",
            file=task.file,
            key="wearer.wall_distance_m",
        )
